"""Input validation shared by the cores: a float array of a given shape, all finite."""

from __future__ import annotations

from typing import Any

import numpy as np


def finite_array(name: str, value: Any, shape: tuple[int, ...], error: type[ValueError] = ValueError) -> np.ndarray:
    """``value`` as a float array of ``shape`` with every element finite, else ``error`` naming ``name``."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise error(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.isfinite(arr).all():  # the method: a third of np.all()'s cost on tiny arrays
        raise error(f"{name} must be finite, got {arr.tolist()}")
    return arr
