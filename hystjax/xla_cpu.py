"""XLA's CPU settings for the simulator's many small kernels: the sequential schedule and the
elemental kernel emitter.

A step of :func:`hystjax.simulator.step` compiles to one to two hundred kernels of a few to a few
dozen floating-point operations each. Two of XLA's CPU defaults are made for large kernels:

* **The schedule.** The default ("concurrency-optimized") scheduler orders a program so that
  independent kernels can run at once on its thread pool; for kernels this small the hand-off
  between threads costs more than the kernels themselves. With the sequential schedule one
  trajectory runs about twice as fast on a 2-core machine (``benchmarks/bench_core.py``), and the
  results are the same bit for bit: only the order of the kernels changes, not what any of them
  computes.
* **The kernel emitter.** By default XLA's CPU backend builds each fusion through its MLIR
  fusion emitters, which set up an MLIR context per fusion; for this project's programs of many
  small fusions that setup is a large part of the compile. XLA's elemental emitter, its older
  path, compiles the default ``hystjax simulate`` program in about two thirds of the time
  (3.1-4.7 s against 4.7-8.7 s on a 2-core AMD EPYC, ``jax 0.10.2``); it runs one trajectory
  at about the same speed or a little slower and a vmapped batch 1.3 to 2.4 times faster
  (``benchmarks/bench_core.py``; the README gives the figures). Its
  kernels round differently in the last bits (1e-9 relative after 7,200 steps of nwl), so a
  long chaotic run such as the default 200-orbit nwl run ends on a slightly different
  libration phase.

XLA stops the process on a flag it does not know, and the elemental emitter is being retired
from XLA, so :data:`ELEMENTAL_EMITTER` is added only for the jaxlib versions in
:data:`ELEMENTAL_EMITTER_JAXLIB`, where it was measured; on others XLA's default stays.

XLA reads its flags once, when JAX creates its CPU backend (at the first computation), so
:func:`prefer_cpu_flags` must run before that. The ``hystjax`` command does it first thing, and
so does the test suite; in a notebook or script, call it before the first JAX computation or
start Python with ``XLA_FLAGS`` set to the flags it names.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

#: The XLA flag that selects the sequential schedule.
SEQUENTIAL_SCHEDULE = "--xla_cpu_enable_concurrency_optimized_scheduler=false"
#: The XLA flag that selects the elemental kernel emitter instead of the MLIR fusion emitters.
ELEMENTAL_EMITTER = "--xla_cpu_use_fusion_emitters=false"
#: The (major, minor) jaxlib versions on which :data:`ELEMENTAL_EMITTER` is added.
ELEMENTAL_EMITTER_JAXLIB = ((0, 10),)


def _option(flag: str) -> str:
    return flag.lstrip("-").split("=", 1)[0]


def _jaxlib_version() -> tuple[int, int] | None:
    from importlib import metadata

    try:
        major, minor = metadata.version("jaxlib").split(".")[:2]
        return int(major), int(minor)
    except (metadata.PackageNotFoundError, ValueError):
        return None


def cpu_flags(jaxlib_version: tuple[int, int] | None = None) -> tuple[str, ...]:
    """The flags :func:`prefer_cpu_flags` adds for this jaxlib (``jaxlib_version``, (major,
    minor); default: the installed one)."""
    version = _jaxlib_version() if jaxlib_version is None else tuple(jaxlib_version)
    flags = [SEQUENTIAL_SCHEDULE]
    if version in ELEMENTAL_EMITTER_JAXLIB:
        flags.append(ELEMENTAL_EMITTER)
    return tuple(flags)


def prefer_cpu_flags(environ: MutableMapping[str, str] | None = None, *,
                     jaxlib_version: tuple[int, int] | None = None) -> tuple[str, ...]:
    """Add the flags of :func:`cpu_flags` to ``XLA_FLAGS`` in ``environ`` (default
    ``os.environ``), each unless the variable already sets that option either way, which is left
    as the user chose. Returns the flags added. They take effect only if JAX has not yet created
    its CPU backend in this process."""
    environ = os.environ if environ is None else environ
    flags = environ.get("XLA_FLAGS", "")
    added = tuple(f for f in cpu_flags(jaxlib_version) if _option(f) not in flags)
    if added:
        environ["XLA_FLAGS"] = " ".join([flags, *added]).strip()
    return added
