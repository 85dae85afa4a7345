"""The settling test, streamed: the first sample time from which a series stays below a
threshold for a whole window (a sweep's: one orbit period, s).

:func:`settle_update` folds one sample into a :class:`SettleCarry` (pure and branch-free, so it
runs inside a member's scan); :func:`settling_time` applies it to a whole series.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class SettleCarry(NamedTuple):
    """Streaming state of the settling test.

    Attributes:
        run_start: time of the first sample of the present run of samples below the threshold
            (inf while the latest sample is not below), in the unit of the times (s here).
        settle: the settling time found (inf until found).
    """

    run_start: jax.Array
    settle: jax.Array


def settle_init(dtype=jnp.float64) -> SettleCarry:
    inf = jnp.asarray(jnp.inf, dtype)
    return SettleCarry(inf, inf)


def settle_update(carry: SettleCarry, t, value, threshold, window) -> SettleCarry:
    """Feed one sample ``value`` at time ``t``: the settling time is the first sample time from
    which every sample is below ``threshold`` (strictly; NaN counts as above) up to at least
    ``window`` later (one orbit period, s). Pure, branch-free."""
    below = value < threshold
    run_start = jnp.where(below, jnp.minimum(carry.run_start, t), jnp.inf)
    found = below & (t - run_start >= window) & jnp.isinf(carry.settle)
    return SettleCarry(run_start, jnp.where(found, run_start, carry.settle))


def settling_time(times, values, threshold, window):
    """The settling time of a sampled series (times increasing, s; values in the threshold's
    unit): the first sample time from which the series stays below ``threshold`` for ``window``;
    inf if it never does within the series. The same test a sweep applies on the fly."""
    times = jnp.asarray(times, float)
    values = jnp.asarray(values, float)

    def body(c, tv):
        return settle_update(c, tv[0], tv[1], threshold, window), None

    carry, _ = jax.lax.scan(body, settle_init(times.dtype), jnp.stack([times, values], -1))
    return carry.settle
