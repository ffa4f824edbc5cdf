# Sim bridge: the PyBullet NBT behind the driver contract (docs/hardware_interface.md).
sim_bridge:
  ros__parameters:
    control_period_s: 0.01      # = t_s of every control node (100 Hz)
    mode: lockstep              # realtime: pace to the wall clock (launch/walk.py --realtime)
    lockstep_deadline_s: 2.0    # wall time a tick waits for its joint command
    startup_timeout_s: 60.0     # the first tick waits for the graph to start
    startup_subscribers: 1      # the first tick waits for the model (walk.py: + monitor, recorder)
    command_timeout_s: 0.1      # watchdog (sim time in lockstep): then hold the stand pose
    stand_foot_m: [0.135, -0.02585, 0.0400]   # = path planner F_D = 0 targets (foot_height_m, start_y_m, foot_lateral_m)
    physics_time_step_s: 0.002  # 500 Hz, 5 physics steps per control tick
    gui: false
    seed: 0
    solver_iterations: 50
    position_gain_per_s: 150.0  # positionGain 0.3 at 500 Hz: a stiff Dynamixel-like servo; 72 lags the swing by 5 mm
    floor_lateral_friction: 1.0
    joint_angle_noise_rad: 0.0  # sec. 18.3 uses 0.08
