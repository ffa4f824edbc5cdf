"""Reachability of foot targets inside the joint working ranges (ch. 20, DIGEST erratum 7).

A target is reachable when the closed-form inverse kinematics has a solution inside the
working ranges of ch. 10; the leg's length alone does not decide it (eq. 16.6's L_min holds
only at theta2 = pi/2). When a target is not reachable, the nearest reachable foot point is
found by a bounded least-squares search over the joint box, seeded from a fixed joint grid,
so the answer is explicit and deterministic: never a silent clip.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import minimize

from nbt_common import LEGS
from nbt_model import kinematics
from nbt_model.geometry import DESCRIPTION, RobotDescription

__all__ = ["Reach", "reach", "reach_all", "nearest_reachable"]

_GRID_POINTS_PER_JOINT = 11
"""Seed grid resolution over each joint's range (11^3 forward evaluations per search)."""
_SEEDS = 2
"""Number of best grid points refined by the local search (one sufficed in the tests)."""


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
    target = np.array(p, dtype=float)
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

    Minimises |P(q) - target|^2 / 2 over the joint box: the best grid points seed a bounded
    quasi-Newton search (L-BFGS-B, analytic gradient J^T e); the best result wins.
    """
    p = np.asarray(target, dtype=float)
    s = np.float64(description.knee_offset_sign(leg))
    limits = description.joint_limits[leg]
    grid = _joint_grid(limits)
    miss = np.linalg.norm(kinematics._forward(grid, s, description) - p, axis=-1)
    seeds = grid[np.argsort(miss, kind="stable")[:_SEEDS]]

    def cost_and_gradient(q: np.ndarray) -> tuple[float, np.ndarray]:
        error = kinematics._forward(q, s, description) - p
        return 0.5 * float(error @ error), kinematics._jacobian(q, s, description).T @ error

    best_q, best_cost = seeds[0], np.inf
    for seed in seeds:
        fit = minimize(
            cost_and_gradient, seed, jac=True, method="L-BFGS-B", bounds=limits,
            options={"ftol": 1e-20, "gtol": 1e-14, "maxiter": 500},
        )
        q = np.clip(fit.x, limits[:, 0], limits[:, 1])
        cost = cost_and_gradient(q)[0]
        if cost < best_cost:
            best_q, best_cost = q, cost
    return kinematics._forward(best_q, s, description), best_q


def _joint_grid(limits: np.ndarray) -> np.ndarray:
    axes = [np.linspace(lo, hi, _GRID_POINTS_PER_JOINT) for lo, hi in limits]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
