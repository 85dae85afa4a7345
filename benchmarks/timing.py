"""The timer the benchmark scripts share."""

from __future__ import annotations

import math
import time

import jax


def best_of(fn, *args, repeats: int = 3) -> float:
    """The shortest of ``repeats`` timed calls of ``fn(*args)`` (blocked until ready), s."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best
