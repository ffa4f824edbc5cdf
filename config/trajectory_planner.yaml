# Trajectory planner (thesis ch. 14), NBT's corrected defaults.
# Thesis values: config/thesis/trajectory_planner.yaml; deviations: docs/thesis_deviations.md.
trajectory_planner:
  ros__parameters:
    t_s: 0.01                 # 100 Hz control; same in every control node
    lift_m: 0.01              # eq. 4.1 h, ch. 15; same as the path planner's lift_m
    measured_weight: 0.2      # P_m feedback gain: 1 = thesis (sec. 14.1), 0 = eq. 14.2's P_T(i-1)
