"""The timer and the kernel count the benchmark scripts share."""

from __future__ import annotations

import math
import re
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


#: HLO instructions that run no kernel of their own (views, tuples, constants)
_NOT_KERNELS = {"parameter", "get-tuple-element", "tuple", "constant", "bitcast"}


def loop_kernels(compiled) -> int:
    """Kernels XLA runs per pass of the largest loop body of a compiled program (``jax.jit(f)
    .lower(...).compile()``): for ``simulate``, the step of its inner scan; for a gradient, the
    reverse step. A ``conditional`` counts as one (its taken branch's kernels are not counted).
    XLA's CPU runtime launches each kernel separately; for kernels of a few dozen floating-point
    operations the launch, not the arithmetic, sets their cost, so the time per step is about
    this count times a cost per kernel."""
    text = compiled.as_text()
    bodies = set(re.findall(r"\bwhile\(.*?body=(%[\w.-]+)", text))
    counts = []
    for block in text.split("\n\n"):
        if block.strip().split(" ", 1)[0] in bodies:
            ops = re.findall(r"= [^=]*? ([a-z][\w-]*)\(", block)
            counts.append(sum(op not in _NOT_KERNELS for op in ops))
    return max(counts, default=0)
