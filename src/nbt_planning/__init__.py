"""Path planner (ch. 15) and trajectory planner (ch. 14)."""
