"""Robot model (ch. 9-12, app. A-D): geometry, kinematics, inverse kinematics, dynamics."""
