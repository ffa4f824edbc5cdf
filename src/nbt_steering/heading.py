"""Heading hold: NBT's yaw feedback for the steering controller (not in the thesis).

The thesis walks along the x axis of {0} (ch. 9) but no block feeds the yaw theta_N,m,z back,
so a trot turns slowly (in PyBullet the yaw settles about 0.13 rad off with a proportional term
alone). A PI law on the yaw gives a stride offset that the steering adds to the swing-end
targets: left feet land further forward and right feet further back for a left turn.
"""

from __future__ import annotations


class HeadingHold:
    """PI law from yaw theta_N,m,z [rad] to a swing-end offset [m], saturated, anti-windup.

    ``kp`` [m/rad], ``ki`` [m/(rad s)], ``limit`` [m] bounds the offset, ``t_s`` [s] the tick.
    The integral only grows while the output is not saturated (conditional integration).
    """

    def __init__(self, kp: float, ki: float, limit: float, t_s: float) -> None:
        self.kp, self.ki, self.limit, self.t_s = kp, ki, limit, t_s
        self.reset()

    def reset(self) -> None:
        """Forget the integral (a new walk starts with the heading it has)."""
        self._integral = 0.0

    def offset(self, yaw: float) -> float:
        """Stride offset [m] for this tick's yaw [rad] (positive: turn right)."""
        integral = self._integral + yaw * self.t_s
        raw = self.kp * yaw + self.ki * integral
        if abs(raw) <= self.limit:
            self._integral = integral
            return raw
        return self.limit if raw > 0.0 else -self.limit
