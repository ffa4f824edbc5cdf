# Trajectory planner with the thesis' own values (ch. 14, 15, 18).
trajectory_planner:
  ros__parameters:
    t_s: 0.1                  # sec. 14.2, ch. 18
    lift_m: 0.01              # ch. 15
    measured_weight: 1.0      # sec. 14.1, ch. 18: re-plan from the measured P_m
