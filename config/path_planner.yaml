# Path planner (thesis ch. 15), NBT's corrected defaults. Frame {xx0}: x down, y backward, z left.
# Thesis values: config/thesis/path_planner.yaml; deviations: docs/thesis_deviations.md.
path_planner:
  ros__parameters:
    t_s: 0.01                 # 100 Hz control (thesis 0.1 s, ch. 18); same in every control node
    t_dp_initial_s: 0.6       # eq. 15.7
    t_dp_min_s: 0.2           # shortest period accepted from V_D (NBT safety bound: V_D <= 0.46 m/s)
    t_dp_max_s: 10.0          # longest period accepted from a non-zero V_D (V_D >= 0.0092 m/s)
    foot_height_m: 0.135      # eq. 16.8/16.9 give 0.1180, out of reach (DIGEST erratum 7)
    swing_end_y_m: -0.0717    # eq. 15.1, 16.8
    stand_end_y_m: 0.0200     # eq. 15.4, 16.9
    start_y_m: -0.02585       # middle of the stride, the apex of the swing curve (eq. 15.6: -0.0146)
    foot_lateral_m: 0.0400    # eq. 15.1: 0.0152; wider for roll stability in physics (docs/thesis_deviations.md)
    lift_m: 0.01              # ch. 15 (before eq. 15.6)
    touchdown_depth_m: 0.002  # NBT: landing feet press 2 mm into the floor (load rises on time)
    timer_overrun: hold       # thesis: wrap (Fig. 15.3)
