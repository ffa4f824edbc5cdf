"""Exceptions of the planning cores."""


class PlanningInputError(ValueError):
    """An input signal of a planner is malformed, non-finite or outside its defined values."""
