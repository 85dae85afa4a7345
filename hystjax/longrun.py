"""Losses on whole long trajectories (hundreds of thousands to millions of steps) and their
derivatives, with reverse-mode memory that grows far slower than the number of steps.

A run of ``N = S x B x k`` accepted steps is laid out as

* ``S`` **segments** (the outer ``lax.scan``), each of
* ``B`` **blocks** (the inner ``lax.scan``), each of
* ``k = config.steps_per_save`` **steps** (the innermost ``lax.scan``,
  :func:`hystjax.simulator.advance`),

integrated by the one driver of :mod:`hystjax.integrate` (whose :class:`Plan` this module
re-exports).

After every block a small **sample** is taken from the state (the absolute body rates, the
off-vertical angle, or any ``sample(params, config, state)``), and the samples of a segment are
**reduced on the fly** (max, min, sum or mean) into one value per segment: a per-orbit (or
per-interval) envelope, or a partial sum of a loss. Nothing per-step or per-block leaves the
driver; the output is ``(S, ...)``.

Memory of reverse mode (:func:`reduce_segments`, ``checkpoint=``):

* ``"none"``: no checkpointing; the backward pass keeps every step's residuals (the RK4 stages,
  the rods' stack masks, ...): memory ~ ``N x r`` with ``r`` the residuals of one step
  (tens of kB with a 128-entry reversal stack). A week of a CubeSat at 0.5 s does not fit.
* ``"block"``: each block is wrapped in ``jax.checkpoint`` (what
  :func:`hystjax.simulator.simulate` does): the backward pass keeps one state per block and
  recomputes a block's steps while differentiating it: memory ~ ``(N / k) x s + k x r``, with
  ``s`` the size of one :class:`~hystjax.simulator.SimState` (a few kB: the reversal stacks).
  Linear in N.
* ``"two-level"`` (default): the segment is checkpointed as well. The forward pass keeps only
  the ``S`` segment-initial states; the backward pass recomputes one segment at a time (keeping
  its ``B`` block states) and, inside it, one block at a time (keeping its ``k`` steps'
  residuals): memory ~ ``(S + B) x s + k x r``. With ``S ~ B ~ sqrt(N / k)``
  (:func:`plan_for`) this grows like ``sqrt(N)``; with the segments fixed by the observations
  (one per orbit or per interval) it grows with ``S + B``. The price is one extra forward pass:
  a gradient costs about three forward runs plus the backward sweep.

Forward mode needs no memory at all beyond a forward run (the tangents travel with the primal):
for a handful of parameters it is cheaper than reverse mode. :func:`value_and_jacfwd` gives the
value and the Jacobian in one pass (a batched ``jax.jvp`` per input element, the primal
computed once), and :func:`forward_mode` wraps a scalar function so that ``jax.grad`` (and so
optax, including L-BFGS's line search) obtains its gradient by forward mode.

:func:`compiled_memory` reports what XLA plans for a program (``memory_analysis()`` of the
compiled executable), so the memory of a week-long gradient can be measured without running it.

Units: as in :mod:`hystjax.simulator` (SI; samples in the units their names say: deg/s, deg).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np

from . import attitude, integrate
from .integrate import CHECKPOINTS, REDUCTIONS, Plan
from .simulator import SimConfig, SimParams, SimState, environment

__all__ = [
    "CHECKPOINTS",
    "REDUCTIONS",
    "Plan",
    "compiled_memory",
    "envelope",
    "forward_mode",
    "plan_for",
    "reduce_segments",
    "sample_abs_rates_deg",
    "sample_off_vertical_deg",
    "value_and_jacfwd",
]



def plan_for(num_steps: int, config: SimConfig, *, checkpoint: str = "two-level") -> Plan:
    """A plan of at least ``num_steps`` steps with S ~ B ~ sqrt(num_steps / k) (the layout that
    makes two-level reverse-mode memory grow like sqrt(N)); the run is rounded up to whole
    blocks and segments (``Plan.num_steps`` tells the exact count)."""
    if not (isinstance(num_steps, int) and num_steps >= 1):
        raise ValueError(f"num_steps must be a positive integer, got {num_steps!r}")
    blocks = math.ceil(num_steps / config.steps_per_save)
    per_segment = max(1, math.ceil(math.sqrt(blocks)))
    return Plan(math.ceil(blocks / per_segment), per_segment, checkpoint)


def sample_abs_rates_deg(params: SimParams, config: SimConfig, state: SimState) -> jax.Array:
    """(3,) absolute body rates |omega| relative to inertial space, body axes, deg/s (what a
    gyro reports)."""
    return jnp.abs(jnp.rad2deg(state.omega))


def sample_off_vertical_deg(params: SimParams, config: SimConfig, state: SimState) -> jax.Array:
    """The angle between the boom (+X body) and the local vertical (zenith), deg: the
    ``off_vertical`` output of :func:`hystjax.simulator.observe`, with gradients kept finite at
    0 and 180 deg (atan2 of |x_hat x r_hat| and x_hat . r_hat, double-where)."""
    env = environment(params, config, state.t)
    r_hat_b = attitude.dcm(state.q) @ (env.r_eci / jnp.linalg.norm(env.r_eci))
    s2 = r_hat_b[1] ** 2 + r_hat_b[2] ** 2
    ok = s2 > 0
    sin = jnp.where(ok, jnp.sqrt(jnp.where(ok, s2, 1.0)), 0.0)
    return jnp.rad2deg(jnp.arctan2(sin, r_hat_b[0]))


def reduce_segments(
    params: SimParams,
    config: SimConfig,
    state: SimState,
    plan: Plan,
    sample: Callable = sample_abs_rates_deg,
    reduce: str = "max",
):
    """Run ``plan.num_steps(config)`` steps from ``state`` and reduce the samples segment by
    segment.

    Args:
        params, config, state: as for :func:`hystjax.simulator.simulate`.
        plan: the static :class:`Plan` (segments, blocks per segment, checkpointing).
        sample: ``sample(params, config, state) -> pytree of arrays``, taken after every block
            of ``config.steps_per_save`` steps (not at the initial state); e.g.
            :func:`sample_abs_rates_deg` (deg/s) or :func:`sample_off_vertical_deg` (deg).
        reduce: ``"max"``, ``"min"``, ``"sum"`` or ``"mean"`` over the B samples of a segment,
            elementwise.

    Returns:
        ``(final_state, per_segment)``: ``per_segment`` is the reduced sample pytree with a
        leading axis of length S (segment i covers the blocks i B + 1 .. (i + 1) B).

    Pure and traceable (``config``, ``plan``, ``sample`` and ``reduce`` static): jit it, vmap
    it, differentiate it in either mode. Reverse-mode memory: see the module docstring.
    """
    reducer = integrate.SegmentReduction(reduce, plan.blocks_per_segment)
    final, per_segment, _ = integrate.run(params, config, state, plan, sample, reducer)
    return final, per_segment


def envelope(params: SimParams, config: SimConfig, state: SimState, plan: Plan, quantity: str = "rates"):
    """Per-segment envelope of a long run: ``(final_state, env)``.

    ``quantity="rates"``: ``env`` is (S, 3), the largest |omega| on each body axis within each
    segment, deg/s (inertial rates). ``quantity="off_vertical"``: ``env`` is (S,), the largest
    angle between the boom and the local vertical within each segment, deg. Sampled after every
    block of ``config.steps_per_save`` steps.
    """
    samplers = {"rates": sample_abs_rates_deg, "off_vertical": sample_off_vertical_deg}
    if quantity not in samplers:
        raise ValueError(f"quantity must be 'rates' or 'off_vertical', got {quantity!r}")
    return reduce_segments(params, config, state, plan, samplers[quantity], "max")


# ----------------------------------------------------------------------------------------------
# forward mode


def value_and_jacfwd(f: Callable, x):
    """``(f(x), J)`` by forward mode: ``jax.jvp`` vmapped over the unit tangents of the pytree
    ``x``, J with the output's shape followed by ``x``'s structure (as :func:`jax.jacfwd`). ``f``
    is traced once, and its value is the jvp's primal (unbatched, computed once), not a second
    run of ``f``. Memory: that of a forward run times the tangent count, nothing stored per
    step."""
    flat, unravel = jax.flatten_util.ravel_pytree(x)
    leaves, treedef = jax.tree_util.tree_flatten(x)
    splits = np.cumsum([np.size(leaf) for leaf in leaves])[:-1]

    def push(tangent):
        return jax.jvp(lambda v: f(unravel(v)), (flat,), (tangent,))

    value, jac_flat = jax.vmap(push, out_axes=(None, -1))(jnp.eye(flat.size, dtype=flat.dtype))

    def per_leaf(j):  # (out..., n) -> x's structure of (out..., leaf shape)
        parts = jnp.split(j, splits, axis=-1)
        return treedef.unflatten([p.reshape(j.shape[:-1] + np.shape(leaf))
                                  for p, leaf in zip(parts, leaves, strict=True)])

    return value, jax.tree_util.tree_map(per_leaf, jac_flat)


def forward_mode(f: Callable) -> Callable:
    """Wrap a scalar function ``f(x)`` (``x`` a pytree of arrays) so that reverse-mode
    consumers (``jax.grad``, ``jax.value_and_grad``, optax) obtain its gradient by forward mode
    (``jax.jacfwd``: one tangent per element of ``x``) instead of a backward sweep. Cheaper than
    reverse mode for a few parameters, and needs no checkpoints. The wrapped function cannot
    itself be differentiated in forward mode (it is a ``jax.custom_vjp``)."""

    @jax.custom_vjp
    def wrapped(x):
        return f(x)

    def fwd(x):
        flat, unravel = jax.flatten_util.ravel_pytree(x)
        value, g = value_and_jacfwd(lambda v: f(unravel(v)), flat)
        return value, unravel(g)

    def bwd(g, ct):
        return (jax.tree_util.tree_map(lambda a: a * ct, g),)

    wrapped.defvjp(fwd, bwd)
    return wrapped


# ----------------------------------------------------------------------------------------------
# memory


def compiled_memory(fn: Callable, *args, **kwargs) -> dict:
    """What XLA plans for ``jax.jit(fn)(*args, **kwargs)`` without running it:
    ``{"temp_bytes", "argument_bytes", "output_bytes", "generated_code_bytes", "compile_s"}``
    from ``Compiled.memory_analysis()`` (NaN where the backend does not report it). The temp
    bytes are the peak working memory of the program (e.g. the residuals a backward pass
    keeps)."""
    import time

    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args, **kwargs).compile()
    seconds = time.perf_counter() - t0
    mem = compiled.memory_analysis()
    get = lambda name: float(getattr(mem, name, float("nan"))) if mem is not None else float("nan")
    return {
        "temp_bytes": get("temp_size_in_bytes"),
        "argument_bytes": get("argument_size_in_bytes"),
        "output_bytes": get("output_size_in_bytes"),
        "generated_code_bytes": get("generated_code_size_in_bytes"),
        "compile_s": seconds,
    }
