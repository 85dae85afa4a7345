"""The Jiles-Atherton rod model (D. C. Jiles and D. L. Atherton, J. Magn. Magn. Mater. 61, 48,
1986; in the form of Jiles, Thoelke and Devine, IEEE Trans. Magn. 28, 27, 1992), the
physics-based model of the field: five parameters, integrated along H.

Written in gauss and oersted with the magnetisation as J = 4 pi M (G), so B = H + J and the SI
equations keep their form and their dimensionless numbers (J = mu0 M in tesla x 1e4; a field in
A/m x 4 pi / 1000 in Oe):

    He = H + alpha J                                  (effective field)
    Jan = Js L(He / a),  L(x) = coth x - 1/x           (anhysteretic, Langevin)
    J = c Jan + (1 - c) Jirr                           (reversible and irreversible parts)
    dJirr/dHe = delta_M (Jan - Jirr) / (k delta)       (delta = sign of dH)
    dJ/dH = F / (1 - alpha F),  F = (1 - c) dJirr/dHe + c dJan/dHe.

delta_M is the standard fix for the negative irreversible susceptibility the 1986 equations give
just after a reversal: it is 0 where delta (Jan - Jirr) < 0 (the irreversible part would move
against the field) and 1 otherwise, so B never moves against a monotonic field.

Demagnetisation: a rod whose parameters are the material's (ring-sample, internal-field) values
feels H_i = H - D J in an applied field H along it (D: the rod's demagnetising factor, SI,
0..1). The equations depend on the field only through He and the sign of its change, so this
is exact with He = H + (alpha - D) J, and B = H_i + J at the rod's centre. D = 0 makes the
parameters those of the rod as a whole in the applied field, as the GE tables are.

Each accepted step integrates dJ/dH by fixed-step RK4 along a straight path in H from the
previous field to the new one in ``substeps`` sub-steps (static). The equations are stiff on
the field scale k: a sub-step of a quarter of k leaves an error of about 1e-3 Js, and beyond
about 2.8 k RK4 is unstable, so steps with sub-steps longer than k / 4 are counted
(``coarse_step_count``, reported after a run). Inside a simulator step the field moves by a
small fraction of k and the default 2 sub-steps are resolved: with field steps of k / 4,
halving them changes B by 3e-6 Js in the tests (the delta_M switch, where the slope's derivative
jumps, lowers RK4's order there to about 2-3). The model keeps no
reversal stack (minor loops do not close exactly, as in the original). Units: H, a, k in Oe;
Js, J, B in G; alpha, c, D dimensionless.
"""

from __future__ import annotations

import math
from typing import ClassVar

import jax
import jax.numpy as jnp

from . import _pytree, precision
from .rodmodel import RodModel, StacklessState, step_direction

#: Below this |He / a| the Langevin function and its slope are evaluated by their series.
_SERIES_X = 1e-2
#: RK4 sub-steps of each half cycle that :meth:`JilesAtherton.init` sweeps to reach the loop.
INIT_SUBSTEPS = 200
#: A sub-step longer than this fraction of k counts as coarse (``coarse_step_count``): RK4's
#: error there reaches about 1e-3 Js, and beyond about 2.8 k it is unstable.
COARSE_FRACTION = 0.25


def langevin(x):
    """L(x) = coth x - 1/x (dimensionless), with its series near 0."""
    return _langevin_and_slope(x)[0]


def _langevin_and_slope(x):
    """(L(x), L'(x)) from one exponential: with e = exp(-2|x|), coth|x| = (1 + e) / (1 - e) and
    1 / sinh^2 x = 4 e / (1 - e)^2 (1 - e by expm1); below |x| = 0.01 the series
    x/3 - x^3/45 + 2x^5/945 and 1/3 - x^2/15 + 2x^4/189."""
    small = jnp.abs(x) < _SERIES_X
    ax = jnp.where(small, 1.0, jnp.abs(x))
    e = jnp.exp(-2.0 * ax)
    one_minus = -jnp.expm1(-2.0 * ax)
    value = jnp.sign(x) * ((1.0 + e) / one_minus - 1.0 / ax)
    slope = 1.0 / ax**2 - 4.0 * e / one_minus**2
    x2 = x * x
    return (jnp.where(small, x * (1.0 / 3.0 - x2 / 45.0 + 2.0 * x2 * x2 / 945.0), value),
            jnp.where(small, 1.0 / 3.0 - x2 / 15.0 + 2.0 * x2 * x2 / 189.0, slope))


@_pytree.dataclass
class JAState(StacklessState):
    """One Jiles-Atherton rod's state (or, with leading axes, many): the fields of
    :class:`~hystjax.rodmodel.StacklessState` and

    Attributes:
        j: magnetisation J = 4 pi M at the last accepted step, G.
        coarse_step_count: int32, accepted steps whose sub-steps were longer than
            :data:`COARSE_FRACTION` k (raise ``substeps`` until it stays 0).
    """

    j: jax.Array
    coarse_step_count: jax.Array


@_pytree.dataclass
class JilesAtherton(RodModel):
    """The Jiles-Atherton parameters (trainable arrays) and the sub-step count.

    Attributes:
        j_s: saturation magnetisation Js = 4 pi Ms, G (mu0 Ms in T x 1e4; > 0).
        a: the anhysteretic's field scale, Oe (> 0).
        k: the pinning coefficient, Oe (> 0).
        alpha: the mean-field coupling (dimensionless, >= 0).
        c: the reversible fraction (dimensionless, 0 <= c < 1).
        d_m: the rod's demagnetising factor D (SI, 0 <= D < 1); 0 for rod-level parameters.
        h_tip: the applied field of the major loop's tip, Oe (> 0): where :meth:`init` places
            the rod's history, and the range of plots.
        substeps: RK4 sub-steps along H per accepted step (static, >= 1).
    """

    j_s: jax.Array
    a: jax.Array
    k: jax.Array
    alpha: jax.Array
    c: jax.Array
    d_m: jax.Array
    h_tip: jax.Array
    substeps: int = _pytree.static_field(default=2)

    name: ClassVar[str] = "jiles-atherton"
    parameters: ClassVar[dict[str, str]] = {"j_s": "B", "a": "H", "k": "H", "alpha": "1",
                                            "c": "1", "h_tip": "H"}
    settings: ClassVar[dict[str, int]] = {"substeps": 2}
    demagnetizing: ClassVar[bool] = True

    @classmethod
    def create(cls, j_s, a, k, alpha, c, *, h_tip, d_m=0.0, substeps: int = 2,
               source: str = "model"):
        """Check plain numbers (Js in G; a, k, h_tip in Oe; alpha, c, d_m dimensionless) and
        build the model; a bad value raises ValueError with a one-line message naming
        ``source`` and the field."""
        given = {"j_s": j_s, "a": a, "k": k, "alpha": alpha, "c": c, "d_m": d_m, "h_tip": h_tip}
        values = {}
        for field, v in given.items():
            try:
                x = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"{source}: {field} {v!r} is not a number") from None
            if not math.isfinite(x):
                raise ValueError(f"{source}: {field} {v!r} is not finite")
            values[field] = x
        for field in ("j_s", "a", "k", "h_tip"):
            if values[field] <= 0:
                raise ValueError(f"{source}: {field} {given[field]!r} must be positive")
        if values["alpha"] < 0:
            raise ValueError(f"{source}: alpha {alpha!r} must be at least 0")
        for field in ("c", "d_m"):
            if not 0 <= values[field] < 1:
                raise ValueError(f"{source}: {field} {given[field]!r} must lie in [0, 1)")
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"{source}: substeps {substeps!r} must be a positive integer")
        return cls(**{f: jnp.asarray(v, jnp.float64) for f, v in values.items()},
                   substeps=substeps)

    # -- the equations ----------------------------------------------------------------------

    def anhysteretic(self, he):
        """Jan (G) at the effective field ``he`` (Oe)."""
        return self.j_s * langevin(he / self.a)

    def slope(self, h, j, direction):
        """dJ/dH (G/Oe) at applied field ``h`` (Oe) and magnetisation ``j`` (G), the field
        moving in ``direction`` (+1 or -1); the demagnetisation enters through He."""
        x = (h + (self.alpha - self.d_m) * j) / self.a
        l_x, dl_x = _langevin_and_slope(x)
        j_an = self.j_s * l_x
        dj_an = self.j_s * dl_x / self.a
        j_irr = (j - self.c * j_an) / (1.0 - self.c)
        diff = j_an - j_irr
        moving = direction * diff > 0  # delta_M: 0 where the irreversible part would go backwards
        dj_irr = jnp.where(moving, diff / (self.k * direction), 0.0)
        f = (1.0 - self.c) * dj_irr + self.c * dj_an
        return f / (1.0 - (self.alpha - self.d_m) * f)

    def _sweep(self, h0, j0, h1, direction, n: int):
        """J (G) after ``n`` RK4 sub-steps along H from (h0, j0) to h1 (Oe)."""
        dh = (h1 - h0) / n

        def sub(i, j):
            x = h0 + i * dh
            k1 = self.slope(x, j, direction)
            k2 = self.slope(x + 0.5 * dh, j + 0.5 * dh * k1, direction)
            k3 = self.slope(x + 0.5 * dh, j + 0.5 * dh * k2, direction)
            k4 = self.slope(x + dh, j + dh * k3, direction)
            return j + dh / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

        return jax.lax.fori_loop(0, n, sub, j0, unroll=n <= 8)

    def _b(self, h, j):
        return h - self.d_m * j + j

    def _step(self, state: JAState, h):
        h, s = step_direction(state, h)
        j = self._sweep(state.h_prev, state.j, h, s, self.substeps)
        return h, s, j

    # -- the interface ----------------------------------------------------------------------

    def init(self, h0, initial_increment, *, capacity: int = 0) -> JAState:
        """On the major loop of tip field ``h_tip`` at ``h0`` (Oe): if ``initial_increment``
        (Oe) is positive, the rod starts on the anhysteretic curve at +h_tip, the field sweeps
        to -h_tip and back up to ``h0`` (ascending branch); otherwise the mirror image, from
        -h_tip through +h_tip down to ``h0`` (descending branch; the equations are odd in H and
        J, so it is the ascending state at -h0 with J negated). ``capacity`` is ignored."""
        del capacity
        precision.check()
        h0 = jnp.asarray(h0, jnp.result_type(self.j_s.dtype, h0))
        up = jnp.asarray(initial_increment) > 0
        tip = self.h_tip
        j = self._sweep(tip, self._anhysteretic_at(tip), -tip, -1.0, INIT_SUBSTEPS)
        j = self._sweep(-tip, j, jnp.where(up, h0, -h0), 1.0, INIT_SUBSTEPS)
        j0 = jnp.where(up, j, -j)
        zero = jnp.asarray(0, jnp.int32)
        return JAState(b=self._b(h0, j0), j=j0, h_prev=h0,
                       direction=jnp.where(up, 1.0, -1.0).astype(h0.dtype), depth=zero,
                       overflow_count=zero, beyond_tip_count=zero, coarse_step_count=zero)

    def _anhysteretic_at(self, h, iterations: int = 60):
        """J (G) on the anhysteretic curve J = Js L((H + (alpha - D) J) / a) at applied field
        ``h`` (Oe). The residual g(J) = J - Js L((H + (alpha - D) J) / a) is increasing in J
        wherever (alpha - D) Js / (3 a) < 1, the condition for a single-valued anhysteretic
        curve, so its one root lies in [-Js, Js], where g changes sign. Newton's method alone
        can cycle between the ends: with a strong demagnetisation (D Js / 3a of 50 for a long
        thin soft rod) g is steep near the root and nearly flat in saturation. So each step is
        Newton's where it stays inside the bracket of the sign change, and bisection of the
        bracket otherwise. The derivatives with respect to the parameters are the implicit
        function's: one Newton step from the converged root, held constant."""
        beta = self.alpha - self.d_m

        def residual(j):
            l_x, dl_x = _langevin_and_slope((h + beta * j) / self.a)
            return j - self.j_s * l_x, 1.0 - self.j_s * beta * dl_x / self.a

        def step(_, carry):
            j, lo, hi = carry
            g, dg = residual(j)
            lo, hi = jnp.where(g < 0, j, lo), jnp.where(g < 0, hi, j)
            newton = j - g / dg
            inside = (newton > lo) & (newton < hi)
            nxt = jnp.where(inside, newton, 0.5 * (lo + hi))
            return jnp.where(g == 0, j, nxt), lo, hi

        js = jax.lax.stop_gradient(self.j_s) * jnp.ones_like(h)
        start = jnp.where(h >= 0, 1.0, -1.0) * 0.5 * js
        root = jax.lax.stop_gradient(jax.lax.fori_loop(0, iterations, step, (start, -js, js))[0])
        g, dg = residual(root)
        return root - g / dg

    def update(self, state: JAState, h) -> JAState:
        h, s, j = self._step(state, h)
        coarse = jnp.abs(h - state.h_prev) > COARSE_FRACTION * self.k * self.substeps
        return JAState(b=self._b(h, j), j=j, h_prev=h, direction=s, depth=state.depth,
                       overflow_count=state.overflow_count,
                       beyond_tip_count=state.beyond_tip_count,
                       coarse_step_count=state.coarse_step_count + coarse.astype(jnp.int32))

    def peek(self, state: JAState, h):
        h, _, j = self._step(state, h)
        return self._b(h, j)

    def tip(self):
        """(h_tip, B there on the ascending branch of the major loop), Oe and G."""
        state = self.init(self.h_tip, 1.0)
        return self.h_tip, state.b

    def major_loop(self, h):
        """B (G) on the ascending branch of the major loop at each field of ``h`` (Oe; an
        array is traced from -h_tip in order of increasing field)."""
        h = jnp.asarray(h)
        flat = jnp.sort(h.ravel())
        start = self.init(-self.h_tip, 1.0)

        def step(state, x):
            state = self.update(state, x)
            return state, state.b

        _, b = jax.lax.scan(step, start, flat)
        return jnp.interp(h, flat, b)

    def stretch(self, flux=None, field=None) -> JilesAtherton:
        """The model whose magnetisation is J'(H) = flux J(H / field): Js scales by ``flux``;
        a, k and h_tip by ``field``; alpha and D by field / flux (B = H_i + J keeps its own H_i
        term, which is small beside J in a soft rod)."""
        f = 1.0 if flux is None else flux
        s = 1.0 if field is None else field
        p = {name: getattr(self, name) for name in (*self.parameters, "d_m")}
        p["j_s"] = p["j_s"] * f
        for name in ("a", "k", "h_tip"):
            p[name] = p[name] * s
        for name in ("alpha", "d_m"):
            p[name] = p[name] * (s / f)
        return JilesAtherton(**p, substeps=self.substeps)
