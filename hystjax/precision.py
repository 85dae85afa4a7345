"""The precision hystjax computes in: float64, which JAX gives only when ``jax_enable_x64`` is on.

The tracer's rounding rules (:mod:`hystjax.hysteresis`, "Rounding") scale with the machine
epsilon and work in either precision, and a traced field history agrees between float32 and
float64 to a few hundredths of a gauss (examples/orbit-field.csv on examples/synthetic-curves.json:
0.035 G at most, B up to 5,700 G). A simulation does not: its attitude and the rods' reversals
feed each other, and over 5 orbits of the ``nwl`` preset float32 differs from float64 by 0.1 deg
in the off-vertical angle, 10 % of the largest body rate, and 1,400 G in a rod's B where a
reversal falls one step apart (measured with the embedded table). The tests, the CLI and every
figure quoted in this project use float64.

:func:`check` warns once per process when float64 is off; :func:`hystjax.init_rod` calls it, so
every trace, simulation, sweep and calibration passes through it.
"""

from __future__ import annotations

import warnings

import jax

#: The line that turns float64 on; run it before creating any array.
FIX = 'jax.config.update("jax_enable_x64", True)'

MESSAGE = (
    "hystjax is computing in float32 because JAX's float64 is off. Traced B agrees with float64 "
    "to about 0.04 G, but simulations drift (5 orbits of nwl: 0.1 deg off vertical, 10 % of the "
    f"body rate); run {FIX} before creating arrays"
)

_warned = False


class PrecisionWarning(UserWarning):
    """hystjax is running in float32 (``jax_enable_x64`` off)."""


def check() -> bool:
    """True when float64 is on; otherwise warn once (a :class:`PrecisionWarning` with the line
    that fixes it) and return False. A Python-level check: free under ``jit``."""
    global _warned
    if jax.config.jax_enable_x64:
        return True
    if not _warned:
        _warned = True
        warnings.warn(MESSAGE, PrecisionWarning, stacklevel=3)
    return False
