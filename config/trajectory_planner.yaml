# Trajectory planner (thesis ch. 14), NBT's corrected defaults.
# Thesis values: config/thesis/trajectory_planner.yaml; deviations: docs/thesis_deviations.md.
trajectory_planner:
  ros__parameters:
    t_s: 0.01                 # 100 Hz control; same in every control node
    lift_m: 0.01              # eq. 4.1 h, ch. 15; same as the path planner's lift_m
    measured_weight: 0.0      # re-plan from P_T(i-1) (eq. 14.2); thesis 1.0 = from P_m (sec. 14.1).
                              # 0.08 rad feedback noise through w = 1 moves P_T by up to 7 cm at
                              # 100 Hz (bench/planners.py); the joint servos close the loop.
