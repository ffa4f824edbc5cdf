"""Reachability of foot targets inside the joint working ranges (ch. 20, DIGEST erratum 7).

A target is reachable when the closed-form inverse kinematics has a solution inside the
working ranges of ch. 10; the leg's length alone does not decide it (eq. 16.6's L_min holds
only at theta2 = pi/2). When a target is not reachable, the nearest reachable foot point is
found by a bounded least-squares search over the joint box (projected Levenberg-Marquardt
with the analytic Jacobian), seeded from a fixed joint grid, so the answer is explicit and
deterministic: never a silent clip.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike

from nbt_common import LEGS
from nbt_model import kinematics
from nbt_model.geometry import DESCRIPTION, RobotDescription

__all__ = ["Reach", "reach", "reach_all", "nearest_reachable"]

_GRID_POINTS_PER_JOINT = 11
"""Seed grid resolution over each joint's range (11^3 forward evaluations per search)."""
_SEEDS = 3
"""Number of grid points refined by the local search: the best, then the best ones at least
_SEED_SEPARATION_RAD (max-norm) from those already taken, to seed distinct basins."""
_SEED_SEPARATION_RAD = 0.5
_MAX_ITERATIONS = 200
"""Iteration cap of one local search (typically 10-40 are used)."""
_STEP_TOLERANCE_RAD = 1e-13
"""A local search stops when its (damped) step is shorter than this."""


@dataclasses.dataclass(frozen=True)
class Reach:
    """Whether a foot target is reachable inside the working ranges, and the point reached.

    ``joint_angles`` [rad] put the foot at ``nearest`` [m] (the target itself when
    reachable); ``distance`` = |target - nearest| [m], 0 when reachable.
    """

    leg: str
    target: np.ndarray
    reachable: bool
    joint_angles: np.ndarray
    nearest: np.ndarray
    distance: float


def reach(leg: str, p: ArrayLike, description: RobotDescription = DESCRIPTION) -> Reach:
    """Decide whether the foot of ``leg`` can reach p [m] in {xx0} inside the working ranges."""
    target = kinematics._vector(p, "p")
    try:
        q = kinematics.inverse(leg, target, description=description)
    except kinematics.UnreachableTarget as miss:
        return Reach(leg, miss.target, False, miss.joint_angles, miss.nearest, miss.distance)
    return Reach(leg, target, True, q, target, 0.0)


def reach_all(targets: ArrayLike, description: RobotDescription = DESCRIPTION) -> tuple[Reach, ...]:
    """:func:`reach` for the four legs, targets (4, 3) [m] in LEGS order."""
    p = np.asarray(targets, dtype=float)
    if p.shape != (len(LEGS), 3):
        raise ValueError(f"targets must have shape {(len(LEGS), 3)}, got {p.shape}")
    return tuple(reach(leg, p[i], description) for i, leg in enumerate(LEGS))


def nearest_reachable(
    leg: str, target: ArrayLike, description: RobotDescription = DESCRIPTION
) -> tuple[np.ndarray, np.ndarray]:
    """The reachable foot point nearest to ``target`` [m] and its joint angles [rad].

    Minimises |P(q) - target| over the joint box: distinct good grid points seed a projected
    Levenberg-Marquardt search (:func:`_box_least_squares`); the best result wins.
    """
    p = kinematics._vector(target, "target")
    s = np.float64(description.knee_offset_sign(leg))
    limits = description.joint_limits[leg]
    grid = _joint_grid(limits)
    miss = np.linalg.norm(kinematics._forward(grid, s, description) - p, axis=-1)
    seeds: list[np.ndarray] = []
    for q in grid[np.argsort(miss, kind="stable")]:
        if all(np.max(np.abs(q - taken)) >= _SEED_SEPARATION_RAD for taken in seeds):
            seeds.append(q)
            if len(seeds) == _SEEDS:
                break
    best_q, best_cost = seeds[0], np.inf
    for seed in seeds:
        q, cost = _box_least_squares(seed, p, s, limits, description)
        if cost < best_cost:
            best_q, best_cost = q, cost
    return kinematics._forward(best_q, s, description), best_q


def _box_least_squares(
    q0: np.ndarray, p: np.ndarray, s: np.float64, limits: np.ndarray, description: RobotDescription
) -> tuple[np.ndarray, float]:
    """Local minimum of |P(q) - p|^2 over the box from q0: Levenberg-Marquardt steps on the
    joints not held at a limit by the gradient, projected back into the box."""
    lower, upper = limits[:, 0], limits[:, 1]
    q = np.clip(q0, lower, upper)
    error = kinematics._forward(q, s, description) - p
    cost = float(error @ error)
    damping = 1e-3
    for _ in range(_MAX_ITERATIONS):
        jac = kinematics._jacobian(q, s, description)
        gradient = jac.T @ error
        free = ~(((q <= lower) & (gradient > 0)) | ((q >= upper) & (gradient < 0)))
        if not free.any():
            break
        jf = jac[:, free]
        normal = jf.T @ jf
        step = np.zeros(3)
        step[free] = -np.linalg.solve(normal + damping * np.diag(np.diag(normal) + 1e-12), gradient[free])
        if np.max(np.abs(step)) < _STEP_TOLERANCE_RAD:
            break
        trial = np.clip(q + step, lower, upper)
        trial_error = kinematics._forward(trial, s, description) - p
        trial_cost = float(trial_error @ trial_error)
        if trial_cost < cost:
            q, error, cost = trial, trial_error, trial_cost
            damping = max(damping / 3.0, 1e-9)
        else:
            damping *= 4.0
    return q, math.sqrt(cost)


def _joint_grid(limits: np.ndarray) -> np.ndarray:
    axes = [np.linspace(lo, hi, _GRID_POINTS_PER_JOINT) for lo, hi in limits]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
