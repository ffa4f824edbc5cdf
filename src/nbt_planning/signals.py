"""The walk-phase signal F_D and which legs swing in each phase, shared by both planners."""

from __future__ import annotations

from typing import Any

import numpy as np

from nbt_common import LEG_PAIRS, LEGS
from nbt_common.arrays import finite_array
from nbt_planning.errors import PlanningInputError

A_D_VALUES = (0, 1)
"""A_D: 1 start walk, 0 else (ch. 7)."""
F_D_STAND = 0
"""NBT addition: stand on all four feet in the stand pose (Fig. 5.4a), e.g. in state F."""
F_D_START_WALK = 1
"""Start walk: LP2 lifted to the apex of its swing curve, LP1 standing (state A, Fig. 5.4b)."""
F_D_LP2_SWINGS = 2
"""Walk with LP2 (LF, RR) in the swing phase and LP1 in the stance phase (state B)."""
F_D_LP1_SWINGS = 3
"""Walk with LP1 (RF, LR) in the swing phase and LP2 in the stance phase (state D)."""
F_D_VALUES = (F_D_STAND, F_D_START_WALK, F_D_LP2_SWINGS, F_D_LP1_SWINGS)

LP1_MASK = np.array([leg in LEG_PAIRS["LP1"] for leg in LEGS])
LP2_MASK = np.array([leg in LEG_PAIRS["LP2"] for leg in LEGS])
LEFT_SIGN = np.array([1.0 if leg.startswith("l") else -1.0 for leg in LEGS])
"""Sign of the lateral (z) target component: + for the left legs, - for the right (eq. 15.1)."""

_SWINGING = {
    F_D_STAND: np.zeros(len(LEGS), dtype=bool),
    F_D_START_WALK: np.zeros(len(LEGS), dtype=bool),
    F_D_LP2_SWINGS: LP2_MASK,
    F_D_LP1_SWINGS: LP1_MASK,
}


def check_f_d(f_d: Any) -> int:
    """F_D as an int, or :class:`PlanningInputError` when it is not one of :data:`F_D_VALUES`."""
    if isinstance(f_d, (bool, np.bool_)) or not isinstance(f_d, (int, np.integer)) or f_d not in F_D_VALUES:
        raise PlanningInputError(f"F_D={f_d!r}: expected one of {list(F_D_VALUES)}")
    return int(f_d)


def swinging(f_d: int) -> np.ndarray:
    """(4,) bool: the legs in the swing phase during walk phase ``f_d``."""
    return _SWINGING[f_d]


def check_feet(name: str, p: Any) -> np.ndarray:
    """Foot positions as a finite float (4, 3) array, or :class:`PlanningInputError`."""
    return finite_array(name, p, (len(LEGS), 3), PlanningInputError)


def check_time(name: str, value: Any, *, positive: bool = False) -> float:
    """A finite time [s] (>= 0, or > 0 if ``positive``), or :class:`PlanningInputError`."""
    try:
        t = float(value)
    except (TypeError, ValueError):
        raise PlanningInputError(f"{name}={value!r}: expected a number of seconds") from None
    if not np.isfinite(t) or t < 0.0 or (positive and t == 0.0):
        raise PlanningInputError(f"{name}={value!r}: expected a finite time {'> 0' if positive else '>= 0'} s")
    return t


def frozen(arr: np.ndarray) -> np.ndarray:
    """``arr`` made read-only, for the arrays held by the frozen output dataclasses."""
    arr.flags.writeable = False
    return arr
