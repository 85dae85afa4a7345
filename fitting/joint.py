"""Joint fit of a reference-curve table through the differentiable tracing model.

The report's pipeline (:func:`fitting.ge1964.build_table`) fits every reference curve on its own
to the branch it stands for. The tracer never uses a reference curve on its own, though: a traced
curve interpolates between two reference curves with a coefficient that slides from the
beginning point to the end point (eqs. 69-76), and the descending branch is curve 1 flipped. This
module fits all coefficients at once so that the *traced* B of the measured field histories
matches the measured B:

    minimise   mean over measured samples of ((B_traced - B_measured) / B_tip)^2  + penalties

with optax (Adam, then optionally L-BFGS), through :func:`hystjax.trace` (vmapped over the
measurements, padded to one length).

Parametrisation (for conditioning every parameter is O(1)): each curve k = 1..K-1 is held in the
scaled variable u = X / (2 H_tip) as B / B_tip = a0_k / B_tip + sum_j p_kj u^j, so
p_kj = a_kj (2 H_tip)^j / B_tip. Every a0 is fixed (the ordering of the table and curve 1's
beginning at -B_tip are kept exactly), and the top curve is fixed (horizontal). Curve 1 ends on
the tip exactly by reparametrisation: its last coefficient is p_1D = 2 - sum_{j<D} p_1j.
Optionally the stretch factors F and C of eq. 6 are fitted too, as log F and log C (the table
traced is then a_jS = F C^j a_j, tip (H_tip / C, F B_tip)).

Penalties (squared hinges and squares, in units of B_tip; weights in :class:`Penalties`):

* **ends** -- curve k >= 2 evaluated at its *natural end* must be B_tip. The natural end is
  defined as in :mod:`fitting.ge1964`: a curve k >= 2 begins on the descending major branch,
  which the tracer takes as B_down(H) = -B_1(H_tip - H), at B = a0_k; its natural end is
  X_e = H_tip - H_begin, the X at which curve 1 reaches -a0_k. X_e follows curve 1 as it is fitted
  (a few Newton steps from the initial table's value, differentiable). A curve that ends on the
  tip there is exactly the traced reversal curve that begins at its own a0 (k_end = 0 in eq. 73).
* **monotonic** -- the slope dB/du of each curve must not be negative over its usable range, the
  range check_curves checks: up to the natural end of the curve below (2 H_tip for curves 1 and 2),
  with a 10 % margin (capped at 2 H_tip); the top curve is fixed and not checked. A small
  positive margin on the slope keeps the fitted table clear of :func:`hystjax.check_curves`'
  tolerance.
* **order** -- curve k+1 must lie above curve k over the usable range of curve k+1 (eq. 73
  divides by their difference); for the last pair this is "the top curve above all others".
* **loop** -- the major loop must not cross itself: its ascending branch B_1(X) must not lie
  above its descending branch B_down(H) = -B_1(H_tip - H), i.e. the gap
  -(B_1(X) + B_1(2 H_tip - X)) must not be negative for X in [H_tip, 2 H_tip] (the condition
  :func:`hystjax.check_curves` checks and :func:`fitting.ge1964.build_table` fits curve 1
  under). The gap is zero at the tip by construction, so its margin closes towards the tip:
  min(gap_margin, slope_margin (1 - u)) in B_tip, u = X / 2 H_tip.
* **prior** -- optional ridge towards the initial parameters (0 by default).

Errors are reported with :func:`traced_error` and side by side with :func:`compare` (pooled
per group, and on how many of a group's measurements each table wins).

What it buys, measured on the surrogate (``python benchmarks/bench_fitting.py``, against the
Preisach rod response, max/RMS in G; ``benchmarks/study_joint_variants.py`` for the variants):
the joint fit of curves 1, 3, 5, 7, 9 (200 L-BFGS steps) traces the training histories better
than the pipeline (141.0/56.1 against 155.8/62.8), and the held-out ones no better: FORCs
330.2/104.4 against 311.3/105.6, descending branches 330.2/103.7 against 303.0/98.4, 20 random
histories 871.8/218.6 against 814.7/206.3. The tracer's interpolation (eqs. 70-76) is not the
material's, so every table is a compromise between histories, and a fit that traces the
training histories better traces others worse. The loop penalty matters here: without it the
joint fit's random-history figure is 755/202, with a crossing major loop
(:func:`fitting.validation.worst_sample` says where a table's largest errors lie).

Units: H in Oe (the rod's applied field H_e: demagnetisation-correct ring data first, with
:func:`fitting.ge1964.demag_correct`), B in G.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence

import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
import optax

import hystjax
from hystjax import ReferenceCurves

from ._optim import HostObjective, lbfgs_stepper

__all__ = [
    "ComparisonReport",
    "FitHistory",
    "Measurement",
    "Penalties",
    "branch_measurement",
    "compare",
    "forc_measurement",
    "history_measurement",
    "joint_fit",
    "major_branch_measurement",
    "major_loop_measurement",
    "natural_ends",
    "traced_error",
    "traced_errors",
]

#: Stack capacity used when tracing measurements (FORCs and minor branches need only a few
#: entries; a small stack makes each traced step cheaper). Raise it for long random histories.
FIT_CAPACITY = 32


# ----------------------------------------------------------------------------------------------
# Measurements


@dataclasses.dataclass(frozen=True)
class Measurement:
    """One measured field history and the measured flux density at each sample.

    Attributes:
        fields_oe: (N,) applied field H_e at each sample, Oe; the rod starts on the major loop at
            ``fields_oe[0]`` (rule 1 of section 4.2.1), as in :func:`hystjax.trace`.
        b_g: (N,) measured flux density, G; NaN where B was not measured (such samples only
            drive the history, e.g. the descending leg before a first-order reversal curve).
        initial_increment: artificial field increment before the first sample (eq. 30), Oe;
            only its sign is used (> 0: start on the ascending major branch).
        name: label used in reports.
    """

    fields_oe: np.ndarray
    b_g: np.ndarray
    initial_increment: float
    name: str = ""

    def __post_init__(self):
        h = np.asarray(self.fields_oe, dtype=np.float64).ravel()
        b = np.asarray(self.b_g, dtype=np.float64).ravel()
        if h.shape != b.shape or h.size < 1:
            raise ValueError(f"a measurement needs equal-length fields and B, got {h.shape} and {b.shape}")
        if not np.all(np.isfinite(h)):
            raise ValueError("a measurement has non-finite fields")
        if not np.any(np.isfinite(b)):
            raise ValueError("a measurement has no measured B (all NaN)")
        object.__setattr__(self, "fields_oe", h)
        object.__setattr__(self, "b_g", b)
        object.__setattr__(self, "initial_increment", float(self.initial_increment))

    @property
    def measured(self) -> np.ndarray:
        """Boolean mask of the samples with a measured B."""
        return np.isfinite(self.b_g)


def forc_measurement(h_rev, h_samples, b_samples, h_tip, *, n_descend: int = 40,
                     b_descend=None, name: str = "") -> Measurement:
    """A first-order reversal curve as a field history: descend from the positive tip +H_tip to
    the reversal field ``h_rev`` along the major branch, then ascend through ``h_samples``.

    Args:
        h_rev: reversal field, Oe.
        h_samples, b_samples: the ascending curve's samples (Oe, G), from ``h_rev`` upwards,
            non-decreasing (a repeated field is a plateau, where the tracer holds B; a first
            sample at ``h_rev`` is the reversal point itself). Measured data: clean them first
            (:func:`branch_measurement`).
        h_tip: tip field the descent starts from, Oe.
        n_descend: samples on the descending leg (including both ends).
        b_descend: optional (n_descend,) measured B on the descending leg, G; by default only the
            reversal point (the first of ``b_samples`` when it lies at ``h_rev``) is measured there.
        name: label.

    Raises:
        ValueError: a sample below ``h_rev`` or below the one before it (the tracer would take
            the step back as a field reversal).
    """
    h = np.asarray(h_samples, dtype=np.float64).ravel()
    b = np.asarray(b_samples, dtype=np.float64).ravel()
    h_rev = float(h_rev)
    if h.shape != b.shape or h.size < 1:
        raise ValueError("h_samples and b_samples must be equal-length, non-empty")
    if h[0] < h_rev - 1e-12 * abs(h_tip):
        raise ValueError(f"the ascending samples begin at {h[0]:.6g} Oe, below h_rev = {h_rev:.6g} Oe")
    back = np.flatnonzero(np.diff(h) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise ValueError(f"the ascending samples must not decrease: sample {i} is at {h[i]:.6g} Oe, "
                         f"after {h[i - 1]:.6g} Oe")
    down = np.linspace(float(h_tip), h_rev, n_descend)
    bd = np.full(n_descend, np.nan) if b_descend is None else np.asarray(b_descend, np.float64).copy()
    if bd.shape != (n_descend,):
        raise ValueError(f"b_descend must have shape ({n_descend},)")
    if abs(h[0] - h_rev) <= 1e-12 * max(abs(h_tip), 1.0):
        bd[-1] = b[0] if not np.isfinite(bd[-1]) else bd[-1]
        h, b = h[1:], b[1:]
    return Measurement(np.concatenate([down, h]), np.concatenate([bd, b]), -1.0,
                       name or f"FORC from {h_rev:+.4f} Oe")


def major_branch_measurement(h_samples, b_samples, *, ascending: bool = True,
                             name: str = "") -> Measurement:
    """One branch of the major loop (e.g. curve 1 from -H_tip to +H_tip): the rod starts on
    the ascending (or descending) major branch at the first sample."""
    h = np.asarray(h_samples, dtype=np.float64).ravel()
    return Measurement(h, b_samples, 1.0 if ascending else -1.0,
                       name or ("major ascending branch" if ascending else "major descending branch"))


def major_loop_measurement(h_up, b_up, h_down, b_down, *, name: str = "major loop") -> Measurement:
    """The whole major loop: up the ascending branch (``h_up`` increasing, from -H_tip), then down
    the descending one (``h_down`` decreasing, from +H_tip); a duplicate turning sample is
    dropped."""
    h_up, b_up = np.asarray(h_up, np.float64).ravel(), np.asarray(b_up, np.float64).ravel()
    h_down, b_down = np.asarray(h_down, np.float64).ravel(), np.asarray(b_down, np.float64).ravel()
    if h_down.size and h_up.size and h_down[0] == h_up[-1]:
        h_down, b_down = h_down[1:], b_down[1:]
    return Measurement(np.concatenate([h_up, h_down]), np.concatenate([b_up, b_down]), 1.0, name)


def history_measurement(fields_oe, b_g, *, initial_increment=None, name: str = "history") -> Measurement:
    """An arbitrary field history with its measured (or reference) B."""
    h = np.asarray(fields_oe, np.float64).ravel()
    if initial_increment is None:
        initial_increment = float(hystjax.initial_increment_of(jnp.asarray(h)))
    return Measurement(h, b_g, initial_increment, name)


def branch_measurement(branch, *, h_tip_oe: float, d_m: float | None = None, b_tol: float = 0.02,
                       source: str = "data"):
    """A measured branch as a :class:`Measurement`, from its points cleaned in the rod's field.

    The branch's field is corrected to H_e = H_i + D_M B (eq. 1) and the branch is cleaned again
    in H_e by :func:`fitting.readers.clean_branch` (sorted along the traversal, exact duplicates
    merged, points off the monotone fit dropped). Readers sort by the field of the file, H_i; in
    noisy data the correction does not keep that order (two points whose H_i differ by less
    than D_M times their B difference swap), and the tracer would take every step back as a
    field reversal.

    Args:
        branch: a :class:`fitting.readers.Branch` (H in Oe, the ring's H_i when ``d_m`` is given;
            B in G) of kind ``major-ascending`` or ``major-descending``
            (:func:`major_branch_measurement`) or ``ascending``, a reversal curve from the
            descending branch (:func:`forc_measurement` from its first cleaned point).
        h_tip_oe: the table's tip field H_e, Oe, where a reversal curve's descent starts.
        d_m: demagnetization factor D_M, Oe/G (None: the field is H_e already).
        b_tol: the cleaning's monotonicity tolerance (:func:`fitting.readers.clean_branch`).
        source: the branch's file, for error messages.

    Returns:
        ``(Measurement, fitting.readers.CurveReport)``: the report says what the cleaning in H_e
        dropped.

    Raises:
        fitting.readers.LoopFileError: fewer than 3 points remain, or a kind other than those
            above; the message is one line naming ``source`` and the curve.
    """
    from . import readers
    from .ge1964 import demag_correct

    b = np.asarray(branch.b_g, np.float64)
    he = demag_correct(branch.h_oe, b, 0.0 if d_m is None else float(d_m))
    clean, report = readers.clean_branch(branch.name, branch.kind, he, b, b_tol=b_tol, source=source)
    if branch.kind in ("major-ascending", "major-descending"):
        m = major_branch_measurement(clean.h_oe, clean.b_g, ascending=branch.kind == "major-ascending",
                                     name=branch.name)
    elif branch.kind == "ascending":
        m = forc_measurement(clean.h_oe[0], clean.h_oe, clean.b_g, float(h_tip_oe), name=branch.name)
    else:
        raise readers.LoopFileError(f"{source}: curve {branch.name!r}: the joint fit takes major "
                                    f"branches and ascending reversal curves, not {branch.kind}")
    return m, report


def _pad(measurements: Sequence[Measurement]):
    """(M, N) fields, B (0 where unmeasured), weights (1 measured / 0 not), increments (M,).
    Histories are padded by repeating their last field (a plateau in H changes nothing)."""
    n = max(m.fields_oe.size for m in measurements)
    M = len(measurements)
    h = np.zeros((M, n))
    b = np.zeros((M, n))
    w = np.zeros((M, n))
    for i, m in enumerate(measurements):
        k = m.fields_oe.size
        h[i, :k] = m.fields_oe
        h[i, k:] = m.fields_oe[-1]
        ok = m.measured
        b[i, :k] = np.where(ok, m.b_g, 0.0)
        w[i, :k] = ok
    inc = np.array([m.initial_increment for m in measurements])
    return jnp.asarray(h), jnp.asarray(b), jnp.asarray(w), jnp.asarray(inc)


def _batched_trace(table: ReferenceCurves, h, inc, capacity: int):
    def one(hh, ii):
        return hystjax.trace(table, hh, initial_increment=ii, capacity=capacity).b

    return jax.vmap(one)(h, inc)


_trace_padded = jax.jit(_batched_trace, static_argnames=("capacity",))


def traced_errors(table: ReferenceCurves, measurements: Sequence[Measurement], *,
                  capacity: int = hystjax.DEFAULT_CAPACITY) -> list[tuple[float, float]]:
    """Per measurement: (max |B_traced - B|, RMS of B_traced - B) over its measured samples, G."""
    measurements = list(measurements)
    h, _, _, inc = _pad(measurements)
    traced = np.asarray(_trace_padded(table, h, inc, capacity=capacity))
    out = []
    for i, m in enumerate(measurements):
        k = m.fields_oe.size
        ok = m.measured
        err = traced[i, :k][ok] - m.b_g[ok]
        out.append((float(np.max(np.abs(err))), float(np.sqrt(np.mean(err**2)))))
    return out


def _pooled(errors, counts) -> tuple[float, float]:
    """Pool per-measurement (max, RMS) over their ``counts`` measured samples."""
    return (max(e[0] for e in errors),
            math.sqrt(sum(n * e[1] ** 2 for e, n in zip(errors, counts, strict=True)) / sum(counts)))


def traced_error(table: ReferenceCurves, measurements: Sequence[Measurement], *,
                 capacity: int = hystjax.DEFAULT_CAPACITY) -> tuple[float, float]:
    """(max |B_traced - B| in G, RMS in G) pooled over every measured sample of every
    measurement, tracing each history with :func:`hystjax.trace`."""
    measurements = list(measurements)
    return _pooled(traced_errors(table, measurements, capacity=capacity),
                   [int(np.count_nonzero(m.measured)) for m in measurements])


# ----------------------------------------------------------------------------------------------
# Parametrisation


@dataclasses.dataclass(frozen=True)
class Penalties:
    """Penalty weights (dimensionless: every term is a mean of squares in units of B_tip, like
    the data term) and margins.

    Attributes:
        ends: weight of (B_k(X_e,k) - B_tip)^2 / B_tip^2, curves 2..K-1 at their natural ends.
        monotonic: weight of the squared hinge on negative slope dB/du (u = X / 2 H_tip) over each
            curve's usable range.
        order: weight of the squared hinge on curve k+1 not above curve k.
        loop: weight of the squared hinge on the major loop's descending branch not above its
            ascending branch (curve 1: -(B_1(X) + B_1(2 H_tip - X)) / B_tip below
            min(gap_margin, slope_margin (1 - u)) for X in [H_tip, 2 H_tip]). Far heavier than
            the other hinges because the data press on it: near the tips a major loop's
            branches run within a few gauss of each other, closer than a degree-7 curve 1
            follows them, and the least-squares pull is towards crossing (the report's fit of
            the surrogate crosses by 98 G). A squared hinge gives way in proportion to 1 /
            weight: measured on the noisy surrogate of tests/test_fit_command.py (5 L-BFGS
            steps from the pipeline's non-crossing table), weight 100 let the loop cross again
            by 6.3 G, 1e4 by 0.4 G, 1e5 and 1e6 not at all (the hinge stays inside its margin).
        prior: weight of the squared distance of the scaled parameters from the initial ones.
        slope_margin: slope (B_tip per unit u) below which the monotonic hinge starts; also the
            rate (B_tip per unit u) at which the loop's margin closes towards the tip.
        gap_margin: gap (in B_tip) below which the order hinge and (away from the tips) the loop
            hinge start.
        samples: points per curve at which slope and order are checked, and per half loop at
            which the loop is.
    """

    ends: float = 10.0
    monotonic: float = 100.0
    order: float = 100.0
    loop: float = 1e6
    prior: float = 0.0
    slope_margin: float = 1e-3
    gap_margin: float = 1e-4
    samples: int = 64


def _scaled_to_coefficients(p, a0, b_tip, scale):
    """Scaled p (K, D) (including the top row) + a0 (K,) -> a (K, D+1) in G/Oe^j."""
    D = p.shape[1]
    j = jnp.arange(1, D + 1)
    rest = p * b_tip / scale**j
    return jnp.concatenate([a0[:, None], rest], axis=1)


def _full_scaled(free, top_row):
    """Free parameters -> all scaled p (K, D): curve 1's last coefficient from its end on the
    tip, p_1D = 2 - sum_{j<D} p_1j; the top curve fixed."""
    c1 = free["curve1"]
    c1 = jnp.concatenate([c1, (2.0 - jnp.sum(c1))[None]])
    return jnp.concatenate([c1[None], free["others"], top_row[None]], axis=0)


def _polyval_u(p_row, a0n, u):
    """B / B_tip of a scaled row at u (a0n = a0 / B_tip)."""
    out = jnp.zeros_like(u)
    for c in p_row[::-1]:
        out = (out + c) * u
    return out + a0n


def _slope_u(p_row, u):
    D = p_row.shape[0]
    out = jnp.zeros_like(u)
    for j in range(D, 0, -1):
        out = out * u + j * p_row[j - 1]
    return out


def _loop_term(p1, pen: Penalties):
    """The unweighted loop penalty (module docstring) of curve 1's scaled row p1 (D,), which
    begins at -1 and ends at 1 (B / B_tip): the mean over ``pen.samples`` evenly spaced points u
    in [1/2, 1) of relu(min(gap_margin, slope_margin (1 - u)) - gap(u))^2, with the gap between
    the descending and the ascending branch gap(u) = -(B_1(u) + B_1(1 - u)) / B_tip (even about
    u = 1/2; zero at the tip u = 1 by construction, which is left out). Zero for a loop that does
    not cross itself and keeps the margin."""
    u = 0.5 + 0.5 * jnp.arange(pen.samples) / pen.samples
    gap = -(_polyval_u(p1, -1.0, u) + _polyval_u(p1, -1.0, 1.0 - u))
    margin = jnp.minimum(pen.gap_margin, pen.slope_margin * (1.0 - u))
    return jnp.mean(jax.nn.relu(margin - gap) ** 2)


def natural_ends(table: ReferenceCurves) -> np.ndarray:
    """Natural end abscissa X_e (Oe) of each curve, defined as in :mod:`fitting.ge1964`:
    2 H_tip for curve 1; for a curve k >= 2 that begins below B_tip, H_tip - H_begin with H_begin
    where the descending major branch B_down(H) = -B_1(H_tip - H) equals a0_k, i.e. the X at
    which curve 1 first reaches -a0_k; NaN for a curve that begins at or above B_tip (the top)."""
    c = np.asarray(table.coefficients, np.float64)
    h_tip, b_tip = float(table.h_tip), float(table.b_tip)
    ends = np.full(c.shape[0], np.nan)
    ends[0] = 2.0 * h_tip
    x = np.linspace(0.0, 2.0 * h_tip, 20001)
    b1 = np.polynomial.polynomial.polyval(x, c[0])
    for k in range(1, c.shape[0]):
        if c[k, 0] >= b_tip:
            continue
        hit = np.nonzero(b1 >= -c[k, 0])[0]
        if not hit.size:
            continue
        i = hit[0]
        lo, hi = x[max(i - 1, 0)], x[i]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if np.polynomial.polynomial.polyval(mid, c[0]) >= -c[k, 0]:
                hi = mid
            else:
                lo = mid
        ends[k] = 0.5 * (lo + hi)
    return ends


def _natural_ends_u(p1, a0n, u0, newton: int = 4):
    """Natural ends in u of curves 2..K-1 (a0n their a0 / B_tip), Newton from u0 (differentiable
    in curve 1's scaled coefficients p1)."""
    u = u0
    for _ in range(newton):
        g = _polyval_u(p1, -1.0, u) + a0n
        d = _slope_u(p1, u)
        u = u - g / jnp.where(jnp.abs(d) > 1e-12, d, 1e-12)
    return jnp.clip(u, 0.0, 1.0)


def _stretched(coeffs, h_tip, b_tip, log_f, log_c):
    f, c = jnp.exp(log_f), jnp.exp(log_c)
    j = jnp.arange(coeffs.shape[1])
    return ReferenceCurves(coefficients=coeffs * f * c**j, h_tip=h_tip / c, b_tip=b_tip * f)


# ----------------------------------------------------------------------------------------------
# The fit


@dataclasses.dataclass(frozen=True)
class FitHistory:
    """What :func:`joint_fit` did.

    Attributes:
        loss: (steps,) objective at each step (data + penalties), dimensionless.
        data_rms_g: (steps,) RMS traced-B error over the training measurements at each step, G.
        penalty: (steps,) penalty part of the objective.
        stretch: (F, C) of the fitted table relative to the initial one ((1, 1) unless
            ``fit_stretch``).
        seconds: wall-clock time of the fit, including compilation.
        stages: the optimisers run, e.g. ("adam", "lbfgs").
        grad_norm: (adam steps,) 2-norm of the objective's gradient at each Adam step.
        terms: the unweighted penalty terms at the returned table ("ends", "monotonic",
            "order", "loop", "prior").
    """

    loss: np.ndarray
    data_rms_g: np.ndarray
    penalty: np.ndarray
    stretch: tuple[float, float]
    seconds: float
    stages: tuple[str, ...]
    grad_norm: np.ndarray
    terms: dict


def joint_fit(
    initial: ReferenceCurves,
    measurements: Sequence[Measurement],
    *,
    steps: int = 1000,
    learning_rate: float = 1e-2,
    lbfgs_steps: int = 0,
    fit_stretch: bool = False,
    penalties: Penalties = Penalties(),
    capacity: int = FIT_CAPACITY,
    fit_curves: Sequence[int] | None = None,
) -> tuple[ReferenceCurves, FitHistory]:
    """Fit all coefficients of ``initial`` (and optionally the stretch factors F, C of eq. 6) to
    every measurement at once, through the tracing model.

    Args:
        initial: the starting table (Oe, G), normally :func:`fitting.ge1964.build_table`'s. Its
            a0 column, its top curve and its tip are kept (unless ``fit_stretch``).
        measurements: the training histories (:class:`Measurement`).
        steps: Adam steps.
        learning_rate: Adam learning rate (parameters are O(1), see the module docstring).
        lbfgs_steps: L-BFGS steps (optax.lbfgs with its zoom line search) after Adam; 0 for none.
        fit_stretch: also fit log F and log C (eq. 6): the returned table's tip is then
            (H_tip / C, F B_tip).
        penalties: :class:`Penalties` weights and margins.
        capacity: stack capacity for the traces (static).
        fit_curves: the (1-based) curve numbers to fit; the others keep the initial table's
            coefficients. Default: every curve but the top. ``(1, 3, 5, 7, 9)`` fits the curves
            that stand for measured branches and keeps the pipeline's interpolated curves 2, 4,
            ..., 10: first-order reversal data constrain those only through the tracer's
            interpolation, and freeing them lets the fit bend them in ways that do not
            generalise (measured on the surrogate: random histories traced 40 % worse).

    Returns:
        (table, :class:`FitHistory`). The table is a :class:`hystjax.ReferenceCurves`; check it
        with :func:`hystjax.check_curves`.
    """
    t_start = time.perf_counter()
    measurements = list(measurements)
    if not measurements:
        raise ValueError("joint_fit needs at least one measurement")
    c0 = np.asarray(initial.coefficients, np.float64)
    K, D1 = c0.shape
    D = D1 - 1
    if K < 3 or D < 2:
        raise ValueError("joint_fit needs a table of at least 3 curves of degree >= 2")
    h_tip = float(initial.h_tip)
    b_tip = float(initial.b_tip)
    scale = 2.0 * h_tip
    if abs(c0[0, 0] + b_tip) > 1e-9 * b_tip:
        raise ValueError("curve 1 of the initial table must begin at -B_tip")
    j = np.arange(1, D + 1)
    p0 = c0[:, 1:] * scale**j / b_tip
    a0 = jnp.asarray(c0[:, 0])
    a0n = c0[:, 0] / b_tip
    top_row = jnp.asarray(p0[-1])
    # natural ends of curves 2..K-1 (those below B_tip), in u, from the initial table
    ends0 = natural_ends(initial) / scale
    fit_set = set(range(1, K)) if fit_curves is None else {int(k) for k in fit_curves}
    if not fit_set or not fit_set <= set(range(1, K)):
        raise ValueError(f"fit_curves must be curve numbers between 1 and {K - 1} (the top curve "
                         f"{K} is fixed), got {sorted(fit_set)}")
    others_idx = np.array([k - 2 for k in range(2, K) if k in fit_set], dtype=int)
    fixed_c1, fixed_others = jnp.asarray(p0[0, :-1]), jnp.asarray(p0[1:-1])
    free0 = {}
    if 1 in fit_set:
        free0["curve1"] = fixed_c1
    if others_idx.size:
        free0["others"] = fixed_others[others_idx]

    def expand(free):
        full = dict(free)
        full["curve1"] = free.get("curve1", fixed_c1)
        full["others"] = (fixed_others.at[others_idx].set(free["others"]) if "others" in free
                          else fixed_others)
        return full

    if fit_stretch:
        free0["log_f"] = jnp.asarray(0.0)
        free0["log_c"] = jnp.asarray(0.0)

    has_end = np.isfinite(ends0)
    has_end[0] = False  # curve 1's end is exact by construction
    end_idx = np.nonzero(has_end)[0]
    u0 = jnp.asarray(ends0[end_idx])
    a0n_end = jnp.asarray(a0n[end_idx])
    pen = penalties
    t = jnp.linspace(0.0, 1.0, pen.samples)

    h, b, w, inc = _pad(measurements)
    w_sum = float(jnp.sum(w))
    b_tip_j = jnp.asarray(b_tip)
    h_tip_j = jnp.asarray(h_tip)
    flat0, unravel = jax.flatten_util.ravel_pytree(free0)

    def parts(flat):
        free = unravel(flat)
        p = _full_scaled(expand(free), top_row)
        coeffs = _scaled_to_coefficients(p, a0, b_tip_j, scale)
        if fit_stretch:
            table = _stretched(coeffs, h_tip_j, b_tip_j, free["log_f"], free["log_c"])
        else:
            table = ReferenceCurves(coefficients=coeffs, h_tip=h_tip_j, b_tip=b_tip_j)
        traced = _batched_trace(table, h, inc, capacity)
        err = (traced - b) / table.b_tip
        data = jnp.sum(w * err**2) / w_sum
        # natural ends (differentiable in curve 1) and the usable ranges
        u_end = _natural_ends_u(p[0], a0n_end, u0)
        ends_u = jnp.full((K,), jnp.nan).at[0].set(1.0).at[end_idx].set(u_end)
        ends_u = jnp.where(jnp.isnan(ends_u), 1.0, ends_u)
        usable = jax.lax.stop_gradient(jnp.concatenate([jnp.ones(1), ends_u[:-1]]))
        # ends on the tip
        b_end = jax.vmap(_polyval_u)(p[end_idx], a0n_end, u_end)
        ends_term = jnp.mean((b_end - 1.0) ** 2)
        # monotonic over the usable range
        # (curves 1..K-1; the top curve is fixed and horizontal)
        u_mono = jnp.minimum(1.1 * usable[:-1], 1.0)[:, None] * t[None, :]
        slopes = jax.vmap(_slope_u)(p[:-1], u_mono)
        mono = jnp.mean(jax.nn.relu(pen.slope_margin - slopes) ** 2)
        # curve k+1 above curve k over curve k+1's usable range
        u_up = usable[1:, None] * t[None, :]
        upper = jax.vmap(_polyval_u)(p[1:], jnp.asarray(a0n[1:]), u_up)
        lower = jax.vmap(_polyval_u)(p[:-1], jnp.asarray(a0n[:-1]), u_up)
        order = jnp.mean(jax.nn.relu(pen.gap_margin - (upper - lower)) ** 2)
        # the major loop does not cross itself (curve 1 against its own descending branch)
        loop = _loop_term(p[0], pen)
        prior = jnp.mean((flat - flat0) ** 2)
        penalty = (pen.ends * ends_term + pen.monotonic * mono + pen.order * order
                   + pen.loop * loop + pen.prior * prior)
        terms = {"ends": ends_term, "monotonic": mono, "order": order, "loop": loop, "prior": prior}
        return data + penalty, (data, penalty, terms)

    # the objective and its gradient are one program; the optimisers' steps call it rather than
    # compile it again inside their own programs
    value_and_grad = jax.jit(jax.value_and_grad(parts, has_aux=True))
    adam = optax.adam(learning_rate)

    @jax.jit
    def adam_update(flat, state, g):
        updates, state = adam.update(g, state, flat)
        return optax.apply_updates(flat, updates), state, jnp.linalg.norm(g)

    def adam_step(flat, state):
        (loss, aux), g = value_and_grad(flat)
        new, state, gnorm = adam_update(flat, state, g)
        return new, state, loss, aux, gnorm

    def loss_and_grad(flat):
        (loss, _), g = value_and_grad(jnp.asarray(flat))
        return loss, g

    losses, datas, pens, gnorms = [], [], [], []
    flat = flat0
    state = adam.init(flat)
    best = (math.inf, flat0)

    def record(loss, data, penalty, at):
        nonlocal best
        if loss < best[0]:
            best = (loss, at)
        losses.append(loss)
        datas.append(float(data))
        pens.append(float(penalty))

    for _ in range(int(steps)):
        new, state, loss, (data, penalty, _), gnorm = adam_step(flat, state)
        gnorms.append(float(gnorm))
        record(float(loss), data, penalty, flat)
        flat = new
    stages = ("adam",) if steps else ()
    if lbfgs_steps:
        flat = best[1]
        lbfgs_init, lbfgs_step = lbfgs_stepper(HostObjective(loss_and_grad, flat.size))
        state = lbfgs_init(flat)
        for _ in range(int(lbfgs_steps)):
            new, state, value = lbfgs_step(flat, state)
            (loss, (data, penalty, terms)), _ = value_and_grad(flat)
            if not math.isfinite(float(value)):
                break
            record(float(loss), data, penalty, flat)
            flat = new
        stages = stages + ("lbfgs",)
    # the final point too
    (loss, (data, penalty, terms)), _ = value_and_grad(flat)
    if float(loss) < best[0]:
        best = (float(loss), flat)
    (_, (_, _, terms)), _ = value_and_grad(best[1])
    free = unravel(best[1])
    p = _full_scaled(expand(free), top_row)
    coeffs = _scaled_to_coefficients(p, a0, b_tip_j, scale)
    f = c = 1.0
    if fit_stretch:
        f, c = float(jnp.exp(free["log_f"])), float(jnp.exp(free["log_c"]))
        table = _stretched(coeffs, h_tip_j, b_tip_j, free["log_f"], free["log_c"])
    else:
        table = ReferenceCurves(coefficients=coeffs, h_tip=h_tip_j, b_tip=b_tip_j)
    table = ReferenceCurves.create(np.asarray(table.coefficients), float(table.h_tip),
                                   float(table.b_tip), source="fitting.joint.joint_fit")
    data_rms = np.sqrt(np.asarray(datas)) * b_tip * (f if fit_stretch else 1.0)
    history = FitHistory(
        loss=np.asarray(losses),
        data_rms_g=data_rms,
        penalty=np.asarray(pens),
        stretch=(f, c),
        seconds=time.perf_counter() - t_start,
        stages=stages,
        grad_norm=np.asarray(gnorms),
        terms={k: float(v) for k, v in terms.items()},
    )
    return table, history


# ----------------------------------------------------------------------------------------------
# Side-by-side report


@dataclasses.dataclass(frozen=True)
class ComparisonReport:
    """Traced-B errors of two tables on named groups of measurements, side by side.

    Attributes:
        labels: names of the two tables, e.g. ("pipeline", "joint").
        rows: tuples (group, role, measurements, max_a, rms_a, max_b, rms_b), G, pooled over
            every measured sample of the group; role is "train" or "held-out".
        wins: tuples (group, better_max, better_rms), the number of the group's measurements on
            which table b's own max (RMS) error is below table a's. A group's pooled max is one
            sample of one measurement; the count says whether a difference is systematic.
        note: free text printed under the table (e.g. what the reference of a group is).
    """

    labels: tuple[str, str]
    rows: tuple
    wins: tuple = ()
    note: str = ""

    def __str__(self) -> str:
        a, b = self.labels
        head = (f"{'group':34s} {'role':8s} {'n':>3s}  {a + ' max':>13s} {a + ' rms':>13s}"
                f"  {b + ' max':>11s} {b + ' rms':>11s}   (G)")
        if self.wins:
            head += f"   {b} better on (max, rms)"
        wins = {w[0]: w[1:] for w in self.wins}
        lines = [head]
        for group, role, n, ma, ra, mb, rb in self.rows:
            line = f"{group:34s} {role:8s} {n:3d}  {ma:13.1f} {ra:13.1f}  {mb:11.1f} {rb:11.1f}"
            if group in wins:
                line += f"        {wins[group][0]:3d}, {wins[group][1]:3d} of {n}"
            lines.append(line)
        if self.note:
            lines.append(self.note)
        return "\n".join(lines)

    def row(self, group: str):
        """The row of ``group``."""
        for r in self.rows:
            if r[0] == group:
                return r
        raise KeyError(group)

    def win(self, group: str) -> tuple[int, int]:
        """(better_max, better_rms) of ``group``: on how many of its measurements table b beats
        table a."""
        for w in self.wins:
            if w[0] == group:
                return w[1], w[2]
        raise KeyError(group)


def compare(table_a: ReferenceCurves, table_b: ReferenceCurves,
            groups: Mapping[str, Sequence[Measurement]], *, train: Sequence[str] = (),
            labels: tuple[str, str] = ("pipeline", "joint"), note: str = "",
            capacity: int = hystjax.DEFAULT_CAPACITY) -> ComparisonReport:
    """:class:`ComparisonReport` of both tables on each group: the errors of
    :func:`traced_errors`, measurement by measurement (for the win counts), and pooled over the
    group's measured samples as :func:`traced_error` gives them; groups named in ``train`` are
    marked "train", the others "held-out"."""
    rows, wins = [], []
    for name, ms in groups.items():
        ms = list(ms)
        counts = [int(np.count_nonzero(m.measured)) for m in ms]
        ea = traced_errors(table_a, ms, capacity=capacity)
        eb = traced_errors(table_b, ms, capacity=capacity)
        rows.append((name, "train" if name in train else "held-out", len(ms),
                     *_pooled(ea, counts), *_pooled(eb, counts)))
        wins.append((name, sum(y[0] < x[0] for x, y in zip(ea, eb, strict=True)),
                     sum(y[1] < x[1] for x, y in zip(ea, eb, strict=True))))
    return ComparisonReport(labels=tuple(labels), rows=tuple(rows), wins=tuple(wins), note=note)
