"""Trace a rod's flux density for a given field history (``jnp`` array in, B array out)."""

from __future__ import annotations

import functools
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from . import _pytree, rodmodel
from .hysteresis import DEFAULT_CAPACITY


@_pytree.dataclass
class TraceResult:
    """A traced field history.

    Attributes:
        b: (N,) flux density at each sample, G; ``b[0]`` is the initial value.
        depth: (N,) int32 stack depth J after each sample.
        direction: (N,) D-A index s after each sample (+1 ascending, -1 descending).
        final: the rod model's state after the last sample (to continue tracing from).
    """

    b: jax.Array
    depth: jax.Array
    direction: jax.Array
    final: object

    @property
    def overflow_count(self) -> jax.Array:
        """Number of stack overflows (int32)."""
        return self.final.overflow_count

    @property
    def beyond_tip_count(self) -> jax.Array:
        """Number of samples at or beyond the tip the rod was heading for (int32)."""
        return self.final.beyond_tip_count


def initial_increment_of(fields_oe) -> jax.Array:
    """The artificial increment before the first sample of a bare field sequence: the first
    non-zero difference H_k - H_(k-1), or -1 (descending, eq. 31) if the field never changes.
    Oe; only the sign matters."""
    fields_oe = jnp.asarray(fields_oe)
    if fields_oe.shape[0] < 2:
        return jnp.asarray(-1.0, fields_oe.dtype)
    diffs = fields_oe[1:] - fields_oe[:-1]
    nonzero = diffs != 0
    return jnp.where(jnp.any(nonzero), diffs[jnp.argmax(nonzero)], -1.0)


def trace_from(model: rodmodel.Model, state, fields_oe) -> TraceResult:
    """Continue tracing ``model`` (any :mod:`hystjax.rodmodel` model) from ``state`` through the
    fields ``fields_oe`` (Oe, shape (N,)), one per accepted step. ``b[i]`` is the flux density
    (G) after sample i."""

    def step(state, h):
        state = rodmodel.update(model, state, h)
        return state, (state.b, state.depth, state.direction)

    final, (b, depth, direction) = jax.lax.scan(step, state, jnp.asarray(fields_oe))
    return TraceResult(b=b, depth=depth, direction=direction, final=final)


@functools.partial(jax.jit, static_argnames=("capacity",))
def trace(
    model: rodmodel.Model,
    fields_oe,
    *,
    initial_increment=None,
    capacity: int = DEFAULT_CAPACITY,
) -> TraceResult:
    """Trace the flux density of a rod for the field history ``fields_oe``.

    The rod starts on the major loop at ``fields_oe[0]`` (rule 1 of section 4.2.1); each later
    sample is one accepted step of :func:`hystjax.rodmodel.update` (for a GE table,
    :func:`hystjax.hysteresis.update_rod`). Pure and jitted (``capacity`` static): a repeated
    call with the same kind of model and the same number of samples runs the program compiled
    the first time (called bare, a scan is compiled anew at every call). ``jax.vmap`` it over
    rods or batches, and differentiate it with ``jax.grad``/``jax.jvp``.

    Args:
        model: the rod model: a GE reference-curve table (Oe, G) or any
            :class:`hystjax.rodmodel.RodModel`.
        fields_oe: (N,) applied field along the rod at each accepted step, Oe, N >= 1.
        initial_increment: artificial field increment before the first sample (eq. 30), Oe; only
            its sign is used (> 0 ascending, <= 0 descending). Default: the first non-zero
            difference of ``fields_oe`` (descending if there is none).
        capacity: stack capacity per rod (static Python int, >= 4).

    Returns:
        :class:`TraceResult` with ``b`` (G) of shape (N,).
    """
    fields_oe = jnp.asarray(fields_oe)
    if fields_oe.ndim != 1 or fields_oe.shape[0] < 1:
        raise ValueError(f"fields_oe must have shape (N,) with N >= 1, got {fields_oe.shape}")
    if initial_increment is None:
        initial_increment = initial_increment_of(fields_oe)
    state = rodmodel.init(model, fields_oe[0], initial_increment, capacity=capacity)
    rest = trace_from(model, state, fields_oe[1:])
    return TraceResult(
        b=jnp.concatenate([state.b[None], rest.b]),
        depth=jnp.concatenate([state.depth[None], rest.depth]),
        direction=jnp.concatenate([state.direction[None], rest.direction]),
        final=rest.final,
    )


def health_messages(state, *, name: str = "rod") -> list[str]:
    """Plain-language warnings for a finished run's rod state(s) (any batch shape): stack
    overflows, samples beyond the major-loop tip, and non-finite flux density. Empty if healthy.
    Call it outside ``jit``."""
    overflow = int(np.sum(np.asarray(state.overflow_count)))
    beyond = int(np.sum(np.asarray(state.beyond_tip_count)))
    finite = bool(np.all(np.isfinite(np.asarray(state.b))))
    messages = []
    if not finite:
        messages.append(f"{name}: non-finite flux density in the final state")
    if overflow:
        messages.append(
            f"{name}: reversal stack overflowed {overflow} time(s) (capacity {state.capacity}); "
            "the innermost minor loops were forgotten. Raise the capacity to keep them."
        )
    coarse = int(np.sum(np.asarray(getattr(state, "coarse_step_count", 0))))
    if coarse:
        messages.append(
            f"{name}: {coarse} accepted step(s) moved the field too far for the rod model's "
            "sub-steps (more than k / 4 each); its integration is inaccurate there. Raise the "
            "model's substeps setting.")
    if beyond:
        messages.append(
            f"{name}: field at or beyond the major-loop tip on {beyond} sample(s); B was held at "
            "+/-B_tip there. The reference curves do not cover this field range."
        )
    return messages


def warn_health(state, *, name: str = "rod") -> None:
    """Issue :func:`health_messages` as ``RuntimeWarning``s; raise ``FloatingPointError`` if
    the flux density is not finite."""
    for message in health_messages(state, name=name):
        if "non-finite" in message:
            raise FloatingPointError(message)
        warnings.warn(message, RuntimeWarning, stacklevel=2)
