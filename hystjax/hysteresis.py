"""The HYSTOR curve-tracing hysteresis model (GE report, 1964, section 4.2) as a pure JAX state
machine.

One rod's state (:class:`RodState`) holds a fixed-capacity stack of curve beginning points (the
report's "curve array", index JHYS), the D-A index s = +1 ascending / -1 descending, the previous
field and field increment, and the present flux density. :func:`update_rod` advances it by one
accepted ("good") integration step with a new field H, following eqs. (48)-(76):

1. Reversal detection from the product of the present and previous increments, eqs. (48)-(52);
   a zero product counts as a reversal and the present increment is set to minus the previous
   one (eq. 52), so a plateau in H changes nothing.
2. On a reversal, flip s (eq. 53) and push the previous step's (H, B) as the new beginning point
   (eqs. 58-61). Rule 2 of section 4.2.1: the new curve heads for the last prior reversal point.
3. Reversal or not, pop two entries while s (H - H_c[J-1]) >= 0, eqs. (62)-(68) (rule 3: return-
   point memory), as the report's sequential loop over the end point's position; only integers
   pass through it, so the update stays reverse-differentiable.
4. Derive the present curve from its two end points and evaluate it, eqs. (69)-(76): the lower
   and upper reference curves are chosen by the beginning flux density (eq. 70); the
   interpolation coefficient is computed at the beginning (eq. 72) and at the end (eq. 73) and
   slid parabolically in between (eq. 75); B follows from eq. (76). A beginning below curve 1
   uses the major loop with coefficient 0 (text after eq. 71).

Descending curves are computed as ascending ones in sign-flipped coordinates and B is multiplied
by s (section 4.2.1, last paragraph).

Policies where the 1964 program stopped (documented deviations; everything else is as written):

* **Beyond the tip** (replaces the stop at eq. 66). When the field reaches or passes the tip the
  rod is heading for, s H >= H_tip (exactly where the pops of eq. 65 would go below entry 2), the
  history resets to the major loop in the present direction (entries 1, 2 = s tip, -s tip) and
  B = s B_tip; ``beyond_tip_count`` counts these samples. A reversal out there stores the tip
  itself, not the field beyond it, as the new beginning point (the pushed H is clipped to
  [-H_tip, H_tip]), and B stays at that tip's value until the field comes back inside: the curve
  argument X is never taken below 0.
* **Stack overflow** (replaces the stop at eq. 56, JHYS >= 400). When a push is needed and the
  stack is full, the innermost minor loop is forgotten: the present curve's two end points (the
  top two entries, the smallest nested reversal pair) are discarded and the new beginning point
  is pushed in their place. B stays continuous and the present curve stays valid (it heads for
  the next outer reversal point); only the return-point memory of that smallest loop is lost.
  ``overflow_count`` counts the occurrences.
* **Initial flux density.** Eqs. (37)-(38) evaluate curve 1 itself at X = s (H0 - H_c2); here the
  initial B is the general curve evaluation of eqs. (69)-(76) on the J = 2 curve, which is the same
  number when curve 1 ends exactly on the tip, and which keeps B continuous at the first step
  when a fitted curve 1 misses the tip slightly.
* **Zero initial increment.** Eqs. (31) and (32) overlap at 0; a zero increment is taken as
  descending (eq. 31) and stored as -1 Oe (only its sign is ever used).
* **Rounding.** The zero-increment test of eq. (52) and the end-point test of eq. (64) treat
  differences within 16 machine epsilons of max(|H_prev|, H_tip) (about 1e-16 Oe in float64) as
  zero. A field that equals the previous one, or a stored reversal point, in exact arithmetic is
  then treated alike wherever the compiler evaluates the comparison; without it, a compiled
  program could count one sub-ulp difference as a reversal in one fusion and not in another.

Units: H in oersted (Oe), B in gauss (G), as in the report and in :class:`ReferenceCurves`.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import _pytree, precision
from .curves import ReferenceCurves, polyval

#: Default stack capacity (entries per rod). Measured with ``benchmarks/bench_hysteresis.py`` on
#: orbit-like field histories (tilted dipole, Y and Z rods, gravity-gradient libration, 16 rod
#: histories each): the deepest stack was 36 over 1000 orbits at constant libration amplitude and
#: 69 while settling from 40 to 3 degrees over 300 orbits (a decaying oscillation nests every
#: reversal inside the last). 128 entries (2 KB per rod) leave 1.9x margin over the latter and
#: 3.6x over the former; a 1000-orbit settle reaches about 150 and then forgets only its
#: smallest loops, with the overflow counted and reported.
DEFAULT_CAPACITY = 128

#: Field differences within this many machine epsilons of max(|H_prev|, H_tip) count as zero in
#: the reversal test (eq. 52) and the end-point test (eq. 64).
_ROUNDING_ULPS = 16


@_pytree.dataclass
class RodState:
    """The hysteresis state of one rod (or, with leading batch axes, of many).

    The stack capacity is the static length of the last axis of ``stack_h``.

    Attributes:
        stack_h: (capacity,) field of the curve beginning points, Oe. Entry j (1-based, as in the
            report) is at position j-1; entries beyond ``depth`` are unused.
        stack_b: (capacity,) flux density of the curve beginning points, G.
        depth: int32, J = JHYS, the number of entries in use (>= 2). The present curve begins
            at entry J and ends at entry J-1.
        direction: D-A index s, +1.0 ascending or -1.0 descending (float, dimensionless).
        h_prev: field at the last accepted step, Oe (H_HM, eq. 39).
        dh_prev: field increment of the last accepted step, Oe (H_HN; only its sign is used).
        b: flux density at the last accepted step, G (H_BL, eq. 76).
        overflow_count: int32, number of stack overflows handled by the documented policy.
        beyond_tip_count: int32, number of accepted samples at which the field was at or
            beyond the tip the rod was heading for (history reset, B = s B_tip).
    """

    stack_h: jax.Array
    stack_b: jax.Array
    depth: jax.Array
    direction: jax.Array
    h_prev: jax.Array
    dh_prev: jax.Array
    b: jax.Array
    overflow_count: jax.Array
    beyond_tip_count: jax.Array

    @property
    def capacity(self) -> int:
        """Stack capacity (static)."""
        return self.stack_h.shape[-1]


def _safe_divide(num, den, fallback):
    """num / den where den != 0, else fallback; double-where so gradients stay finite."""
    ok = den != 0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), fallback)


def interpolation_pair(curves: ReferenceCurves, h_begin, b_begin, h_end, b_end, direction):
    """The two reference curves a branch interpolates between and its interpolation coefficient
    at both ends, eqs. (69)-(73).

    Args:
        curves: the reference-curve table (Oe, G).
        h_begin, b_begin: beginning point of the branch (stack entry J), Oe and G.
        h_end, b_end: end point (stack entry J-1), Oe and G.
        direction: D-A index s (+1 ascending, -1 descending).

    Returns:
        (lower, upper, k_begin, k_end): 0-based rows of the lower and upper curve (upper =
        lower + 1) and the dimensionless coefficients of eqs. (72) and (73); a beginning below
        curve 1 gives curves 1 and 2 with both coefficients 0 (text after eq. 71).
    """
    s = direction
    coeffs = curves.coefficients
    a0 = coeffs[:, 0]
    K = coeffs.shape[0]
    sb_begin = s * b_begin
    # eq. (69): range of the new curve.
    h_range = s * (h_end - h_begin)
    # eq. (70): G_IC = a0[IC] - s B_begin for IC = 1..K-1; the first positive one is the upper
    # interpolation curve. Positive already at IC = 1: the beginning lies below the major loop
    # (text after eq. 71): curves 1 and 2 with coefficient 0. None positive: IC = K.
    # Written as K - 1 selects rather than argmax: elementwise, so it fuses with its neighbours.
    upper = jnp.asarray(K - 1, jnp.int32)
    for ic in range(K - 2, -1, -1):
        upper = jnp.where(a0[ic] - sb_begin > 0, ic, upper)
    below_major = upper == 0
    upper = jnp.where(below_major, 1, upper)
    lower = upper - 1
    # eq. (72): interpolation coefficient at the beginning point.
    k_begin = _safe_divide(sb_begin - a0[lower], a0[upper] - a0[lower], 0.0)
    # eq. (73): at the end point, from the two reference curves evaluated over the range.
    lo_end = polyval(coeffs[lower], h_range)
    up_end = polyval(coeffs[upper], h_range)
    k_end = _safe_divide(s * b_end - lo_end, up_end - lo_end, k_begin)
    k_begin = jnp.where(below_major, 0.0, k_begin)
    k_end = jnp.where(below_major, 0.0, k_end)
    return lower, upper, k_begin, k_end


class Branch(NamedTuple):
    """A curve ready to evaluate: its end points and direction with the reference-curve pair of
    eqs. (69)-(73), which do not depend on the field along it. Computed once by
    :func:`branch`, it gives B at any field with :func:`branch_flux_density`."""

    direction: jax.Array  # s, +1 ascending or -1 descending
    h_begin: jax.Array  # Oe
    b_begin: jax.Array  # G
    h_end: jax.Array  # Oe
    b_end: jax.Array  # G
    lower_coefficients: jax.Array  # (degree + 1,) of the lower reference curve, G per Oe**j
    upper_coefficients: jax.Array  # (degree + 1,) of the upper reference curve
    k_begin: jax.Array  # eq. (72), dimensionless
    k_end: jax.Array  # eq. (73), dimensionless


def branch(curves: ReferenceCurves, h_begin, b_begin, h_end, b_end, direction) -> Branch:
    """The curve from (h_begin Oe, b_begin G) to (h_end Oe, b_end G) in direction s, with its
    reference-curve pair and interpolation coefficients (eqs. 69-73)."""
    lower, upper, k_begin, k_end = interpolation_pair(curves, h_begin, b_begin, h_end, b_end,
                                                      direction)
    coeffs = curves.coefficients
    return Branch(direction, h_begin, b_begin, h_end, b_end, coeffs[lower], coeffs[upper],
                  k_begin, k_end)


def branch_flux_density(br: Branch, h):
    """Flux density (G) on the curve ``br`` at field h (Oe), eqs. (71), (75) and (76)."""
    s = br.direction
    h_range = s * (br.h_end - br.h_begin)  # eq. (69)
    # eq. (71): argument, never taken below 0 (beyond-tip policy).
    x = jnp.maximum(s * (h - br.h_begin), 0.0)
    # eq. (75): parabolically sliding interpolation coefficient.
    frac = _safe_divide(x, h_range, 0.0)
    k = br.k_begin + (br.k_end - br.k_begin) * frac**2
    # eq. (76).
    return s * (k * polyval(br.upper_coefficients, x) + (1.0 - k) * polyval(br.lower_coefficients, x))


def curve_flux_density(curves: ReferenceCurves, h_begin, b_begin, h_end, b_end, direction, h):
    """Flux density (G) on the curve from (h_begin, b_begin) to (h_end, b_end) at field h,
    eqs. (69)-(76).

    Args:
        curves: the reference-curve table (Oe, G).
        h_begin, b_begin: beginning point of the present curve (stack entry J), Oe and G.
        h_end, b_end: end point (stack entry J-1, the last prior reversal point), Oe and G.
        direction: D-A index s (+1 ascending, -1 descending).
        h: field, Oe.

    The curve passes exactly through both end points: B = b_begin at h = h_begin (X = 0) and
    B = b_end at h = h_end (X = H_E), by construction of eqs. (72), (73) and (75).
    """
    return branch_flux_density(branch(curves, h_begin, b_begin, h_end, b_end, direction), h)


def _present_flux_density(curves, stack_h, stack_b, depth, direction, h):
    top = depth - 1  # position of entry J
    return curve_flux_density(
        curves,
        stack_h[top],
        stack_b[top],
        stack_h[top - 1],
        stack_b[top - 1],
        direction,
        h,
    )


def _major_loop_stack(stack_h, stack_b, direction, curves):
    """Entries 1, 2 = the tip the rod heads for and the opposite tip (eqs. 33-36)."""
    pos = jnp.arange(stack_h.shape[-1])
    tip_h = direction * curves.h_tip
    tip_b = direction * curves.b_tip
    stack_h = jnp.where(pos == 0, tip_h, jnp.where(pos == 1, -tip_h, stack_h))
    stack_b = jnp.where(pos == 0, tip_b, jnp.where(pos == 1, -tip_b, stack_b))
    return stack_h, stack_b


def init_rod(
    curves: ReferenceCurves, h0, initial_increment, *, capacity: int = DEFAULT_CAPACITY
) -> RodState:
    """The state at the initial time (section 4.2.3.1 b, eqs. 30-39 and 45).

    The rod starts on the major loop at the initial field (rule 1), on the ascending branch if
    the initial increment is positive and on the descending one otherwise (eqs. 31-32).

    Args:
        curves: reference-curve table (Oe, G).
        h0: initial field along the rod, Oe.
        initial_increment: the artificial field increment before the initial time (eq. 30), Oe;
            only its sign is used. Zero means descending (eq. 31).
        capacity: stack capacity (static Python int, >= 4).

    Warns once per process when JAX's float64 is off (:func:`hystjax.precision.check`).
    """
    precision.check()
    if capacity < 4:
        raise ValueError(f"capacity must be at least 4 stack entries, got {capacity}")
    h0 = jnp.asarray(h0, dtype=jnp.result_type(curves.coefficients.dtype, h0))
    dtype = h0.dtype
    inc = jnp.asarray(initial_increment, dtype)
    s = jnp.where(inc > 0, 1.0, -1.0).astype(dtype)  # eqs. (31)-(32)
    zeros = jnp.zeros((capacity,), dtype)
    stack_h, stack_b = _major_loop_stack(zeros, zeros, s, curves)  # eqs. (33)-(36)
    depth = jnp.asarray(2, jnp.int32)  # eq. (45)
    at_tip = s * h0 >= curves.h_tip
    b = _present_flux_density(curves, stack_h, stack_b, depth, s, h0)
    b = jnp.where(at_tip, s * curves.b_tip, b)
    return RodState(
        stack_h=stack_h,
        stack_b=stack_b,
        depth=depth,
        direction=s,
        h_prev=h0,  # eq. (39)
        dh_prev=jnp.where(inc != 0, inc, -1.0).astype(dtype),
        b=b.astype(dtype),
        overflow_count=jnp.asarray(0, jnp.int32),
        beyond_tip_count=at_tip.astype(jnp.int32),
    )


class _Decision(NamedTuple):
    """What an accepted step to a new field decides (eqs. 48-68), before the history is written:
    the reversal and direction, the push, the pops, and the present curve's end points."""

    reversal: jax.Array  # bool: eqs. (48)-(52)
    direction: jax.Array  # s after the step, eq. (53)
    dh_present: jax.Array  # Oe, eq. (52)
    overflow: jax.Array  # bool: a push into a full stack (overflow policy)
    push_at: jax.Array  # int32: position the push writes (entry J+1, or J-1 on overflow)
    h_push: jax.Array  # Oe: the pushed beginning point (the previous field, clipped to the tips)
    depth: jax.Array  # int32: J after the push and the pops
    reset: jax.Array  # bool: the pops would go below entry 2 (beyond-tip policy)
    h_begin: jax.Array  # Oe, entry J after the step
    b_begin: jax.Array  # G
    h_end: jax.Array  # Oe, entry J-1 after the step
    b_end: jax.Array  # G


class _Reversal(NamedTuple):
    """Eqs. (48)-(53) and the push of eqs. (56)-(61) for a step to a new field."""

    tol: jax.Array  # Oe, the rounding tolerance of the discrete decisions
    reversal: jax.Array  # bool
    direction: jax.Array  # s after the step
    dh_present: jax.Array  # Oe, eq. (52)
    overflow: jax.Array  # bool: a push into a full stack
    push_at: jax.Array  # int32
    h_push: jax.Array  # Oe


def _reversal(curves: ReferenceCurves, state: RodState, h) -> _Reversal:
    # Rounding tolerance of the discrete decisions (see the module docstring): XLA may evaluate
    # the expression that produced h more than once, in different fusions, with and without
    # fused multiply-adds, so a field that equals h_prev (or a stored end point) in exact
    # arithmetic can come out a fraction of an ulp above it in one place and below it in
    # another. Differences within ``tol`` count as zero everywhere, so every use agrees.
    tol = _ROUNDING_ULPS * jnp.finfo(h.dtype).eps * jnp.maximum(jnp.abs(state.h_prev), curves.h_tip)
    # eqs. (48)-(51)
    dh_previous = state.dh_prev
    dh_present = h - state.h_prev
    dh_present = jnp.where(jnp.abs(dh_present) <= tol, 0.0, dh_present)
    product = dh_present * dh_previous
    reversal = product <= 0
    dh_present = jnp.where(product == 0, -dh_previous, dh_present)  # eq. (52)
    s = jnp.where(reversal, -state.direction, state.direction)  # eq. (53)
    # eqs. (56)-(61), with the overflow policy: forget the innermost reversal pair.
    overflow = reversal & (state.depth >= state.capacity)
    push_at = jnp.where(overflow, state.depth - 2, state.depth)  # new entry J+1 at position J
    h_push = jnp.clip(state.h_prev, -curves.h_tip, curves.h_tip)
    return _Reversal(tol, reversal, s, dh_present, overflow, push_at, h_push)


def _decide(curves: ReferenceCurves, state: RodState, h) -> _Decision:
    """Eqs. (48)-(68) with the policies of the module docstring, reading the stack only.

    The pushed entry (the previous step's point) is never an end point, and every end point the
    pops can reach lies below the push, so the decision reads the stack as it was before the
    step and the push is written afterwards (:func:`update_rod`). The pops of eqs. (62)-(68)
    are the report's loop: a ``lax.while_loop`` over the integer position of the end point.
    Only integers leave the loop and the entries it compares are read through
    ``stop_gradient``, so the update stays reverse-differentiable: the float results are
    gathered from the stack at the positions it found.
    """
    r = _reversal(curves, state, h)
    top = r.push_at - 1 + r.reversal.astype(jnp.int32)  # position of entry J before the pops

    # eqs. (62)-(68): pop two entries while s (H - H_c[J-1]) >= 0, i.e. step the end point's
    # position down by two while the field exceeds it; below position 0 the field is at or
    # beyond the tip.
    stack_h = jax.lax.stop_gradient(state.stack_h)
    sh, hh, tt = jax.lax.stop_gradient((r.direction, h, r.tol))

    def exceeded(end):
        return (end >= 0) & (sh * (hh - stack_h[jnp.maximum(end, 0)]) >= -tt)

    end = jax.lax.while_loop(exceeded, lambda end: end - 2, top - 1)
    reset = end < 0
    depth = jnp.where(reset, 2, end + 2).astype(jnp.int32)
    end = jnp.maximum(end, 0)
    pushed = r.reversal & (end + 1 == r.push_at)  # no pops after a push: entry J is the push
    h_begin = jnp.where(pushed, r.h_push, state.stack_h[end + 1])
    b_begin = jnp.where(pushed, state.b, state.stack_b[end + 1])
    tip_h, tip_b = r.direction * curves.h_tip, r.direction * curves.b_tip
    return _Decision(
        reversal=r.reversal, direction=r.direction, dh_present=r.dh_present,
        overflow=r.overflow, push_at=r.push_at, h_push=r.h_push, depth=depth, reset=reset,
        h_begin=jnp.where(reset, -tip_h, h_begin), b_begin=jnp.where(reset, -tip_b, b_begin),
        h_end=jnp.where(reset, tip_h, state.stack_h[end]),
        b_end=jnp.where(reset, tip_b, state.stack_b[end]),
    )


def _flux_density(curves, d: _Decision, h):
    """B (G) at field h (Oe) on the present curve after decision ``d``, eqs. (69)-(76)."""
    b = curve_flux_density(curves, d.h_begin, d.b_begin, d.h_end, d.b_end, d.direction, h)
    return jnp.where(d.reset, d.direction * curves.b_tip, b)


class Branches(NamedTuple):
    """The two curves the next accepted step of a rod can follow without popping its history:
    ``keep`` (no reversal: the present curve, entries J and J-1) and ``turn`` (a reversal: from
    the previous step's point to entry J). They depend on the committed state only, so a step
    computes them once (:func:`branches`) for all its stage evaluations and its commit."""

    keep: Branch
    turn: Branch


def branches(curves: ReferenceCurves, state: RodState) -> Branches:
    """The ``keep`` and ``turn`` curves of one rod's next step (see :class:`Branches`)."""
    top = state.depth - 1
    h_top, b_top = state.stack_h[top], state.stack_b[top]
    keep = branch(curves, h_top, b_top, state.stack_h[top - 1], state.stack_b[top - 1],
                  state.direction)
    h_push = jnp.clip(state.h_prev, -curves.h_tip, curves.h_tip)
    turn = branch(curves, h_push, state.b, h_top, b_top, -state.direction)
    return Branches(keep, turn)


def _common(curves, state: RodState, br: Branches, h):
    """The step to field h in the common case, where the field does not pass the chosen curve's
    end point and a push finds room: the decision, B (G), and whether the case applies."""
    r = _reversal(curves, state, h)
    cur = jax.tree_util.tree_map(lambda t, k: jnp.where(r.reversal, t, k), br.turn, br.keep)
    # eq. (64) at the first end point: no pop when s (H - H_c[J-1]) < 0
    applies = ~r.overflow & (r.direction * (h - cur.h_end) < -r.tol)
    d = _Decision(
        reversal=r.reversal, direction=r.direction, dh_present=r.dh_present,
        overflow=r.overflow, push_at=r.push_at, h_push=r.h_push,
        depth=state.depth + r.reversal.astype(jnp.int32), reset=jnp.zeros_like(r.reversal),
        h_begin=cur.h_begin, b_begin=cur.b_begin, h_end=cur.h_end, b_end=cur.b_end,
    )
    return d, branch_flux_density(cur, h), applies


def _full(curves, state: RodState, br, h):
    del br
    d = _decide(curves, state, h)
    return d, _flux_density(curves, d, h)


def _resolve(curves, state: RodState, h, br: Branches | None, rods_axis: bool,
             branching: bool = True):
    """The decision and B for a step to field h: the common case (:func:`_common`) from the
    precomputed branches, and eqs. (62)-(68) in full (:func:`_decide`) only where it does not
    apply. With ``rods_axis`` the state holds several rods along a leading axis; the full path
    then runs, for all of them, only when one needs it (a ``lax.cond`` on whether any does;
    under an outer ``vmap`` both paths run and each rod takes its own). ``branching`` False:
    the full path alone, for every step (cheaper under ``vmap``)."""
    per_rod = (lambda f: jax.vmap(f, in_axes=(None, 0, None, 0))) if rods_axis else (lambda f: f)
    if not branching:
        return per_rod(_full)(curves, state, None, h)
    per_rod = (lambda f: jax.vmap(f, in_axes=(None, 0, 0, 0))) if rods_axis else (lambda f: f)
    if br is None:
        br = (jax.vmap(branches, in_axes=(None, 0)) if rods_axis else branches)(curves, state)
    d, b, applies = per_rod(_common)(curves, state, br, h)
    # Only the pops' results differ between the two paths; the reversal and the push (eqs.
    # 48-61) are the same expressions of the same state in both, so they stay outside the
    # ``lax.cond``, whose every output costs a copy in the steps that skip the full path.
    popped = ("depth", "reset", "h_begin", "b_begin", "h_end", "b_end")

    def common(_):
        return tuple(getattr(d, f) for f in popped), b

    def full(_):
        dd, bb = per_rod(_full)(curves, state, br, h)
        return jax.tree_util.tree_map(lambda c, f: jnp.where(applies, c, f), common(None),
                                      (tuple(getattr(dd, f) for f in popped), bb))

    fields, b = jax.lax.cond(jnp.all(applies), common, full, None)
    return d._replace(**dict(zip(popped, fields))), b


def _push(stack, at, value, write, select: bool = False):
    """``stack`` with ``value`` at position ``at`` where ``write`` (``at`` may be one past the
    end when ``write`` is false). By default a dynamic update of one entry: a select over the
    whole stack lets XLA fuse the computation of ``value`` into the select and repeat it for
    every entry. ``select``: the select, which is cheaper under ``vmap``, where the dynamic
    update becomes a scatter."""
    if select:
        return jnp.where(write & (jnp.arange(stack.shape[-1]) == at), value, stack)
    at = jnp.minimum(at, stack.shape[-1] - 1)
    return jax.lax.dynamic_update_index_in_dim(stack, jnp.where(write, value, stack[at]), at, 0)


def _reset(stack, write, tip):
    """``stack`` with entries 1, 2 = ``tip``, ``-tip`` where ``write`` (eqs. 33-36)."""
    head = jnp.where(write, jnp.stack([tip, -tip]), stack[:2])
    return jax.lax.dynamic_update_slice_in_dim(stack, head, 0, axis=0)


def _commit(curves, state: RodState, d: _Decision, b, h, select: bool = False) -> RodState:
    # the push (eqs. 58-61), then the major loop's entries 1, 2 on a reset (eqs. 33-36)
    stack_h = _push(state.stack_h, d.push_at, d.h_push, d.reversal, select)
    stack_b = _push(state.stack_b, d.push_at, state.b, d.reversal, select)
    stack_h = _reset(stack_h, d.reset, d.direction * curves.h_tip)
    stack_b = _reset(stack_b, d.reset, d.direction * curves.b_tip)
    return RodState(
        stack_h=stack_h,
        stack_b=stack_b,
        depth=d.depth,
        direction=d.direction,
        h_prev=h,  # eq. (39)
        dh_prev=d.dh_present,
        b=b,
        overflow_count=state.overflow_count + d.overflow.astype(jnp.int32),
        beyond_tip_count=state.beyond_tip_count + d.reset.astype(jnp.int32),
    )


def update_rod(curves: ReferenceCurves, state: RodState, h) -> RodState:
    """Advance one rod by one accepted integration step to the new field ``h`` (Oe), eqs.
    (48)-(76) of section 4.2.3.2 with the policies in the module docstring.

    Pure and traceable: no Python control flow on traced values, so it runs under ``jit``,
    ``vmap`` and ``lax.scan`` and is differentiable (forward and reverse) with respect to the
    table, the tip values and the field. Returns the new state; its ``b`` is the flux density (G).
    Its cost does not grow with the stack's capacity: it reads the entries the pops reach and
    writes at most three. For several rods at once use :func:`update_rods`, which takes the full
    path of eqs. (62)-(68) only when one of them needs it.
    """
    h = jnp.asarray(h, state.h_prev.dtype)
    d, b = _resolve(curves, state, h, None, rods_axis=False)
    return _commit(curves, state, d, b, h)


def update_rods(curves: ReferenceCurves, rods: RodState, h, br: Branches | None = None, *,
                branching: bool = True) -> RodState:
    """:func:`update_rod` for rods stacked along a leading axis (one table), with fields ``h``
    (Oe) of that length.

    Args:
        br: the rods' :func:`branches` at this state, when the caller has them already (a
            stepper that also peeks); computed here otherwise.
        branching: take the full path of eqs. (62)-(68) only in a step where some rod needs it
            (its field passes the end point of the curve it follows, or a push finds its stack
            full) and otherwise evaluate the curves of ``br``: one ``lax.cond``, which skips the
            full path in most steps of a trajectory. False: the full path every step and the
            push written as a select over the stack, the same work in every step, which is
            cheaper when the caller vmaps over members (a branch on a member's value then runs
            both sides, and a one-entry write becomes a scatter). The two agree to rounding.
    """
    h = jnp.asarray(h, rods.h_prev.dtype)
    d, b = _resolve(curves, rods, h, br, rods_axis=True, branching=branching)
    commit = functools.partial(_commit, select=not branching)
    return jax.vmap(commit, in_axes=(None, 0, 0, 0, 0))(curves, rods, d, b, h)


def peek_flux_density(curves: ReferenceCurves, state: RodState, h):
    """Flux density (G) the rod would have if the next accepted step brought the field ``h``
    (Oe), without committing any history. For integrators that evaluate B at intermediate
    stages of a step (the report instead uses the B of the most recent accepted step)."""
    h = jnp.asarray(h, state.h_prev.dtype)
    return _resolve(curves, state, h, None, rods_axis=False)[1]


def peek_rods(curves: ReferenceCurves, rods: RodState, h, br: Branches | None = None, *,
              branching: bool = True):
    """:func:`peek_flux_density` for rods stacked along a leading axis (``br`` and
    ``branching`` as in :func:`update_rods`); returns B (G) per rod."""
    h = jnp.asarray(h, rods.h_prev.dtype)
    return _resolve(curves, rods, h, br, rods_axis=True, branching=branching)[1]
