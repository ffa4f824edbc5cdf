"""Closed-loop thesis simulation (ch. 18): all control blocks, the model and the ch. 13 sensor, no ROS."""
