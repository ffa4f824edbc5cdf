# Model node: converter (FK of the measured joint angles), body-angle estimate from the IMU,
# inverse kinematics of P_T. Geometry and joint limits come from config/nbt_description.yaml.
model:
  ros__parameters:
    t_s: 0.01                 # 100 Hz control; same in every control node
    torque_feedforward: false # true: tau_J of eq. 11.5 as effort (the sim bridge applies it)
