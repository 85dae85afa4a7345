"""The GE 1964 fitting pipeline (report section 4.3.1 and Appendix II): measured B-H branches of
a ring sample -> an 11-curve :class:`hystjax.ReferenceCurves` table.

Steps, with the report's equation numbers:

1. :func:`demag_correct` -- ring-sample internal field to the rod's applied field,
   H_e = H_i + D_M B (section 4.3.1.1, eq. 1; Appendix II, eq. II-2).
2. :func:`fit_translated` -- translate a branch to begin at (0, 0) (eqs. II-3..II-6), least
   squares polynomial with no constant term (eq. II-7), the beginning B put back as a0 (eq. 2),
   optionally passing exactly through an end point. ``solver="qr"`` (default) works in the scaled
   variable u = X / X_scale with a QR factorisation; ``solver="normal"`` forms Appendix II's
   normal equations (eq. II-8) in raw units, for comparison.
3. :func:`magnetization_parabola`, :func:`stretch_factors`, :func:`stretch` -- the magnetization
   curve of Table 4-1, the extrapolating parabola (eq. 3), the field factor C (eq. 4) and the
   stretched coefficients A_jS = F C^(j-1) A_j (eqs. 5-6).
4. :func:`build_table` -- the 11 reference curves of section 4.3.1.2 (Figure 4-5).
5. :func:`residual_report` -- per-curve fit errors B_C - B (eq. II-10), printable.
6. :func:`save` -- :func:`hystjax.save_curves` with a provenance string.

Units: H (and the translated field X) in oersted, B in gauss, unless a name says otherwise
(``_kg`` = kilogauss). A branch is any object with ``.h_oe`` and ``.b_g`` arrays (such as
``fitting.readers.Branch``) or a ``(h_oe, b_g)`` pair.

Choices this module makes where the report is silent (Figure 4-5 and the fitted data are lost):

* **Curve 1** is translated from the negative tip (-H_tip, -B_tip) (not from its first data
  point, so that a0 = -B_tip exactly as the table requires) and fitted over X in [0, 2 H_tip],
  constrained to end exactly on the tip.

Additions to the report's least squares (each a linear inequality on the coefficients, solved
exactly with the equality constraints as one least-squares problem with linear inequalities,
:func:`_lsi`; where the report's unconstrained fit satisfies them, the fit is the report's):

* **Rising curves**: every curve has dB/dX >= 1e-3 B_tip / (2 H_tip) over the range it is used
  on and 10 % beyond (a degree-7 fit to a reversal curve that starts with a small reversible
  slope dips just after its start).
* **A major loop that does not cross itself**: curve 1's ascending branch never lies above the
  descending branch the tracer makes of it, B_down(H) = -B_1(H_tip - H), i.e.
  B_1(X) + B_1(2 H_tip - X) <= -min(1e-4 B_tip, 1e-3 B_tip (2 H_tip - X) / (2 H_tip)) for X in
  [H_tip, 2 H_tip] (a margin that closes at the tip, where the branches meet by construction).
  Near the tip a major loop's branches run within a few gauss of each other (the surrogate's:
  15 G at 0.06 Oe from the tip), and a plain degree-7 fit's error there is larger, so it can
  cross (the surrogate's by 98 G, over the last 0.085 Oe before each tip). The margins are those
  of :class:`fitting.joint.Penalties`, so that the joint fit starts from a table its penalties
  accept.
* **Curves 3, 5, 7, 9** (the measured ascending curves from the descending branch, sorted by
  their beginning B) are translated from their first data point and constrained to pass through
  the tip at their natural end X_e = H_tip - H_begin.
* **Extrapolation** (the dashed parts of Figure 4-5): each curve k >= 2 must reach the end
  abscissa of the curve immediately below. Measured data stop at the tip, and ascending curves
  from the descending branch merge into the major branch there, so beyond its natural end X_e
  every curve 2..10 is continued by the major ascending branch's own second-order continuation
  beyond the tip, B = B_tip + s d + q d^2 / 2 with d = X - X_e (slope s and curvature q <= 0 of a
  quadratic fitted to the last 10 % of curve 1's data; held flat past its vertex). Those points
  (at the data's mean spacing) are appended to the curve's points and the polynomial is fitted
  over the whole range, data plus continuation (the report: "each polynomial was fitted over the
  complete range, including the extrapolated portion"), through the tip at X_e. A measured
  curve 2i+1 is fitted up to the end of the measured curve 2i-1 below (2 H_tip for curve 3),
  which covers the end of the interpolated curve 2i in between; an interpolated curve up to the
  end of the measured curve below it.
* **Curves 2, 4, 6, 8** are interpolated between their measured neighbours: the curve begins on
  the descending major branch (taken, by the loop's symmetry, as B_down(H) = -B_1(H_tip - H) from
  the fitted curve 1) at a0 midway between the neighbours' a0 (so the interpolation coefficient
  of eq. 7 is 1/2 at the beginning, as in Figure 4-7), and ends on the tip at its natural end
  X_e = H_tip - H_begin. Its shape is the mean of the neighbours' shapes normalised to their
  boxes: with u = X / X_e, B = a0 + (B_tip - a0) mean_n[(B_n(u X_n) - a0_n) / (B_tip - a0_n)],
  X_n the neighbour's natural end. (The report's own k-interpolation, eqs. 7-8 as the tracer
  applies them in eqs. 72-76, was tried: against the analytic loop of tests/analytic_loop.py it
  misses the true reversal curves by up to 540 G = 5.8 % of B_tip on curve 2; the normalised
  mean by up to 200 G.) The curve is sampled, continued as above and fitted like a measured one.
* **Curve 10** begins midway between curve 9's a0 and the top curve's, with the shape of curve 9
  alone normalised into its box (the horizontal top curve has no shape to average).
* **Curve 11** is the horizontal line a0 = B_tip (1 + ``top_margin``): above every other curve,
  since each curve k <= 10 is at most B_tip up to its end abscissa, the range curve k+1 is
  used over.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Iterable, Sequence

import numpy as np

import hystjax
from hystjax import ReferenceCurves

__all__ = [
    "D_M_REPORT",
    "TABLE_4_1",
    "PRINTED_PARABOLA",
    "Fit",
    "StretchFactors",
    "ResidualReport",
    "demag_correct",
    "fit_translated",
    "magnetization_parabola",
    "parabola_field",
    "stretch_factors",
    "stretch",
    "build_table",
    "reinterpolate",
    "residual_report",
    "provenance_text",
    "save",
]

#: Demagnetization factor of the report's rods, Oe/G (section 4.3.1.1).
D_M_REPORT = 1.5e-5

#: Table 4-1, points on the magnetization curve: (H_e in Oe, B in kG), the tips of the major
#: loops of the 2, 4, 6 and 8 kG Allegheny Ludlum sets.
TABLE_4_1 = ((0.084, 2.0), (0.140, 4.0), (0.202, 6.0), (0.405, 8.0))

#: Eq. (3) as printed: H_e = 0.436 - 0.144 B + 0.0175 B^2 (H_e in Oe, B in kG), as (a, b, c).
#: The exact parabola through the last three points of Table 4-1 is (0.439, -0.14525, 0.017625)
#: (see :func:`magnetization_parabola`); the printed one passes through (4, 0.140) and
#: (6, 0.202) exactly but gives 0.404 (not 0.405) Oe at 8 kG. The report's 0.5924 Oe at 9.2 kG
#: and C = 0.68366 follow from the printed coefficients (the exact ones give 0.59448 Oe and
#: C = 0.68127), so :func:`stretch_factors` uses the printed ones by default.
PRINTED_PARABOLA = (0.436, -0.144, 0.0175)


# ----------------------------------------------------------------------------------------------
# Inputs


def _branch_arrays(branch) -> tuple[np.ndarray, np.ndarray]:
    """(h_oe, b_g) float64 arrays of a branch object or an (h, b) pair."""
    if hasattr(branch, "h_oe") and hasattr(branch, "b_g"):
        h, b = branch.h_oe, branch.b_g
    else:
        h, b = branch
    h = np.asarray(h, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    if h.shape != b.shape or h.size < 2:
        raise ValueError(f"a branch needs equal-length H and B arrays of at least 2 points, got "
                         f"{h.shape} and {b.shape}")
    if not (np.all(np.isfinite(h)) and np.all(np.isfinite(b))):
        raise ValueError("a branch has non-finite H or B values")
    return h, b


def demag_correct(h_internal_oe, b_g, d_m: float = D_M_REPORT):
    """Applied (external) field of a rod from a ring sample's internal field, eq. (1) of section
    4.3.1.1 (eq. II-2 of Appendix II): H_e = H_i + D_M B.

    Args:
        h_internal_oe: internal field H_i of the ring sample, Oe (array or scalar).
        b_g: flux density B, G (same shape).
        d_m: demagnetization factor D_M, Oe/G (the report's rods: 1.5e-5 Oe/G; 0 when the input
            is already the external field).

    Returns:
        H_e, Oe (numpy array).
    """
    return np.asarray(h_internal_oe, dtype=np.float64) + d_m * np.asarray(b_g, dtype=np.float64)


# ----------------------------------------------------------------------------------------------
# Least squares (Appendix II)


@dataclasses.dataclass(frozen=True)
class Fit:
    """A translated polynomial fit (eq. 2 of section 4.3.1.2; eqs. II-7..II-10).

    Attributes:
        coefficients: (degree+1,) ascending a0..aD; a0 = beginning B (G), a_j in G/Oe**j, in
            the translated field X = H - h_begin (Oe).
        h_begin: field of the beginning point, Oe.
        b_begin: flux density of the beginning point (= a0), G.
        condition: 2-norm condition number of the matrix the solver factorised: the scaled
            design matrix for "qr", the (bordered) normal-equation matrix for "normal".
        solver: "qr" or "normal".
        max_error: max |B_C - B| over the fitted points (eq. II-10), G.
        rms_error: RMS of B_C - B over the fitted points, G.
    """

    coefficients: np.ndarray
    h_begin: float
    b_begin: float
    condition: float
    solver: str
    max_error: float
    rms_error: float

    def __call__(self, x_oe):
        """B (G) at translated field X (Oe)."""
        return np.polynomial.polynomial.polyval(np.asarray(x_oe, dtype=np.float64), self.coefficients)


def _lsi(e, f, g, h):
    """min ||e x - f|| subject to g x >= h (Lawson & Hanson, *Solving Least Squares Problems*,
    1974, ch. 23): with e = Q R, z = R x - Q^T f turns it into the least-distance problem
    min ||z|| s.t. (g R^-1) z >= h - g R^-1 Q^T f, solved exactly by one non-negative least
    squares problem (ch. 23, algorithm LDP). Deterministic; returns (x, active) with ``active``
    the number of constraints that bind."""
    from scipy.optimize import nnls

    q, r = np.linalg.qr(e)
    x_free = np.linalg.solve(r, q.T @ f)
    if np.all(g @ x_free >= h):
        return x_free, 0
    gr = np.linalg.solve(r.T, g.T).T  # g R^-1
    hh = h - gr @ (q.T @ f)
    n = e.shape[1]
    # LDP: u >= 0 minimising || [gr^T; hh^T] u - e_{n+1} ||
    a = np.vstack([gr.T, hh[None, :]])
    rhs = np.zeros(n + 1)
    rhs[-1] = 1.0
    u, _ = nnls(a, rhs, maxiter=50 * a.shape[1])
    resid = a @ u - rhs
    if abs(resid[-1]) < 1e-12:
        raise ValueError("the constrained fit is infeasible (the constraints contradict each other)")
    z = -resid[:n] / resid[-1]
    x = np.linalg.solve(r, z + q.T @ f)
    return x, int(np.count_nonzero(u > 0))


def fit_translated(h_oe, b_g, degree: int = 7, *, end=None, solver: str = "qr", begin=None,
                   monotone: bool = False, monotone_to: float | None = None,
                   min_slope: float = 0.0, monotone_points: int = 201, loop: bool = False,
                   loop_gap: float = 0.0, loop_slope: float = 0.0) -> Fit:
    """Least-squares polynomial of a translated ascending branch (Appendix II; section 4.3.1.2).

    The branch is translated so that its beginning point is (0, 0) (eqs. II-3..II-6), the
    polynomial B_S = A_1 X + ... + A_D X^D without constant term is fitted by least squares
    (eq. II-7), and the beginning flux density is put back as the constant a0 (eq. 2).

    Args:
        h_oe: field of each point, Oe, (N,), ascending branch (already demag-corrected).
        b_g: flux density of each point, G, (N,).
        degree: polynomial degree D (7 in the report).
        end: optional (x_end_oe, b_end_g): translated field (Oe) and *absolute* flux density (G)
            the polynomial must pass through exactly (a linear equality constraint).
        solver: "qr" -- the scaled variable u = X / X_scale (X_scale = x_end, or the largest X)
            and a QR factorisation of the design matrix, the end constraint eliminated;
            "normal" -- Appendix II's normal equations (eq. II-8) in raw units, solved directly
            (the end constraint by a Lagrange multiplier, a bordered system). Both minimise the
            same sum of squares; "normal" squares the condition number.
        begin: optional (h_begin_oe, b_begin_g) to translate from instead of the first point;
            then every point is fitted (otherwise points 2..N, as in Appendix II).
        monotone: also require dB/dX >= 0 at ``monotone_points`` evenly spaced X over the fitted
            range (``solver="qr"`` only). Not in the report: a degree-7 fit to a reversal curve
            that starts with a small reversible slope can dip just after its beginning, which the
            tracer would follow as a flux density falling while the field rises. The problem
            stays a linear least squares with linear inequalities, solved exactly
            (Lawson-Hanson LSI via NNLS, :func:`_lsi`); where the unconstrained fit is already
            monotonic the result is the same fit.
        monotone_to: translated field X (Oe) up to which the slope constraint holds (default:
            the fitted range).
        min_slope: the smallest slope dB/dX allowed, G/Oe (default 0).
        loop: the branch is the ascending branch of a major loop (curve 1; needs ``end`` and
            ``solver="qr"``): also require it never to lie above the loop's descending branch.
            The loop is taken as symmetric about the midpoint of its beginning and end, as the
            tracer takes it (the descending branch is the ascending one turned through 180
            degrees, B_down(H) = -B_1(H_tip - H) for curve 1), so in the translated field the
            descending branch is B_down(X) = b_begin + b_end - B(X_end - X), and the constraint
            is B_down(X) - B(X) >= min(loop_gap, loop_slope (X_end - X)) at ``monotone_points``
            evenly spaced X in [X_end / 2, X_end) (the gap is symmetric about X_end / 2 and
            zero at the tips by construction). For curve 1 that is
            B_1(X) + B_1(2 H_tip - X) <= -min(loop_gap, loop_slope (2 H_tip - X)). Not in the
            report: a plain degree-7 fit can put the ascending branch above the descending one
            near the tips, where the data's branches run close together, and the traced loop
            then crosses itself (negative area there, a curve beginning there beginning outside
            the loop). Linear in the coefficients, it joins the slope constraint in the same
            exact LSI problem; where the unconstrained fit already keeps the margin, the result
            is the same fit.
        loop_gap: the smallest gap B_down - B_up the loop constraint allows away from the tips,
            G (default 0).
        loop_slope: the rate, G/Oe, at which the allowed gap closes towards the tip:
            min(loop_gap, loop_slope (X_end - X)) (default 0).

    Returns:
        :class:`Fit` (coefficients a0..aD in G/Oe**j).
    """
    h, b = _branch_arrays((h_oe, b_g))
    if degree < 1:
        raise ValueError(f"degree must be at least 1, got {degree}")
    if loop and end is None:
        raise ValueError("loop=True needs the end point (the loop's tip)")
    if begin is None:
        h0, b0 = float(h[0]), float(b[0])
        h, b = h[1:], b[1:]
    else:
        h0, b0 = float(begin[0]), float(begin[1])
    x = h - h0  # eq. II-5
    y = b - b0  # eq. II-6
    n_unknowns = degree - (1 if end is not None else 0)
    if x.size < n_unknowns:
        raise ValueError(f"{x.size} points cannot determine a degree-{degree} fit")
    powers = np.arange(1, degree + 1)
    if solver == "qr":
        scale = float(end[0]) if end is not None else float(np.max(np.abs(x)))
        if not scale > 0:
            raise ValueError("the branch has no extent in H (or the end abscissa is not > 0)")
        u = x / scale
        if end is None:
            design = u[:, None] ** powers
            rhs = y
        else:
            t = float(end[1]) - b0  # translated end value; u_end = 1
            # b_D = t - sum_{j<D} b_j, so y - t u^D = sum_{j<D} b_j (u^j - u^D)
            design = u[:, None] ** powers[:-1] - u[:, None] ** degree
            rhs = y - t * u**degree
        constraints = []
        if design.shape[1] and monotone:
            u_to = max(1.0, float(np.max(u))) if monotone_to is None else float(monotone_to) / scale
            ug = np.linspace(0.0, u_to, int(monotone_points))[:, None]
            floor = np.full(ug.shape[0], float(min_slope) * scale)  # dB/du >= min_slope * scale
            if end is None:
                g, hg = powers * ug ** (powers - 1), floor
            else:
                g = powers[:-1] * ug ** (powers[:-1] - 1) - degree * ug ** (degree - 1)
                hg = floor - t * degree * ug[:, 0] ** (degree - 1)
            constraints.append((g, hg))
        if design.shape[1] and loop:
            # u_end = 1; with w_j(u) = u^j + (1-u)^j and b_D eliminated, the gap is
            # B_down - B = t (1 - w_D) - sum_{j<D} b_j (w_j - w_D) >= margin. Each row is divided
            # by 1 - u > 0 (same feasible set; the rows shrink like 1 - u towards the tip).
            n = int(monotone_points)
            ul = (0.5 + 0.5 * np.arange(n) / n)[:, None]
            w = ul ** powers + (1.0 - ul) ** powers
            margin = np.minimum(float(loop_gap), float(loop_slope) * scale * (1.0 - ul[:, 0]))
            g = -(w[:, :-1] - w[:, -1:])
            hg = margin - t * (1.0 - w[:, -1])
            constraints.append((g / (1.0 - ul), hg / (1.0 - ul[:, 0])))
        if constraints:
            g = np.vstack([c[0] for c in constraints])
            hg = np.concatenate([c[1] for c in constraints])
            scaled, _ = _lsi(design, rhs, g, hg)
            condition = float(np.linalg.cond(design))
        elif design.shape[1]:
            q, r = np.linalg.qr(design)
            scaled = np.linalg.solve(r, q.T @ rhs)
            condition = float(np.linalg.cond(design))
        else:
            scaled, condition = np.zeros(0), 1.0
        if end is not None:
            scaled = np.append(scaled, t - scaled.sum())
        coeffs = scaled / scale**powers
    elif solver == "normal":
        if monotone or loop:
            raise ValueError("monotone=True and loop=True need solver='qr'")
        design = x[:, None] ** powers
        matrix = design.T @ design  # the sums of H_S^(i+j) of eq. II-8
        rhs = design.T @ y
        if end is not None:
            v = float(end[0]) ** powers
            matrix = np.block([[matrix, v[:, None]], [v[None, :], np.zeros((1, 1))]])
            rhs = np.append(rhs, float(end[1]) - b0)
        condition = float(np.linalg.cond(matrix))
        coeffs = np.linalg.solve(matrix, rhs)[:degree]
    else:
        raise ValueError(f"solver must be 'qr' or 'normal', got {solver!r}")
    coefficients = np.concatenate([[b0], coeffs])
    err = np.polynomial.polynomial.polyval(x, coefficients) - b  # eq. II-10 (B_C - B)
    return Fit(
        coefficients=coefficients,
        h_begin=h0,
        b_begin=b0,
        condition=condition,
        solver=solver,
        max_error=float(np.max(np.abs(err))) if err.size else 0.0,
        rms_error=float(np.sqrt(np.mean(err**2))) if err.size else 0.0,
    )


# ----------------------------------------------------------------------------------------------
# Magnetization curve and stretching (eqs. 3-6)


def magnetization_parabola(table: Sequence[tuple[float, float]] = TABLE_4_1) -> tuple[float, float, float]:
    """The parabola H_e = a + b B + c B^2 through the last three points of a magnetization-curve
    table (eq. 3 of section 4.3.1.2; Table 4-1 by default).

    Args:
        table: rows (H_e in Oe, B in kG), ordered by B.

    Returns:
        (a in Oe, b in Oe/kG, c in Oe/kG^2). For Table 4-1 this is exactly
        (0.439, -0.14525, 0.017625); the report prints (0.436, -0.144, 0.0175) --
        :data:`PRINTED_PARABOLA`, which misses the 8 kG point by 0.001 Oe.
    """
    pts = np.asarray(table, dtype=np.float64)[-3:]
    if pts.shape != (3, 2):
        raise ValueError("the table needs at least three (H_e, B) rows")
    h, bk = pts[:, 0], pts[:, 1]
    a, b, c = np.linalg.solve(np.vander(bk, 3, increasing=True), h)
    return float(a), float(b), float(c)


def parabola_field(b_kg, parabola=PRINTED_PARABOLA):
    """H_e (Oe) on the parabola (a, b, c) of eq. (3) at flux density ``b_kg`` (kG)."""
    a, b, c = parabola
    b_kg = np.asarray(b_kg, dtype=np.float64)
    return a + b * b_kg + c * b_kg**2


@dataclasses.dataclass(frozen=True)
class StretchFactors:
    """The stretching of section 4.3.1.2.

    Attributes:
        flux_factor: F, the flux-density stretching factor (dimensionless; 1.15 in the report).
        b_tip_kg: the stretched tip flux density F B_tip, kG (9.2).
        h_tip_oe: H_e at the stretched tip from the parabola, eq. (3), Oe (0.5924).
        c: C = H_tip,original / H_tip,stretched, eq. (4) (0.68366); the field is stretched by 1/C.
    """

    flux_factor: float
    b_tip_kg: float
    h_tip_oe: float
    c: float


def stretch_factors(flux_factor: float = 1.15, *, b_tip_kg: float = 8.0, h_tip_oe: float = 0.405,
                    parabola=PRINTED_PARABOLA) -> StretchFactors:
    """Stretching factors of section 4.3.1.2, eq. (4).

    Args:
        flux_factor: F (dimensionless).
        b_tip_kg: tip flux density of the fitted loop, kG (8 kG in the report).
        h_tip_oe: tip field of the fitted loop, Oe (0.405 Oe, Table 4-1).
        parabola: (a, b, c) of eq. (3), H_e in Oe and B in kG; the printed coefficients by
            default (reproducing 0.5924 Oe); pass :func:`magnetization_parabola`'s exact fit for
            0.59448 Oe and C = 0.68127.

    Returns:
        :class:`StretchFactors` with F B_tip (kG), H_e(F B_tip) (Oe) and C = h_tip_oe / H_e(F B_tip).
    """
    b_new = flux_factor * b_tip_kg
    h_new = float(parabola_field(b_new, parabola))
    return StretchFactors(flux_factor=flux_factor, b_tip_kg=b_new, h_tip_oe=h_new, c=h_tip_oe / h_new)


def stretch(coefficients, flux_factor: float, c: float):
    """Stretched reference curves, eqs. (5)-(6): A_jS = F C^(j-1) A_j (report's 1-based j; in
    the 0-based a_j of hystjax, a_jS = F C^j a_j).

    A stretched table traces B_S(H) = F B(C H) for any field history.

    Args:
        coefficients: a :class:`hystjax.ReferenceCurves` (Oe, G), or a (K, D+1) coefficient
            array (G/Oe**j).
        flux_factor: F (dimensionless).
        c: C, the reciprocal of the field stretching factor (dimensionless).

    Returns:
        For a table: a new :class:`hystjax.ReferenceCurves` with tip (H_tip / C, F B_tip).
        For an array: the stretched array.
    """
    if isinstance(coefficients, ReferenceCurves):
        table = coefficients
        coeffs = stretch(np.asarray(table.coefficients), flux_factor, c)
        return ReferenceCurves.create(coeffs, float(table.h_tip) / c,
                                      flux_factor * float(table.b_tip), source="stretched table")
    coeffs = np.asarray(coefficients, dtype=np.float64)
    return flux_factor * c ** np.arange(coeffs.shape[-1]) * coeffs


# ----------------------------------------------------------------------------------------------
# The 11-curve table (section 4.3.1.2, Figure 4-5)


def _poly(coeffs, x):
    return np.polynomial.polynomial.polyval(np.asarray(x, dtype=np.float64), coeffs)


def _first_crossing(coeffs, level, x_max, samples=20001):
    """Smallest X in [0, x_max] with polynomial(X) >= level (refined by bisection), or NaN."""
    x = np.linspace(0.0, x_max, samples)
    hit = np.nonzero(_poly(coeffs, x) >= level)[0]
    if not hit.size:
        return math.nan
    i = hit[0]
    if i == 0:
        return 0.0
    lo, hi = x[i - 1], x[i]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _poly(coeffs, mid) >= level:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def _tip_continuation(x, y, x_tip):
    """The major ascending branch's second-order continuation beyond the tip, as a function of
    the distance d >= 0 beyond it: B - B_tip = s d + q d^2 / 2 (G), with the slope s (G/Oe) and
    curvature q <= 0 (G/Oe^2) of a quadratic fitted to the points in the last 10 % of curve 1's
    range (at least 3 points); held flat beyond the vertex d = -s/q so it never decreases."""
    sel = x >= x_tip - 0.1 * x_tip
    if np.count_nonzero(sel) < 3:
        sel = np.argsort(np.abs(x - x_tip))[:3]
    p = np.polynomial.polynomial.polyfit(x[sel] - x_tip, y[sel], 2)
    s, q = max(float(p[1]), 0.0), min(2.0 * float(p[2]), 0.0)
    d_vertex = -s / q if q < 0 else math.inf

    def rise(d):
        d = np.minimum(np.asarray(d, dtype=np.float64), d_vertex)
        return s * d + 0.5 * q * d**2

    return rise


def _extended(x, y, x_end, x_need, b_tip, rise):
    """Points on [0, x_need]: the data up to their last point, continued beyond it up to x_need
    (at the data's mean spacing) along the tip continuation B = B_tip + rise(X - x_end)."""
    keep = x <= x_need
    x, y = x[keep], y[keep]
    x_last = float(np.max(x))
    if x_need > x_last:
        dx = x_last / max(x.size - 1, 1)
        n = max(int(math.ceil((x_need - x_last) / dx)), 3)
        xe = np.linspace(x_last, x_need, n + 1)[1:]
        x = np.concatenate([x, xe])
        y = np.concatenate([y, b_tip + rise(np.maximum(xe - x_end, 0.0))])
    return x, y


def _box_average(neighbours, b_begin, x_end, b_tip, samples):
    """An interpolated curve on [0, x_end] from (0, b_begin) to (x_end, b_tip): the mean of the
    neighbours' normalised shapes, each neighbour (coefficients, natural end X_n) mapped onto the
    unit box, (P_n(u X_n) - a0_n) / (B_tip - a0_n) at u = X / x_end, scaled into this curve's box."""
    x = np.linspace(0.0, x_end, samples)
    u = x / x_end
    shape = np.mean([(_poly(c, u * xn) - c[0]) / (b_tip - c[0]) for c, xn in neighbours], axis=0)
    return x, b_begin + (b_tip - b_begin) * shape


def _with_even_rows(odd_rows, odd_ends, top, rise, *, h_tip, b_tip, degree, samples, solver,
                    monotone, floor):
    """Rows 1..K of the table: the measured (odd) rows with the interpolated curves 2, 4, ...
    between them and the top row (module docstring: curves 2, 4, 6, 8 and 10)."""

    def reach(x_need):
        return min(1.1 * x_need, 2.0 * h_tip)

    def even_curve(i):
        # between measured curves i-1 and i (i = len(odd_rows): between the last one and the top)
        upper_a0 = odd_rows[i][0] if i < len(odd_rows) else top[0]
        b_begin = 0.5 * (odd_rows[i - 1][0] + upper_a0)
        # beginning on the descending branch B_down(H) = -B_1(H_tip - H); natural end
        # X_e = H_tip - H_begin is where curve 1 reaches -b_begin
        x_end = _first_crossing(odd_rows[0], -b_begin, 2.0 * h_tip)
        x_need = odd_ends[i - 1]
        neighbours = [(odd_rows[j], odd_ends[j]) for j in (i - 1, i) if j < len(odd_rows)]
        x, y = _box_average(neighbours, b_begin, x_end, b_tip, samples)
        x, y = _extended(x, y, x_end, x_need, b_tip, rise)
        return fit_translated(x, y, degree, end=(x_end, b_tip), solver=solver,
                              monotone=monotone, monotone_to=reach(x_need),
                              min_slope=floor).coefficients

    rows = [odd_rows[0]]
    for i in range(1, len(odd_rows)):
        rows.append(even_curve(i))
        rows.append(odd_rows[i])
    rows.append(even_curve(len(odd_rows)))  # curve 10, between 9 and 11
    rows.append(top)
    return rows


def reinterpolate(table: ReferenceCurves, *, samples: int = 400, monotone: bool = True) -> ReferenceCurves:
    """Rebuild the interpolated curves 2, 4, ..., K-1 of a table from its curves 1, 3, ..., K-2
    and its top curve, as :func:`build_table` makes them (module docstring), with each measured
    curve's natural end taken from the table itself (where curve 1 reaches -a0, as the tracer's
    descending branch B_down(H) = -B_1(H_tip - H) has it) and the tip continuation from curve 1's
    own polynomial. For a table whose odd curves were refitted (e.g. by
    :func:`fitting.joint.joint_fit`, whose training data never touch the interpolated curves),
    this keeps the interpolated curves consistent with their neighbours. Curve 1 is kept as it
    is (so is whether its major loop crosses itself: :func:`build_table` fits it under the loop
    constraint, the joint fit under its loop penalty, and :func:`hystjax.check_curves` reports a
    crossing).

    Args:
        table: an odd number K >= 5 of curves in Oe and G, built like :func:`build_table`'s.
        samples, monotone: as in :func:`build_table`.
    """
    c = np.asarray(table.coefficients, dtype=np.float64)
    k, d1 = c.shape
    if k < 5 or k % 2 == 0:
        raise ValueError(f"reinterpolate needs an odd number of at least 5 curves, got {k}")
    h_tip, b_tip = float(table.h_tip), float(table.b_tip)
    odd_rows = [c[i] for i in range(0, k - 1, 2)]
    odd_ends = [2.0 * h_tip] + [_first_crossing(c[0], -row[0], 2.0 * h_tip) for row in odd_rows[1:]]
    x1 = np.linspace(0.0, 2.0 * h_tip, 401)
    rise = _tip_continuation(x1, _poly(c[0], x1), 2.0 * h_tip)
    floor = 1e-3 * b_tip / (2.0 * h_tip) if monotone else 0.0
    rows = _with_even_rows(odd_rows, odd_ends, c[-1], rise, h_tip=h_tip, b_tip=b_tip, degree=d1 - 1,
                           samples=samples, solver="qr", monotone=monotone, floor=floor)
    return ReferenceCurves.create(np.asarray(rows), h_tip, b_tip, source="ge1964.reinterpolate")


def build_table(major_ascending, ascending_curves: Iterable, *, degree: int = 7, h_tip_oe: float,
                b_tip_g: float, d_m: float | None = None, samples: int = 400,
                top_margin: float = 1e-3, solver: str = "qr", monotone: bool = True,
                loop: bool = True) -> ReferenceCurves:
    """The 11-curve reference table of section 4.3.1.2 (Figure 4-5) from measured branches.

    Args:
        major_ascending: curve 1, the ascending branch of the major loop from (-H_tip, -B_tip) to
            (H_tip, B_tip): a branch (``.h_oe``/``.b_g``, or an (h_oe, b_g) pair), H in Oe, B in G.
        ascending_curves: the four ascending curves that begin on the descending major branch
            and end at the tip (the report's curves 3, 5, 7, 9), in any order (sorted by their
            beginning B). Any number >= 1 works: with M measured curves the table has 2M + 3
            curves.
        degree: polynomial degree (7 in the report).
        h_tip_oe: tip field of the data, Oe, in the same field as the branches (the ring's H_i
            when ``d_m`` is given; the table's tip is then H_tip + D_M B_tip).
        b_tip_g: tip flux density, G.
        d_m: demagnetization factor D_M (Oe/G) to apply (eq. 1), or None if the branches are
            already in the rod's external field H_e.
        samples: points sampled along each interpolated curve for its fit.
        top_margin: the top curve lies at B_tip (1 + top_margin).
        solver: least-squares solver, see :func:`fit_translated`.
        monotone: fit every curve with dB/dX >= 0 over its fitted range (see
            :func:`fit_translated`; a documented addition to the report's least squares, which
            changes nothing where the report's fit is monotonic already). Needs ``solver="qr"``.
        loop: fit curve 1 so that the major loop does not cross itself: its ascending branch
            never above its descending branch B_down(H) = -B_1(H_tip - H), i.e.
            B_1(X) + B_1(2 H_tip - X) <= 0 for X in [H_tip, 2 H_tip] (``loop=True`` of
            :func:`fit_translated`, with the margin of the module docstring; another documented
            addition to the report's least squares, which changes nothing where the report's
            curve 1 keeps that margin). Needs ``solver="qr"``.

    Returns:
        :class:`hystjax.ReferenceCurves` in Oe and G, rows ordered by a0. The construction
        (extrapolation, interpolation, top curve) is described in the module docstring.
    """
    b_tip = float(b_tip_g)
    dm = 0.0 if d_m is None else float(d_m)
    h_tip = float(h_tip_oe) + dm * b_tip
    # the slope floor and the reach of the monotonic constraint: 1e-3 B_tip per 2 H_tip, up to
    # 10 % beyond each curve's usable range (capped at 2 H_tip), the margins of
    # fitting.joint.Penalties, so that the joint fit starts from a table its penalties accept
    floor = 1e-3 * b_tip / (2.0 * h_tip) if monotone else 0.0
    # the loop's margin, those of fitting.joint.Penalties too: the gap between the branches at
    # least 1e-4 B_tip (gap_margin), closing towards the tips at 1e-3 B_tip per 2 H_tip
    # (slope_margin), since the branches meet there
    loop_gap, loop_slope = 1e-4 * b_tip, 1e-3 * b_tip / (2.0 * h_tip)

    def reach(x_need):
        return min(1.1 * x_need, 2.0 * h_tip)

    def corrected(branch):
        h, b = _branch_arrays(branch)
        return demag_correct(h, b, dm), b

    # curve 1
    h1, b1 = corrected(major_ascending)
    x1 = h1 + h_tip
    fit1 = fit_translated(x1, b1, degree, begin=(0.0, -b_tip), end=(2.0 * h_tip, b_tip), solver=solver,
                          monotone=monotone, min_slope=floor, loop=loop, loop_gap=loop_gap,
                          loop_slope=loop_slope)
    rows = [fit1.coefficients]
    rise = _tip_continuation(x1, b1, 2.0 * h_tip)

    # measured curves (3, 5, 7, 9), lowest beginning first
    measured = sorted((corrected(c) for c in ascending_curves), key=lambda hb: hb[1][0])
    if not measured:
        raise ValueError("at least one ascending curve from the descending branch is needed")
    odd_rows, odd_ends = [fit1.coefficients], [2.0 * h_tip]
    for h, b in measured:
        x, y = h - h[0], b
        x_end = h_tip - h[0]
        if not (0.0 < x_end < 2.0 * h_tip and -b_tip < b[0] < b_tip):
            raise ValueError(f"an ascending curve begins at ({h[0]:.6g} Oe, {b[0]:.6g} G), not "
                             "inside the major loop")
        x_need = odd_ends[-1]
        xx, yy = _extended(x, y, x_end, x_need, b_tip, rise)
        fit = fit_translated(xx, yy, degree, end=(x_end, b_tip), solver=solver, monotone=monotone,
                             monotone_to=reach(x_need), min_slope=floor)
        odd_rows.append(fit.coefficients)
        odd_ends.append(x_end)
    top = np.zeros(degree + 1)
    top[0] = b_tip * (1.0 + top_margin)
    if not odd_rows[-1][0] < top[0]:
        raise ValueError("the highest ascending curve begins at or above B_tip")

    rows = _with_even_rows(odd_rows, odd_ends, top, rise, h_tip=h_tip, b_tip=b_tip, degree=degree,
                           samples=samples, solver=solver, monotone=monotone, floor=floor)
    return ReferenceCurves.create(np.asarray(rows), h_tip, b_tip, source="ge1964.build_table")


# ----------------------------------------------------------------------------------------------
# Residuals (Appendix II's printout) and saving


@dataclasses.dataclass(frozen=True)
class ResidualReport:
    """Per-curve fit errors B_C - B (eq. II-10), G.

    Attributes:
        rows: tuples (curve number, points, max |error| G, RMS error G).
    """

    rows: tuple

    def __str__(self) -> str:
        lines = ["curve  points   max |B_C - B| (G)   RMS (G)"]
        for curve, n, mx, rms in self.rows:
            lines.append(f"{curve:5d}  {n:6d}   {mx:17.3f}   {rms:8.3f}")
        return "\n".join(lines)

    @property
    def max_error(self) -> float:
        """Largest |error| over all curves, G."""
        return max(r[2] for r in self.rows)


def residual_report(branches, table: ReferenceCurves, *, curve_numbers: Sequence[int] = (1, 3, 5, 7, 9),
                    d_m: float | None = None) -> ResidualReport:
    """Errors of a table against the branches it was fitted to, like Appendix II's printout
    (eqs. II-9, II-10).

    Args:
        branches: the measured branches (curve 1 first, then the ascending curves in the order
            of ``curve_numbers``), H in Oe (H_i if ``d_m`` is given), B in G.
        table: the reference table (Oe, G).
        curve_numbers: the 1-based table row of each branch. Curve 1 is translated from the
            negative tip, the others from their first point.
        d_m: demagnetization factor, Oe/G, as given to :func:`build_table` (None: no correction).

    Returns:
        :class:`ResidualReport` (``print`` it).
    """
    coeffs = np.asarray(table.coefficients)
    h_tip = float(table.h_tip)
    dm = 0.0 if d_m is None else float(d_m)
    branches = list(branches)
    if curve_numbers == (1, 3, 5, 7, 9) and len(branches) == 5:
        # ascending curves sorted by beginning B, as build_table numbers them
        rest = sorted(branches[1:], key=lambda br: _branch_arrays(br)[1][0])
        branches = [branches[0]] + rest
    rows = []
    for curve, branch in zip(curve_numbers, branches):
        h, b = _branch_arrays(branch)
        h = demag_correct(h, b, dm)
        x = h + h_tip if curve == 1 else h - h[0]
        err = _poly(coeffs[curve - 1], x) - b
        rows.append((int(curve), int(b.size), float(np.max(np.abs(err))), float(np.sqrt(np.mean(err**2)))))
    return ResidualReport(rows=tuple(rows))


def provenance_text(inputs: str, *, degree: int = 7, d_m: float | None = None,
                    stretch: StretchFactors | None = None, extra: str = "") -> str:
    """Provenance string for a table built by this module: the inputs and settings."""
    parts = [
        "GE 1964 report section 4.3.1 / Appendix II pipeline (fitting.ge1964.build_table)",
        f"inputs: {inputs}",
        f"degree {degree} least squares in the translated field, through the tip at each curve's "
        "natural end, constrained to rise (dB/dX >= 0) and, for curve 1, to keep the major loop "
        "from crossing itself (B_1(X) + B_1(2 H_tip - X) <= 0); curves 2,4,..,10 interpolated "
        "with a0 midway (mean of the neighbours' box-normalised shapes); curves continued beyond the tip by the major branch's quadratic "
        "tip continuation; top curve horizontal",
        "demagnetization: " + ("none (input is H_e)" if d_m is None else f"H_e = H_i + {d_m:g} Oe/G * B (eq. 1)"),
    ]
    if stretch is not None:
        parts.append(f"stretched by eq. 6 with F = {stretch.flux_factor:g}, C = {stretch.c:.6g}")
    if extra:
        parts.append(extra)
    return "; ".join(parts)


def save(path, table: ReferenceCurves, *, inputs: str, degree: int = 7, d_m: float | None = None,
         stretch: StretchFactors | None = None, extra: str = "", h_unit: str = "Oe",
         b_unit: str = "G") -> str:
    """Write ``table`` with :func:`hystjax.save_curves` and a provenance string built by
    :func:`provenance_text` from ``inputs`` (free text naming the data) and the settings.

    Args:
        path: destination JSON file.
        table: the table (Oe, G).
        inputs: description of the input branches (files, sample, units).
        degree, d_m, stretch, extra: settings recorded in the provenance (D_M in Oe/G).
        h_unit, b_unit: units written in the file ("Oe"/"A/m"; "G"/"kG"/"T").

    Returns:
        The provenance string written.
    """
    text = provenance_text(inputs, degree=degree, d_m=d_m, stretch=stretch, extra=extra)
    hystjax.save_curves(path, table, provenance=text, h_unit=h_unit, b_unit=b_unit)
    return text
