"""The one integration driver behind :func:`hystjax.simulator.simulate`, the long-run losses
(:func:`hystjax.longrun.reduce_segments`) and the sweep's members
(:func:`hystjax.sweep.simulate_member`).

A run of ``S x B x k`` accepted steps is laid out by a :class:`Plan` as ``S`` segments (the outer
``lax.scan``) of ``B`` blocks (the inner one) of ``k = config.steps_per_save`` steps
(:func:`hystjax.simulator.advance`). After every block the caller's ``sample(params, config,
state)`` is taken (a function of the state, as diffrax's ``SaveAt(fn=...)``), and a
:class:`Reducer` folds the samples into what the caller keeps: every sample (:class:`Stack`), a
running max, min, sum or mean per segment (:class:`SegmentReduction`), or the caller's own
accumulator (the sweep's maxima and settling times). Nothing else leaves the loop, so a caller
that needs one number per orbit never builds the full :func:`~hystjax.simulator.observe`.

Checkpointing (``Plan.checkpoint``), for reverse-mode memory:

* ``"none"``: the backward pass keeps every step's residuals;
* ``"block"``: each block is recomputed while it is differentiated (one state kept per block);
* ``"two-level"``: each segment too (one state per segment in the forward pass, one per block of
  the segment being differentiated): memory grows like S + B instead of S x B.

Units: as in :mod:`hystjax.simulator` (SI).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, Protocol

import jax
import jax.numpy as jnp

from .simulator import SimConfig, SimParams, SimState, advance, prepare

__all__ = ["CHECKPOINTS", "REDUCTIONS", "Plan", "Reducer", "SegmentReduction", "Stack", "run"]

#: Checkpointing schemes (see the module docstring).
CHECKPOINTS = ("none", "block", "two-level")
#: Reductions of :class:`SegmentReduction`.
REDUCTIONS = ("max", "min", "sum", "mean")


@dataclasses.dataclass(frozen=True)
class Plan:
    """The static layout of a run (hashable; changing it recompiles).

    Attributes:
        num_segments: S, outer segments (one output row each, e.g. one per orbit or interval).
        blocks_per_segment: B, blocks per segment; one sample is taken after each block.
        checkpoint: ``"none"``, ``"block"`` or ``"two-level"`` (see the module docstring).

    The block length k is ``SimConfig.steps_per_save``; the run has ``S x B x k`` steps of
    ``SimConfig.dt`` seconds.
    """

    num_segments: int
    blocks_per_segment: int
    checkpoint: str = "two-level"

    def __post_init__(self):
        for name in ("num_segments", "blocks_per_segment"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.checkpoint not in CHECKPOINTS:
            raise ValueError(f"checkpoint must be one of {', '.join(CHECKPOINTS)}, got {self.checkpoint!r}")

    def num_steps(self, config: SimConfig) -> int:
        """Accepted steps of the whole run."""
        return self.num_segments * self.blocks_per_segment * config.steps_per_save

    def segment_seconds(self, config: SimConfig) -> float:
        """Length of one segment, s."""
        return self.blocks_per_segment * config.steps_per_save * config.dt


class Reducer(Protocol):
    """How the samples of a run are kept. ``init`` makes the accumulator from the shapes of one
    sample (a pytree of ``jax.ShapeDtypeStruct``); ``update`` folds a sample in; ``emit``, at
    the end of each segment, returns what the segment gives (stacked along the output's leading
    axis) and the accumulator the next segment starts from."""

    def init(self, shapes: Any) -> Any: ...

    def update(self, acc: Any, sample: Any) -> Any: ...

    def emit(self, acc: Any) -> tuple[Any, Any]: ...


class Stack:
    """Keep every sample: the output is the samples with leading axes (S, B), or (S,) when the
    plan has one block per segment."""

    def __init__(self, blocks_per_segment: int):
        self._nb = blocks_per_segment

    def init(self, shapes):
        return jax.tree_util.tree_map(
            lambda sd: jnp.zeros((self._nb, *sd.shape), sd.dtype), shapes), jnp.zeros((), jnp.int32)

    def update(self, acc, sample):
        kept, j = acc
        kept = jax.tree_util.tree_map(lambda a, x: a.at[j].set(x), kept, sample)
        return kept, j + 1

    def emit(self, acc):
        kept, _ = acc
        out = jax.tree_util.tree_map(lambda a: a[0], kept) if self._nb == 1 else kept
        return (kept, jnp.zeros((), jnp.int32)), out


_IDENTITY = {"max": -jnp.inf, "min": jnp.inf, "sum": 0.0, "mean": 0.0}
_COMBINE = {"max": jnp.maximum, "min": jnp.minimum, "sum": jnp.add, "mean": jnp.add}


class SegmentReduction:
    """Reduce the B samples of each segment elementwise: ``"max"``, ``"min"``, ``"sum"`` or
    ``"mean"``; the output is one reduced sample per segment."""

    def __init__(self, how: str, blocks_per_segment: int):
        if how not in REDUCTIONS:
            raise ValueError(f"reduce must be one of {', '.join(REDUCTIONS)}, got {how!r}")
        self._how, self._nb = how, blocks_per_segment

    def init(self, shapes):
        return jax.tree_util.tree_map(
            lambda sd: jnp.full(sd.shape, _IDENTITY[self._how], sd.dtype), shapes)

    def update(self, acc, sample):
        return jax.tree_util.tree_map(_COMBINE[self._how], acc, sample)

    def emit(self, acc):
        out = jax.tree_util.tree_map(lambda a: a / self._nb, acc) if self._how == "mean" else acc
        return jax.tree_util.tree_map(lambda a: jnp.full_like(a, _IDENTITY[self._how]), acc), out


def run(params: SimParams, config: SimConfig, state: SimState, plan: Plan, sample: Callable,
        reducer: Reducer, *, acc=None, num_valid=None, first_block=0, start_time=None):
    """Integrate ``plan.num_steps(config)`` steps from ``state``, sampling after every block and
    keeping what ``reducer`` keeps.

    Args:
        params, config, state: as for :func:`hystjax.simulator.advance`.
        plan: the static :class:`Plan`.
        sample: ``sample(params, config, state) -> pytree of arrays`` after each block.
        reducer: a :class:`Reducer` (:class:`Stack`, :class:`SegmentReduction`, or the caller's).
        acc: the accumulator to start from (a previous run's, to continue it); ``reducer.init``
            of the sample's shapes when not given.
        num_valid: optional (may be traced): only the run's first ``num_valid`` steps advance
            the state; later ones repeat it.
        first_block: index of the first block in a longer run (may be traced), for
            ``num_valid`` and ``start_time``.
        start_time: optional time (s) of block 0 of that longer run, passed outside the state:
            block i then starts at ``start_time + i k dt``. Members of a vmapped batch that
            start together pass it unbatched, so the environment is computed once for all.

    Returns:
        ``(final_state, outputs, acc)``: ``outputs`` stacks what each segment emitted along a
        leading axis of length S; ``acc`` is the accumulator after the last segment's emit.

    Pure and traceable (``config`` and ``plan`` static): jit it, vmap it, differentiate it in
    either mode.
    """
    k, nb = config.steps_per_save, plan.blocks_per_segment
    prepared = prepare(params, config)

    def block(state, i):
        clock = None if start_time is None else start_time + (i * k) * config.dt
        return advance(params, config, state, k, prepared=prepared, num_valid=num_valid,
                       first_step=i * k, clock=clock)

    if plan.checkpoint != "none":
        block = jax.checkpoint(block, prevent_cse=False)

    def inner(carry, _):
        state, acc, i = carry
        state = block(state, i)
        return (state, reducer.update(acc, sample(params, config, state)), i + 1), None

    def segment(state, acc, i):
        if nb == 1:
            (state, acc, i), _ = inner((state, acc, i), None)
        else:
            (state, acc, i), _ = jax.lax.scan(inner, (state, acc, i), None, length=nb)
        acc, out = reducer.emit(acc)
        return state, acc, i, out

    if plan.checkpoint == "two-level":
        segment = jax.checkpoint(segment, prevent_cse=False)

    if acc is None:
        acc = reducer.init(jax.eval_shape(lambda s: sample(params, config, s), state))
    i0 = jnp.asarray(first_block, jnp.int32)

    def outer(carry, _):
        state, acc, i = carry
        state, acc, i, out = segment(state, acc, i)
        return (state, acc, i), out

    (state, acc, _), outputs = jax.lax.scan(outer, (state, acc, i0), None, length=plan.num_segments)
    return state, outputs, acc
