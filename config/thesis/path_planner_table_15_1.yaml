# Overlay on config/thesis/path_planner.yaml: the foot height of eq. 15.1, 15.4 and 15.6,
# before ch. 16 lowered the body to 0.1180 m. With it the path planner gives Table 15.1.
path_planner:
  ros__parameters:
    foot_height_m: 0.1462     # eq. 15.1, 15.4, Table 15.1
