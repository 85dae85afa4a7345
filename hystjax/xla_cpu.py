"""XLA's CPU scheduling for the simulator's many small kernels.

A step of :func:`hystjax.simulator.step` compiles to one to two hundred kernels of a few to a few
dozen floating-point operations each. XLA's default CPU scheduler (the "concurrency-optimized"
one) orders a program so that independent kernels can run at once on its thread pool; for
kernels this small the hand-off between threads costs more than the kernels themselves. With
the sequential schedule one trajectory runs about twice as fast on a 2-core machine (measured
with ``benchmarks/bench_core.py``) and the results are the same bit for bit: only the order
of the kernels changes, not what any of them computes.

XLA reads its flags once, when JAX creates its CPU backend (at the first computation), so
:func:`prefer_sequential_schedule` must run before that. The ``hystjax`` command does it first
thing; in a notebook or script, call it before the first JAX computation or start Python with
``XLA_FLAGS=--xla_cpu_enable_concurrency_optimized_scheduler=false``.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

#: The XLA flag that selects the sequential schedule.
SEQUENTIAL_SCHEDULE = "--xla_cpu_enable_concurrency_optimized_scheduler=false"
_OPTION = "xla_cpu_enable_concurrency_optimized_scheduler"


def prefer_sequential_schedule(environ: MutableMapping[str, str] | None = None) -> bool:
    """Add :data:`SEQUENTIAL_SCHEDULE` to ``XLA_FLAGS`` in ``environ`` (default
    ``os.environ``) unless the variable already sets that option either way, which is left as
    the user chose. Returns whether the flag was added. It takes effect only if JAX has not yet
    created its CPU backend in this process."""
    environ = os.environ if environ is None else environ
    flags = environ.get("XLA_FLAGS", "")
    if _OPTION in flags:
        return False
    environ["XLA_FLAGS"] = f"{flags} {SEQUENTIAL_SCHEDULE}".strip()
    return True
