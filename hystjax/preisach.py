"""The classical Preisach rod model (F. Preisach, Z. Phys. 94, 277, 1935; in the form of I. D.
Mayergoyz, *Mathematical Models of Hysteresis*, 1991, chapter 1), with its Everett function as
a table: return-point memory and congruent minor loops by construction, identified directly
from first-order reversal curves.

Written in gauss and oersted with J = 4 pi M (G), so that B = H_i + J. The output J of a
continuum of rectangular hysterons (up-switching field alpha >= down-switching field beta) is
carried by the Everett function E(alpha, beta) (G), the mass of the hysterons inside the
triangle beta <= b' <= a' <= alpha. Mayergoyz's branch formulas (sections 1.2-1.3): from a
reversal point (H_r, J_r) the present branch is

    J(H) = J_r + 2 E(H, H_r)    rising from a minimum H_r,
    J(H) = J_r - 2 E(H_r, H)    falling from a maximum H_r.

The table is the antisymmetric extension E(beta, alpha) = -E(alpha, beta), so both read
J(H) = J_r + 2 E(H, H_r), and E(H, H) = 0 on the diagonal. ``everett[i, j]`` is E(x_i, x_j) on
the uniform grid x_k = -h_t + 2 h_t k / (N - 1), interpolated bilinearly: J is continuous and
linear in the table (so a fit to traced data is a linear least-squares problem,
:mod:`fitting.everett`) and piecewise linear in H along a branch. A reversible (single-valued)
part of J is an Everett function of the form Q(alpha) - Q(beta) and needs no separate term.
Beyond the grid, |H_i| >= h_t, every hysteron is switched and J = +-E(h_t, -h_t).

Memory: the stack of dominant reversal points (alternating extrema, each nested inside the
last), with the wiping-out rule: a field that passes the extremum two entries down removes
that pair. It is the GE tracer's stack (:mod:`hystjax.hysteresis`) with the same policies:

* entries 1, 2 are the tip the rod heads for and the opposite tip, and a field at or beyond
  the tip it heads for resets the history to the major loop (``beyond_tip_count``); there J is
  saturated and B keeps rising with the field's own H_i;
* a push into a full stack forgets the innermost reversal pair (``overflow_count``): B stays
  continuous, only that smallest loop's return point is lost;
* field differences within 16 machine epsilons count as zero, so a plateau changes nothing.

Demagnetisation: a rod whose table is the material's (ring-sample, internal-field data) feels
H_i = H_e - D_M B in the applied field H_e along it (the report's eq. 1; D_M in Oe/G, which is
the SI demagnetising factor of a soft rod, where B and J differ by H_i). Along a branch
H_e = (1 + D_M) H_i + D_M J(H_i) is increasing and piecewise linear in H_i, so each evaluation
solves it exactly: the grid node values of that sum on the branch locate the cell that holds
the root, and the root in that cell is linear. The reversal and wiping-out decisions compare
applied fields, which is exact because H_i moves with H_e. D = 0: the table is the rod's own
loop in the applied field, as the GE tables are.

Cost: a step computes once, from the committed state, the segment of each branch it can follow
(no reversal, or a reversal at the last field): the grid cell of the last internal field, on
which J is linear in H_i (:meth:`Preisach.branches`). A stage or commit that stays on its
segment costs a few scalar operations; the full step (the wiping-out pops down the stack and
the solve over every node of the branch) runs only where a field passes a reversal point,
leaves its cell or finds the stack full, through one ``lax.cond`` as the GE tracer does. Units: H in oersted, J, B and E in gauss.
"""

from __future__ import annotations

import math
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _pytree, precision
from .rodmodel import RodModel

#: Field differences within this many machine epsilons of max(|H_prev|, tip) count as zero.
_ROUNDING_ULPS = 16
#: A grid node within this fraction of a cell of a branch's beginning counts as behind it, so
#: that no cell a step is solved in has a length of a rounding error (where fused and unfused
#: code would round differently, and the root would be noise).
_NODE_EPS = 1e-9
#: The antisymmetry ``create`` accepts: |E + E^T| within this fraction of max |E|.
ANTISYMMETRY_TOLERANCE = 1e-9


@_pytree.dataclass
class PreisachState:
    """One Preisach rod's state (or, with leading axes, many). The stack capacity is the static
    length of the last axis of ``stack_h``.

    Attributes:
        stack_h: (capacity,) applied field H_e at the reversal points, Oe; position 0 is the
            tip the rod heads for, 1 the opposite tip.
        stack_hi: (capacity,) the internal field H_i there, Oe (the table's argument).
        stack_j: (capacity,) J = B - H_i there, G.
        depth: int32, the entries in use (>= 2); the present branch begins at position depth-1.
        direction: +1.0 if the field last rose, -1.0 if it last fell.
        h_prev: applied field at the last accepted step, Oe.
        h_i: internal field there, Oe.
        j: J there, G.
        b: flux density there, B = H_i + J, G.
        overflow_count: int32, pushes into a full stack (the innermost pair forgotten).
        beyond_tip_count: int32, accepted samples at or beyond the tip the rod headed for.
    """

    stack_h: jax.Array
    stack_hi: jax.Array
    stack_j: jax.Array
    depth: jax.Array
    direction: jax.Array
    h_prev: jax.Array
    h_i: jax.Array
    j: jax.Array
    b: jax.Array
    overflow_count: jax.Array
    beyond_tip_count: jax.Array

    @property
    def capacity(self) -> int:
        return self.stack_h.shape[-1]


class Segment(NamedTuple):
    """The piece of a branch a step is expected to stay on: the grid cell of the last accepted
    internal field, from its start ``x_a`` (the branch's beginning, when that lies in the cell)
    to its far node ``x_b`` in the branch's direction (Oe), with J there (``j_a``, ``j_b``, G);
    the branch's direction ``s`` and the applied field ``h_end`` (Oe) of the reversal point it
    heads for. J is linear in H_i on it, so a step that stays on it costs a handful of
    operations."""

    s: jax.Array
    h_end: jax.Array
    x_a: jax.Array
    j_a: jax.Array
    x_b: jax.Array
    j_b: jax.Array


class Branches(NamedTuple):
    """The segments of the two branches the next step of a rod can follow without wiping
    anything out: ``keep`` (no reversal) and ``turn`` (a reversal at the last accepted field).
    They depend on the committed state only, so a step computes them once
    (:meth:`Preisach.step_cache`) for its stage peeks and its commit."""

    keep: Segment
    turn: Segment


class _Step(NamedTuple):
    """What a step to a new applied field decides, before the state is written."""

    h: jax.Array  # Oe
    s: jax.Array  # direction after the step
    reversal: jax.Array  # bool
    overflow: jax.Array  # bool: a push into a full stack
    push_at: jax.Array  # int32: where the push writes
    push: tuple  # (H_e, H_i, J) of the reversal point pushed
    reset: jax.Array  # bool: at or beyond the tip
    depth: jax.Array  # int32 after the step
    h_i: jax.Array  # Oe
    j: jax.Array  # G


def _safe_divide(num, den, fallback):
    ok = den != 0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), fallback)


@_pytree.dataclass
class Preisach(RodModel):
    """The Preisach model's parameters (trainable arrays).

    Attributes:
        everett: (N, N) the Everett function E(x_i, x_j) on the grid x_k = -h_t + 2 h_t k /
            (N - 1), G; antisymmetric, N >= 3. E(h_t, -h_t) is J at the tip.
        h_t: the grid's half-width, Oe (> 0): the internal field of the major loop's tip.
        d_m: the demagnetising factor D_M of H_i = H_e - D_M B, Oe/G (0 <= D_M < 1); 0 for a
            table of the rod as a whole, in the applied field.
    """

    everett: jax.Array
    h_t: jax.Array
    d_m: jax.Array

    name: ClassVar[str] = "preisach"
    #: The parameters in files: name -> the quantity it is (``everett`` is an N x N array).
    parameters: ClassVar[dict[str, str]] = {"everett": "B", "h_t": "H"}
    array_parameters: ClassVar[frozenset[str]] = frozenset({"everett"})
    demagnetizing: ClassVar[bool] = True

    @classmethod
    def create(cls, everett, h_t, *, d_m=0.0, source: str = "model"):
        """Check plain numbers (``everett`` an N x N nested list or array in G, antisymmetric;
        ``h_t`` in Oe; ``d_m`` in Oe/G) and build the model; a bad value raises ValueError
        with a one-line message naming ``source`` and the field."""
        try:
            table = np.asarray(everett, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{source}: everett must be a square table of numbers") from None
        if table.ndim != 2 or table.shape[0] != table.shape[1] or table.shape[0] < 3:
            raise ValueError(f"{source}: everett must be a square table of at least 3 x 3 "
                             f"numbers, got shape {table.shape}")
        if not np.all(np.isfinite(table)):
            raise ValueError(f"{source}: everett holds a value that is not a finite number")
        scale = float(np.max(np.abs(table)))
        if scale == 0:
            raise ValueError(f"{source}: everett is all zeros (a rod with no magnetisation)")
        mismatch = float(np.max(np.abs(table + table.T)))
        if mismatch > ANTISYMMETRY_TOLERANCE * scale:
            raise ValueError(f"{source}: everett must be antisymmetric (E[j][i] = -E[i][j]); "
                             f"|E + E^T| reaches {mismatch:.3g} G of {scale:.3g} G")
        values = {}
        for field, v, low, high in (("h_t", h_t, 0.0, math.inf), ("d_m", d_m, 0.0, 1.0)):
            try:
                x = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"{source}: {field} {v!r} is not a number") from None
            ok = math.isfinite(x) and (x > low if field == "h_t" else low <= x < high)
            if not ok:
                rule = "a positive number" if field == "h_t" else "in [0, 1)"
                raise ValueError(f"{source}: {field} {v!r} must be {rule}")
            values[field] = x
        if table[-1, 0] <= 0:
            raise ValueError(f"{source}: everett's corner E(h_t, -h_t) = {table[-1, 0]:g} G "
                             "must be positive (J at the tip)")
        return cls(jnp.asarray(0.5 * (table - table.T)), jnp.asarray(values["h_t"]),
                   jnp.asarray(values["d_m"]))

    @property
    def nodes(self) -> int:
        """N, the grid's nodes per axis (static)."""
        return self.everett.shape[-1]

    @property
    def spacing(self):
        """The grid spacing 2 h_t / (N - 1), Oe."""
        return 2.0 * self.h_t / (self.nodes - 1)

    def grid(self):
        """The grid x_k, Oe."""
        return -self.h_t + self.spacing * jnp.arange(self.nodes)

    @property
    def j_tip(self):
        """J at the tip, E(h_t, -h_t), G."""
        return self.everett[-1, 0]

    @property
    def h_tip_applied(self):
        """The applied field of the major loop's tip, h_t + D_M B_tip, Oe."""
        return self.h_t + self.d_m * (self.h_t + self.j_tip)

    def _saturated(self, h, s):
        """(H_i, J) at applied field ``h`` (Oe) beyond the tip in direction ``s``."""
        j = s * self.j_tip
        return (h - self.d_m * j) / (1.0 + self.d_m), j

    def _column(self, beta):
        """E(x_k, beta) for every grid node x_k (G), interpolated at beta (Oe), clamped to the
        grid: minus the table's rows there, E(x_k, beta) = -E(beta, x_k), since a row is
        contiguous in memory and a column is not (the same numbers: the table is exactly
        antisymmetric, as :meth:`create` and :func:`fitting.everett.solve` make it)."""
        c = jnp.clip((beta + self.h_t) / self.spacing, 0.0, self.nodes - 1.0)
        j0 = jnp.clip(jnp.floor(c), 0, self.nodes - 2).astype(jnp.int32)
        t = c - j0
        return -((1.0 - t) * self.everett[j0] + t * self.everett[j0 + 1]), c

    def _on_branch(self, hb_i, jb, s, h):
        """(H_i, J) at applied field ``h`` (Oe) on the branch that begins at internal field
        ``hb_i`` (Oe) with J = ``jb`` (G) and moves in direction ``s``: the root of
        (1 + D_M) H_i + D_M J(H_i) = h with J(H_i) = jb + 2 E(H_i, hb_i), exact in the cell
        that the values of that sum at every grid node bracket it in."""
        d = self.d_m
        x = self.grid()
        v, c = self._column(hb_i)
        j_nodes = jb + 2.0 * v
        g = (1.0 + d) * x + d * j_nodes - h
        g_begin = (1.0 + d) * hb_i + d * jb - h
        # nodes ahead of the beginning by more than _NODE_EPS of a cell (a node within
        # rounding of it would make a cell of zero length, whose root is noise)
        ahead = s * (jnp.arange(self.nodes) - c) > _NODE_EPS
        count = jnp.sum(ahead & (s * g < 0)).astype(jnp.int32)
        step = s.astype(jnp.int32)
        first = jnp.where(s > 0, jnp.floor(c + _NODE_EPS) + 1,
                          jnp.ceil(c - _NODE_EPS) - 1).astype(jnp.int32)
        right = jnp.clip(first + step * count, 0, self.nodes - 1)
        left = jnp.clip(right - step, 0, self.nodes - 1)
        none = count == 0
        x_l = jnp.where(none, hb_i, x[left])
        g_l = jnp.where(none, g_begin, g[left])
        j_l = jnp.where(none, jb, j_nodes[left])
        f = _safe_divide(g_l, g_l - g[right], 0.0)
        behind = s * g_begin >= 0  # at or behind the beginning point: J stays there
        h_i = jnp.where(behind, (h - d * jb) / (1.0 + d), x_l + f * (x[right] - x_l))
        j = jnp.where(behind, jb, j_l + f * (j_nodes[right] - j_l))
        return h_i, j

    def _segment(self, hb_i, jb, s, h_end, near) -> Segment:
        """The :class:`Segment` of the branch from (``hb_i``, ``jb``) (Oe, G) in direction
        ``s``, ending at applied field ``h_end`` (Oe), in the cell of internal field ``near``
        (Oe, on the branch)."""
        n, dx = self.nodes, self.spacing
        up = s > 0
        pos = (near + self.h_t) / dx
        cell = jnp.where(up, jnp.clip(jnp.floor(pos + _NODE_EPS), 0, n - 2),
                         jnp.clip(jnp.ceil(pos - _NODE_EPS), 1, n - 1))
        k_a = cell.astype(jnp.int32)
        k_b = k_a + s.astype(jnp.int32)
        c = jnp.clip((hb_i + self.h_t) / dx, 0.0, n - 1.0)
        j0 = jnp.clip(jnp.floor(c), 0, n - 2).astype(jnp.int32)
        t = c - j0
        rows = jnp.stack([k_a, k_b])
        e = (1.0 - t) * self.everett[rows, j0] + t * self.everett[rows, j0 + 1]
        x_near = -self.h_t + dx * k_a
        start_in = s * (hb_i - x_near) >= 0  # the beginning lies in the cell
        return Segment(s, h_end, jnp.where(start_in, hb_i, x_near),
                       jnp.where(start_in, jb, jb + 2.0 * e[0]), -self.h_t + dx * k_b,
                       jb + 2.0 * e[1])

    def _on_segment(self, seg: Segment, h):
        """(H_i, J, on): the root of (1 + D_M) H_i + D_M J = ``h`` (Oe) on the segment's line,
        and whether it lies on the segment."""
        d = self.d_m
        g_a = (1.0 + d) * seg.x_a + d * seg.j_a - h
        g_b = (1.0 + d) * seg.x_b + d * seg.j_b - h
        f = _safe_divide(g_a, g_a - g_b, -1.0)
        return (seg.x_a + f * (seg.x_b - seg.x_a), seg.j_a + f * (seg.j_b - seg.j_a),
                (f >= 0) & (f <= 1))

    def _motion(self, state: PreisachState, h):
        """(h, tol, s, reversal, overflow, push_at, push) of a step to applied field ``h`` (Oe):
        the direction after it, whether it reverses, and the reversal point it would push."""
        h = jnp.asarray(h, state.b.dtype)
        h_te = self.h_tip_applied
        tol = _ROUNDING_ULPS * jnp.finfo(h.dtype).eps * jnp.maximum(jnp.abs(state.h_prev), h_te)
        dh = h - state.h_prev
        moved = jnp.abs(dh) > tol
        s = jnp.where(moved, jnp.sign(dh), state.direction).astype(h.dtype)
        reversal = moved & (s != state.direction)
        overflow = reversal & (state.depth >= state.capacity)
        push_at = jnp.where(overflow, state.depth - 2, state.depth)
        push = (jnp.clip(state.h_prev, -h_te, h_te), jnp.clip(state.h_i, -self.h_t, self.h_t),
                state.j)
        return h, tol, s, reversal, overflow, push_at, push

    def branches(self, state: PreisachState) -> Branches:
        """The ``keep`` and ``turn`` segments of one rod's next step (see :class:`Branches`)."""
        top = state.depth - 1
        keep = self._segment(state.stack_hi[top], state.stack_j[top], state.direction,
                             state.stack_h[top - 1], state.h_i)
        h_te = self.h_tip_applied
        hb = jnp.clip(state.h_i, -self.h_t, self.h_t)
        turn = self._segment(hb, state.j, -state.direction,
                             jnp.clip(state.stack_h[top], -h_te, h_te), hb)
        return Branches(keep, turn)

    def _common(self, state: PreisachState, brs: Branches, h):
        """The step in the common case, where the field stays on the segment of the branch it
        follows (so it passes no reversal point) and a push finds room: (the step, whether the
        case applies)."""
        h, tol, s, reversal, overflow, push_at, push = self._motion(state, h)
        seg = jax.tree_util.tree_map(lambda t, k: jnp.where(reversal, t, k), brs.turn, brs.keep)
        h_i, j, on = self._on_segment(seg, h)
        applies = ~overflow & (s * (h - seg.h_end) < -tol) & on
        depth = state.depth + reversal.astype(jnp.int32)
        return _Step(h, s, reversal, overflow, push_at, push, jnp.zeros_like(reversal), depth,
                     h_i, j), applies

    def _full(self, state: PreisachState, h) -> _Step:
        """The step to applied field ``h`` (Oe) in full: the reversal and push, the wiping-out
        pops, the reset at the tip, and (H_i, J) on the resulting branch."""
        h, tol, s, reversal, overflow, push_at, push = self._motion(state, h)
        top = jnp.where(reversal, push_at, state.depth - 1)  # the branch's beginning, pre-pops
        # wiping out: step the end point down by two entries while the field passes it (the
        # extrema are nested, so the ends it passes are the topmost ones). A while loop over
        # the integer position, as the GE tracer's pops: it reads the one or two entries a step
        # reaches, not the whole stack; only the integer leaves it and the entries it compares
        # are read through stop_gradient, so the step stays reverse-differentiable.
        stack_h, hh, ss, tt = jax.lax.stop_gradient((state.stack_h, h, s, tol))

        def passes(end):
            return (end >= 0) & (ss * (hh - stack_h[jnp.maximum(end, 0)]) >= -tt)

        end = jax.lax.while_loop(passes, lambda end: end - 2, top - 1)
        count = (top - 1 - end) // 2
        reset = end < 0
        begin = jnp.maximum(end + 1, 0)
        pushed = reversal & (count == 0)
        hb_i = jnp.where(pushed, push[1], state.stack_hi[begin])
        jb = jnp.where(pushed, push[2], state.stack_j[begin])
        hb_i = jnp.where(reset, -s * self.h_t, hb_i)
        jb = jnp.where(reset, -s * self.j_tip, jb)
        h_i, j = self._on_branch(hb_i, jb, s, h)
        h_sat, j_sat = self._saturated(h, s)
        h_i, j = jnp.where(reset, h_sat, h_i), jnp.where(reset, j_sat, j)
        depth = jnp.where(reset, 2, end + 2).astype(jnp.int32)
        return _Step(h, s, reversal, overflow, push_at, push, reset, depth, h_i, j)

    def _resolve(self, state, h, brs, rods_axis: bool, branching: bool) -> _Step:
        """The step for one rod, or rods along a leading axis (``rods_axis``): the common case
        from the branches ``brs`` (computed here when None) and the full step only where it does
        not apply, through one ``lax.cond`` on whether any rod needs it; ``branching`` False:
        the full step alone (cheaper under an outer ``vmap``, where a cond runs both sides)."""
        many = (lambda f, axes: jax.vmap(f, in_axes=axes)) if rods_axis else (lambda f, axes: f)
        if not branching:
            return many(self._full, (0, 0))(state, h)
        if brs is None:
            brs = many(self.branches, (0,))(state)
        step, applies = many(self._common, (0, 0, 0))(state, brs, h)

        def full(_):
            other = many(self._full, (0, 0))(state, h)
            return jax.tree_util.tree_map(
                lambda c, f: jnp.where(applies.reshape(applies.shape + (1,) * (c.ndim - applies.ndim)),
                                       c, f), step, other)

        return jax.lax.cond(jnp.all(applies), lambda _: step, full, None)

    def _commit(self, state: PreisachState, st: _Step) -> PreisachState:
        pos = jnp.arange(state.capacity)

        def write(stack, value, tip):
            # selects over the stack, not one-entry updates: those become scatters under vmap,
            # whose forward-mode tangents came out wrong here (a JAX batching rule)
            stack = jnp.where(st.reversal & (pos == st.push_at), value, stack)
            head = jnp.where(pos == 0, st.s * tip, -st.s * tip)
            return jnp.where(st.reset & (pos < 2), head, stack)

        return PreisachState(
            stack_h=write(state.stack_h, st.push[0], self.h_tip_applied),
            stack_hi=write(state.stack_hi, st.push[1], self.h_t),
            stack_j=write(state.stack_j, st.push[2], self.j_tip),
            depth=st.depth, direction=st.s, h_prev=st.h, h_i=st.h_i, j=st.j, b=st.h_i + st.j,
            overflow_count=state.overflow_count + st.overflow.astype(jnp.int32),
            beyond_tip_count=state.beyond_tip_count + st.reset.astype(jnp.int32))

    def init(self, h0, initial_increment, *, capacity: int = 128) -> PreisachState:
        """On the major loop at applied field ``h0`` (Oe): its ascending branch if
        ``initial_increment`` (Oe) is positive, else the descending one. ``capacity``: the
        stack's entries (static, >= 4)."""
        precision.check()
        if capacity < 4:
            raise ValueError(f"capacity must be at least 4 stack entries, got {capacity}")
        h0 = jnp.asarray(h0, jnp.result_type(self.everett.dtype, h0))
        s = jnp.where(jnp.asarray(initial_increment) > 0, 1.0, -1.0).astype(h0.dtype)
        pos = jnp.arange(capacity)

        def tips(value):
            return jnp.where(pos == 0, s * value, jnp.where(pos == 1, -s * value, 0.0)).astype(h0.dtype)

        at_tip = s * h0 >= self.h_tip_applied
        h_i, j = self._on_branch(-s * self.h_t, -s * self.j_tip, s, h0)
        h_sat, j_sat = self._saturated(h0, s)
        h_i, j = jnp.where(at_tip, h_sat, h_i), jnp.where(at_tip, j_sat, j)
        zero = jnp.asarray(0, jnp.int32)
        return PreisachState(
            stack_h=tips(self.h_tip_applied), stack_hi=tips(self.h_t), stack_j=tips(self.j_tip),
            depth=jnp.asarray(2, jnp.int32), direction=s, h_prev=h0, h_i=h_i, j=j, b=h_i + j,
            overflow_count=zero, beyond_tip_count=at_tip.astype(jnp.int32))

    def update(self, state: PreisachState, h) -> PreisachState:
        return self._commit(state, self._resolve(state, h, None, False, True))

    def peek(self, state: PreisachState, h):
        st = self._resolve(state, h, None, False, True)
        return st.h_i + st.j

    def step_cache(self, rods, *, branching: bool = True):
        """The rods' :class:`Branches` at this state (None without ``branching``)."""
        return jax.vmap(self.branches)(rods) if branching else None

    def update_rods(self, rods, h, cache=None, *, branching: bool = True):
        h = jnp.asarray(h, rods.b.dtype)
        return jax.vmap(self._commit)(rods, self._resolve(rods, h, cache, True, branching))

    def peek_rods(self, rods, h, cache=None, *, branching: bool = True):
        st = self._resolve(rods, jnp.asarray(h, rods.b.dtype), cache, True, branching)
        return st.h_i + st.j

    def tip(self):
        """(applied field of the tip, B there), Oe and G."""
        return self.h_tip_applied, self.h_t + self.j_tip

    def major_loop(self, h):
        """B (G) on the ascending major branch at applied field ``h`` (Oe; any shape)."""
        h = jnp.asarray(h, self.everett.dtype)
        one = jnp.asarray(1.0, h.dtype)

        def at(x):
            h_i, j = self._on_branch(-self.h_t, -self.j_tip, one, x)
            h_sat, j_sat = self._saturated(x, one)
            beyond = x >= self.h_tip_applied
            return jnp.where(beyond, h_sat + j_sat, h_i + j)

        return jax.vmap(at)(h.ravel()).reshape(h.shape)

    def stretch(self, flux=None, field=None) -> Preisach:
        """J (the table) multiplied by ``flux`` and the fields by ``field``; D_M by field / flux,
        so that H_i = H_e - D_M B scales with the field. B = H_i + J keeps its own H_i, which is
        under 1e-4 of B in a soft rod."""
        everett, h_t, d_m = self.everett, self.h_t, self.d_m
        if flux is not None:
            everett, d_m = everett * flux, d_m / flux
        if field is not None:
            h_t, d_m = h_t * field, d_m * field
        return Preisach(everett, h_t, d_m)


def everett_table(everett_fn, h_t: float, nodes: int) -> np.ndarray:
    """The antisymmetric N x N table of an Everett function ``everett_fn(alpha, beta)`` (G,
    fields in Oe, called for alpha >= beta with NumPy arrays) on the grid of half-width ``h_t``
    (Oe): for sampling a known model (a Preisach density, :mod:`fitting.surrogate`)."""
    x = np.linspace(-h_t, h_t, nodes)
    a, b = np.meshgrid(x, x, indexing="ij")
    upper = np.where(a >= b, everett_fn(np.maximum(a, b), np.minimum(a, b)), 0.0)
    upper = np.where(a > b, upper, 0.0)
    return upper - upper.T
