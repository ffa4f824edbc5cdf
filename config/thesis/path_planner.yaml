# Path planner with the thesis' own values (ch. 15, lowered in ch. 16 as used in the system
# test of ch. 18). Table 15.1 was computed before ch. 16 lowered the body: layer
# config/thesis/path_planner_table_15_1.yaml on top of this file to reproduce it.
path_planner:
  ros__parameters:
    t_s: 0.1                  # ch. 18: 10 Hz
    t_dp_initial_s: 0.6       # eq. 15.7
    t_dp_min_s: 0.3
    foot_height_m: 0.1180     # eq. 16.8, 16.9
    swing_end_y_m: -0.0717    # eq. 15.1, 16.8
    stand_end_y_m: 0.0200     # eq. 15.4, 16.9
    start_y_m: -0.0146        # eq. 15.6
    foot_lateral_m: 0.0152    # eq. 15.1
    lift_m: 0.01              # ch. 15 (before eq. 15.6)
    touchdown_depth_m: 0.0    # the thesis lands the foot exactly on the floor
    timer_overrun: wrap       # Fig. 15.3: counts 0..t_dP and starts from 0 again
