"""Timing helper shared by the benchmarks."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def median_us(call: Callable[[], object], n: int) -> float:
    """Median wall time of ``call()`` over ``n`` calls [us]."""
    samples = np.empty(n)
    for i in range(n):
        start = time.perf_counter()
        call()
        samples[i] = time.perf_counter() - start
    return float(np.median(samples) * 1e6)
