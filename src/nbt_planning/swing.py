"""Foot motion of one period: the ch. 14 time profile along L_SW and the ballistic lift (eq. 4.1).

Pure functions on numpy arrays, thesis shoulder frames {xx0} (x down, y backward, z left); the
lift raises the foot along -x. Times are relative to the start of the period, ``t_d`` = t_dB.

The time profile (eq. 14.1, 14.4): constant acceleration a_i = 4 L_SW / t_d^2 for the first half
of the period and a_f = -a_i for the second, so the covered fraction of L_SW is
sigma(t) = 2 (t/t_d)^2 before t_d/2 and 1 - 2 (1 - t/t_d)^2 after; velocity zero at both ends.

The lift (eq. 4.1, corrected, DIGEST erratum 5): y = 4 h s (1 - s) with s the progress along the
curve, zero at s = 0 and s = 1, peak h at s = 1/2. A swing that starts at the apex of the curve
(the foot left there by start walk, Fig. 5.4b) covers only its second half: s = s0 + (1 - s0)
sigma with s0 = 1/2.

Re-planning (eq. 14.2-14.5): at time t_start the foot is at ``start``; the lift the plan has at
t_start is removed to get the point on the chord (the foot's path on the floor), and the rest of
the chord to P_B is covered with the same time profile, scaled to the remaining length: the
remaining fraction of the chord at time t is (1 - sigma(t)) / (1 - sigma(t_start)). With
t_start = 0 this is the whole curve from P_S to P_B.
"""

from __future__ import annotations

import numpy as np

Arrays3 = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Position, velocity and acceleration (or a value and its two time derivatives)."""

__all__ = ["UP", "APEX_START", "progress", "lift", "plan_point", "straight_point"]

UP = np.array([-1.0, 0.0, 0.0])
UP.flags.writeable = False
"""The lift direction in {xx0}: up, against the shoulder frame's x axis (down)."""

APEX_START = 0.5
"""Curve progress s0 of a swing that starts at the apex of the swing curve (after start walk)."""


def progress(t: float, t_d: float) -> tuple[float, float, float]:
    """(1 - sigma, sigma', sigma'') at time t of the constant-acceleration profile (eq. 14.1, 14.4).

    Returns the remaining fraction of L_SW (exactly 0 at t_d) and the first two time derivatives
    of the covered fraction sigma [1/s, 1/s^2]; ``t`` is clamped to [0, t_d] by the caller.
    """
    u = t / t_d
    if u < 0.5:
        return 1.0 - 2.0 * u * u, 4.0 * u / t_d, 4.0 / (t_d * t_d)
    return 2.0 * (1.0 - u) ** 2, 4.0 * (1.0 - u) / t_d, -4.0 / (t_d * t_d)


def lift(sigma: float, sigma_d: float, sigma_dd: float, h: np.ndarray, s0: np.ndarray) -> Arrays3:
    """Lift y of the ballistic curve (eq. 4.1 corrected) and its time derivatives, per leg [m].

    ``sigma`` and its derivatives come from :func:`progress`; ``h`` (lift height, 0 for a foot
    on the floor) and ``s0`` (curve progress at the start of the period) are per-leg arrays.
    """
    span = 1.0 - s0
    s = s0 + span * sigma
    s_d = span * sigma_d
    s_dd = span * sigma_dd
    y = 4.0 * h * s * (1.0 - s)
    y_d = 4.0 * h * (1.0 - 2.0 * s) * s_d
    y_dd = 4.0 * h * ((1.0 - 2.0 * s) * s_dd - 2.0 * s_d * s_d)
    return y, y_d, y_dd


def plan_point(
    start: np.ndarray,
    p_b: np.ndarray,
    t_start: float,
    t: float,
    t_d: float,
    h: np.ndarray,
    s0: np.ndarray,
) -> Arrays3:
    """Position, velocity and acceleration at time t of the plan from ``start`` (at t_start) to P_B.

    ``start``, ``p_b``: (n, 3) in {xx0} [m]; ``h``, ``s0``: (n,) lift height [m] and curve
    progress at the period start (0 for the stance feet and for a swing from the floor).
    Requires 0 <= t_start < t_d and t_start <= t <= t_d. At t = t_d the position is exactly P_B
    and the velocity exactly zero (eq. 14.4).
    """
    rem_0, sd_0, sdd_0 = progress(t_start, t_d)
    rem, s_d, s_dd = progress(t, t_d)
    y0, _, _ = lift(1.0 - rem_0, sd_0, sdd_0, h, s0)
    y, y_d, y_dd = lift(1.0 - rem, s_d, s_dd, h, s0)
    # The chord point under the foot at t_start, and what is left of the chord from there.
    chord_left = p_b - (start - y0[:, None] * UP)
    p = p_b - chord_left * (rem / rem_0) + y[:, None] * UP
    v = chord_left * (s_d / rem_0) + y_d[:, None] * UP
    a = chord_left * (s_dd / rem_0) + y_dd[:, None] * UP
    return p, v, a


def straight_point(start: np.ndarray, p_b: np.ndarray, t_start: float, t: float, t_d: float) -> Arrays3:
    """Start walk (eq. 14.6): a straight line from ``start`` to P_B in equal steps, reached at t_d.

    Constant velocity (P_B - start) / (t_d - t_start), zero acceleration (the thesis disregards
    acceleration and deceleration here). Requires 0 <= t_start < t_d, t_start <= t <= t_d.
    """
    v = (p_b - start) / (t_d - t_start)
    p = p_b - v * (t_d - t)
    return p, v, np.zeros_like(p)
