"""Steering controller (ch. 16): corrects foot targets from the body angle."""
