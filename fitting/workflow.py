"""The fit workflow: measured B-H branches in, a checked reference-curve table with its residuals
and provenance out (:func:`fit_loops`).

It applies one set of rules wherever a table is fitted from loop data (``hystjax fit``, the
fitting notebook, a user's script):

* the branches: exactly one major ascending branch (curve 1) and at least one ascending curve
  leaving the descending branch; the ascending curves are numbered 3, 5, ..., 2M + 1 in the
  order of their beginning flux density (section 4.3.1);
* the tip: the major ascending branch's point of largest H (Oe) and its B (G), in the data's
  field (the ring's H_i when ``d_m`` is given; the table's tip is then H_e = H_i + D_M B);
* the stages: the report's pipeline (:func:`fitting.ge1964.build_table`), optionally the joint
  fit of the curves that stand for measured branches (:func:`fitting.joint.joint_fit`), optionally
  the stretch of eq. 6 along a magnetization parabola (eqs. 3-5), each with its per-curve
  residuals against the data as that stage's table sees them.

Units: H in Oe, B in G, D_M in Oe/G, magnetization-curve tips in (Oe, kG) as in Table 4-1.
"""

from __future__ import annotations

import dataclasses
import itertools
import string
import warnings
from collections.abc import Sequence

import numpy as np

from hystjax import ReferenceCurves

from . import ge1964, joint, readers

__all__ = ["FitInputError", "FitResult", "JointFitSummary", "check_settings", "fit_loops",
           "in_table_field"]

#: The report's flux stretch factor F (eq. 6: its 8 kG data stretched to the flight rods' 9.2 kG).
REPORT_FLUX_FACTOR = 1.15


class FitInputError(ValueError):
    """Branches or settings the workflow cannot fit: one line naming the file and the curve, or
    the setting. A setting is named in ``template`` as ``$name`` (its keyword in
    :func:`fit_loops`); :meth:`spelled` names it otherwise, e.g. as a command-line flag."""

    def __init__(self, template: str):
        self.template = template
        super().__init__(self.spelled(lambda name: name))

    def spelled(self, spell) -> str:
        """The message with each setting named by ``spell(keyword)``."""
        names = ("degree", "d_m", "joint_steps", "stretch", "magnetization_curve")
        return string.Template(self.template).safe_substitute({n: spell(n) for n in names})


@dataclasses.dataclass(frozen=True)
class JointFitSummary:
    """What the joint fit did: L-BFGS ``steps`` on ``curves`` (table numbers), and the traced
    error of the measured branches (max |B_traced - B|, RMS; G) before and after."""

    steps: int
    curves: tuple[int, ...]
    before_g: tuple[float, float]
    after_g: tuple[float, float]

    def note(self) -> str:
        """One line for the printout and the table's provenance."""
        (b_max, b_rms), (a_max, a_rms) = self.before_g, self.after_g
        return (f"joint fit (fitting.joint, {self.steps} L-BFGS steps, curves "
                f"{', '.join(map(str, self.curves))}) of the traced "
                f"branches: max/RMS {b_max:.1f}/{b_rms:.1f} G -> {a_max:.1f}/{a_rms:.1f} G")


@dataclasses.dataclass(frozen=True)
class FitResult:
    """The outcome of :func:`fit_loops`.

    Attributes:
        table: the table to use and save (Oe, G): the last stage's.
        fitted: the table before the stretch (the pipeline's, or the joint fit's), which traces
            the data in their own field.
        pipeline: the report's pipeline table.
        major, ascending: the fitted branches as read (H in Oe, the data's field; B in G), the
            ascending curves in table order; ``sources`` names the file of each, major first.
        curve_numbers: the table curve standing for each fitted branch: 1, 3, ..., 2M + 1.
        h_tip_oe, b_tip_g: the data's loop tip (Oe, G): the major ascending branch's point of
            largest H, in the data's field (the ring's H_i when ``d_m`` is given).
        stages: (label, :class:`fitting.ge1964.ResidualReport`) per stage, the last one
            ``table``'s.
        joint: the joint fit's summary, None without one.
        stretch: the eq. 6 factors applied, None without a stretch.
        degree: polynomial degree; d_m: the demagnetisation factor D_M (Oe/G), None for data in
            the rod's field H_e.
    """

    table: ReferenceCurves
    fitted: ReferenceCurves
    pipeline: ReferenceCurves
    major: readers.Branch
    ascending: tuple[readers.Branch, ...]
    sources: tuple[str, ...]
    curve_numbers: tuple[int, ...]
    h_tip_oe: float
    b_tip_g: float
    stages: tuple[tuple[str, ge1964.ResidualReport], ...]
    joint: JointFitSummary | None
    stretch: ge1964.StretchFactors | None
    degree: int
    d_m: float | None

    @property
    def branches(self) -> tuple[readers.Branch, ...]:
        """The fitted branches, major ascending first, then the ascending curves in order."""
        return (self.major, *self.ascending)

    def residual_table(self, out) -> str:
        """The per-curve residuals (max |B_C - B| and RMS, G) of every stage side by side, as
        ``hystjax fit`` prints them; ``out`` names the file the last stage's table goes to."""
        head = f"{'curve':>5s}  {'points':>6s}"
        sub = " " * len(head)
        for label, _ in self.stages:
            head += f"  {label:>21s}"
            sub += f"  {'max |B_C - B|':>13s} {'RMS':>7s}"
        title = ("residuals B_C - B of each curve against its data (G), by stage; the last column "
                 f"is the table written to {out}")
        lines = [title, head, sub]
        for rows in zip(*(report.rows for _, report in self.stages)):
            lines.append(f"{rows[0][0]:5d}  {rows[0][1]:6d}"
                         + "".join(f"  {mx:13.3f} {rms:7.3f}" for _, _, mx, rms in rows))
        if self.stretch is not None:
            lines.append("after stretch: against the data stretched like the table (eq. 6), B -> "
                         f"F B and H_e -> H_e / C, F = {self.stretch.flux_factor:g}, "
                         f"C = {self.stretch.c:.6g}")
        return "\n".join(lines)

    def save(self, path, *, inputs: str) -> str:
        """Write ``table`` to ``path`` (:func:`fitting.ge1964.save`) with a provenance naming
        ``inputs`` (free text: the files, the sample, the units) and this fit's settings;
        returns the provenance written."""
        return ge1964.save(path, self.table, inputs=inputs, degree=self.degree, d_m=self.d_m,
                           stretch=self.stretch, extra="" if self.joint is None else self.joint.note())


def in_table_field(branch: readers.Branch, d_m: float | None,
                   stretch: ge1964.StretchFactors | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A measured branch as the table sees it: ``(H_e, B)`` (Oe, G), H_e = H_i + D_M B (eq. 1;
    ``d_m`` in Oe/G, None for none); with stretch factors, stretched like the table (eq. 6: a
    stretched table traces F B(C H)), H_e -> H_e / C and B -> F B."""
    he = ge1964.demag_correct(branch.h_oe, branch.b_g, 0.0 if d_m is None else d_m)
    if stretch is None:
        return he, branch.b_g.copy()
    return he / stretch.c, branch.b_g * stretch.flux_factor


def fit_loops(
    loops: readers.LoopSet | Sequence[readers.LoopSet],
    *,
    degree: int = 7,
    d_m: float | None = None,
    joint_steps: int = 0,
    stretch: float | str | None = None,
    magnetization_curve: Sequence[tuple[float, float]] | None = None,
) -> FitResult:
    """Fit a reference-curve table to measured branches (the rules in the module docstring).

    Args:
        loops: the branches read by :mod:`fitting.readers`, one :class:`~fitting.readers.LoopSet`
            or several (one per file); H in Oe, B in G.
        degree: polynomial degree of the reference curves (2 to 12; the report's is 7).
        d_m: demagnetisation factor D_M, Oe/G, for ring-sample data in the internal field H_i
            (corrected to H_e = H_i + D_M B, eq. 1; the report's rods: 1.5e-5); None: the data
            are in the rod's field H_e.
        joint_steps: L-BFGS steps of the joint fit after the pipeline; 0 for none.
        stretch: None, "auto" (the report's F = 1.15) or a flux factor F > 0: stretch the table
            by eq. 6 along the magnetization parabola, which must pass within 10 % of the major
            loop's tip.
        magnetization_curve: for the stretch of another material than the report's: at least three
            loop tips (H_e in Oe, B in kG) of its magnetization curve, H and B increasing; the
            parabola of eq. 3 goes through the last three. Default: the report's Table 4-1.

    Raises:
        FitInputError: branches or settings the workflow cannot fit (one line naming the file,
            the curve or the setting).

    Warns :class:`fitting.readers.LoopDataWarning` where a loop tip has B / H_e below 10 G/Oe
    (the units are likely wrong) and where the joint fit drops points on cleaning a branch again
    in H_e.
    """
    loop_sets = [loops] if isinstance(loops, readers.LoopSet) else list(loops)
    flux, parabola = check_settings(degree=degree, d_m=d_m, joint_steps=joint_steps, stretch=stretch,
                                    magnetization_curve=magnetization_curve)
    found = [(ls.source, br) for ls in loop_sets for br in ls.branches]
    majors = [(p, b) for p, b in found if b.kind == "major-ascending"]
    rising = [(p, b) for p, b in found if b.kind == "ascending"]
    names = ", ".join(dict.fromkeys(ls.source for ls in loop_sets))
    if len(majors) != 1:
        raise FitInputError(f"{names}: need exactly one major-ascending branch, found {len(majors)}")
    if not rising:
        raise FitInputError(f"{names}: need at least one ascending curve that starts on the "
                            "descending branch")
    major = majors[0]
    rising.sort(key=lambda pb: float(pb[1].b_g[0]))  # table order: by beginning flux density
    problem = _unfit_input(major, rising, degree=degree, d_m=d_m)
    if problem:
        raise FitInputError(problem)
    i_tip = int(np.argmax(major[1].h_oe))
    h_tip, b_tip = float(major[1].h_oe[i_tip]), float(major[1].b_g[i_tip])
    try:
        pipeline = ge1964.build_table(major[1], [br for _, br in rising], degree=degree,
                                      h_tip_oe=h_tip, b_tip_g=b_tip, d_m=d_m)
    except ValueError as exc:
        raise FitInputError(f"{names}: the pipeline cannot fit these curves: {exc}") from None
    curve_numbers = (1, *range(3, 3 + 2 * len(rising), 2))
    pairs = [major, *rising]
    data = [in_table_field(br, d_m) for _, br in pairs]
    stages = [("pipeline fit", ge1964.residual_report(data, pipeline, curve_numbers=curve_numbers))]
    table, summary = pipeline, None
    if joint_steps:
        ms = []
        for path, br in pairs:
            m, rep = joint.branch_measurement(br, h_tip_oe=float(pipeline.h_tip), d_m=d_m, source=path)
            if rep.dropped:
                warnings.warn(f"joint fit, {br.name} cleaned again in H_e: {rep}",
                              readers.LoopDataWarning, stacklevel=2)
            ms.append(m)
        before = joint.traced_error(pipeline, ms)
        odd = tuple(range(1, 2 * len(rising) + 2, 2))  # the curves that stand for measured branches
        table, _ = joint.joint_fit(pipeline, ms, steps=0, lbfgs_steps=joint_steps, fit_curves=odd)
        summary = JointFitSummary(joint_steps, odd, before, joint.traced_error(table, ms))
        stages.append(("after joint fit", ge1964.residual_report(data, table, curve_numbers=curve_numbers)))
    fitted, factors = table, None
    if flux is not None:
        he_tip = float(table.h_tip)
        b_tip_kg = float(table.b_tip) / 1e3
        on_curve = float(ge1964.parabola_field(b_tip_kg, parabola))
        if abs(on_curve - he_tip) > 0.1 * he_tip:
            source = ("the report's magnetization parabola (Table 4-1, its 8 kG, 0.405 Oe loop)"
                      if magnetization_curve is None else "the $magnetization_curve parabola")
            raise FitInputError(
                f"$stretch {stretch}: this major loop's tip ({b_tip_kg * 1e3:.0f} G, {he_tip:.4g} Oe) "
                f"is not on {source}, which gives {on_curve:.4g} Oe at {b_tip_kg * 1e3:.0f} G; give "
                "the material's own $magnetization_curve")
        factors = ge1964.stretch_factors(flux, b_tip_kg=b_tip_kg, h_tip_oe=he_tip, parabola=parabola)
        table = ge1964.stretch(table, factors.flux_factor, factors.c)
        stretched = [in_table_field(br, d_m, factors) for _, br in pairs]
        stages.append(("after stretch", ge1964.residual_report(stretched, table, curve_numbers=curve_numbers)))
    return FitResult(
        table=table, fitted=fitted, pipeline=pipeline, major=major[1],
        ascending=tuple(br for _, br in rising), sources=tuple(p for p, _ in pairs),
        curve_numbers=curve_numbers, h_tip_oe=h_tip, b_tip_g=b_tip, stages=tuple(stages), joint=summary, stretch=factors,
        degree=degree, d_m=d_m)


def check_settings(*, degree: int = 7, d_m: float | None = None, joint_steps: int = 0,
                   stretch: float | str | None = None,
                   magnetization_curve: Sequence[tuple[float, float]] | None = None):
    """The settings of :func:`fit_loops` checked before any data are read: returns the flux
    factor F (None for no stretch) and the magnetization parabola of eq. 3; raises
    :class:`FitInputError` naming the setting that is wrong."""
    if d_m is not None and not (np.isfinite(d_m) and d_m >= 0):
        raise FitInputError(f"$d_m {d_m!r}: must be a non-negative number of Oe per G")
    if not 2 <= degree <= 12:
        raise FitInputError(f"$degree {degree}: must be between 2 and 12")
    if joint_steps < 0:
        raise FitInputError(f"$joint_steps {joint_steps}: must be 0 (no joint fit) or more")
    flux = None
    if stretch == "auto":
        flux = REPORT_FLUX_FACTOR
    elif stretch is not None:
        if isinstance(stretch, str):
            raise FitInputError(f"$stretch {stretch!r}: expected none, auto or a positive number")
        flux = float(stretch)
        if not (np.isfinite(flux) and flux > 0):
            raise FitInputError(f"$stretch {stretch!r}: the flux factor must be positive")
    parabola = ge1964.PRINTED_PARABOLA
    if magnetization_curve is not None:
        if flux is None:
            raise FitInputError("$magnetization_curve is used only with $stretch auto or a flux factor")
        tips = [tuple(t) for t in magnetization_curve]
        if len(tips) < 3 or any(len(t) != 2 or not all(np.isfinite(v) and v > 0 for v in t)
                                for t in tips):
            raise FitInputError(f"$magnetization_curve {tips!r}: expected at least three positive "
                                "H:B pairs (H_e in Oe, B in kG), e.g. 0.14:4,0.202:6,0.405:8")
        if any(b1 >= b2 or h1 >= h2 for (h1, b1), (h2, b2) in itertools.pairwise(tips)):
            raise FitInputError(f"$magnetization_curve {tips!r}: H and B must both increase from "
                                "pair to pair")
        parabola = ge1964.magnetization_parabola(tips)
    return flux, parabola


def _unfit_input(major, rising, *, degree, d_m):
    """The first reason the pipeline cannot fit these branches (``(file, Branch)`` pairs, H in
    Oe, B in G), as a one-line message naming the file and the curve; None when there is none.
    Warns (:class:`fitting.readers.LoopDataWarning`) when the loop's tip has B / H_e below 10 G/Oe
    (a relative permeability no soft magnetic rod or ring has: the units are likely wrong)."""
    need = degree + 1
    for path, br in [major, *rising]:
        n = np.unique(br.h_oe).size
        if n < need:
            return (f"{path}: curve {br.name!r} has points at {n} distinct H value"
                    f"{'' if n == 1 else 's'}; a degree-{degree} fit needs at least {need} per curve "
                    "(digitize more points or lower the degree)")
    path, br = major
    h, b = br.h_oe, br.b_g
    if not (h.min() < 0 < h.max() and b.min() < 0 < b.max()):
        return (f"{path}: the major-ascending branch {br.name!r} runs from ({h[0]:.4g} Oe, "
                f"{b[0]:.5g} G) to ({h[-1]:.4g} Oe, {b[-1]:.5g} G); it must run from the negative "
                "tip of the loop to the positive one, across H = 0 and B = 0")
    dm = 0.0 if d_m is None else d_m
    i_tip = int(np.argmax(h))
    b_tip = float(b[i_tip])
    he_tip = float(h[i_tip]) + dm * b_tip
    if b_tip - he_tip > readers.B_SATURATION_MAX_G:
        return (f"{path}: the major loop's tip, {b_tip:.5g} G at {he_tip:.4g} Oe, lies beyond the "
                f"saturation of any soft magnetic material ({readers.B_SATURATION_MAX_G:.0f} G = "
                f"{readers.B_SATURATION_MAX_G / 1e4:.2f} T, iron-cobalt): check the B unit "
                "(--b-unit or the file's '# units:' line)")
    if b_tip < 10.0 * he_tip:
        warnings.warn(f"{path}: the major loop's tip, {b_tip:.4g} G at {he_tip:.4g} Oe, has B/H = "
                      f"{b_tip / he_tip:.3g} G/Oe, a relative permeability below 10 that no soft "
                      "magnetic rod or ring sample has: check the H and B units (--h-unit, --b-unit or the "
                      "file's '# units:' line)",
                      readers.LoopDataWarning, stacklevel=3)
    for path, br in rising:
        b0 = float(br.b_g[0])
        he0 = float(br.h_oe[0]) + dm * b0
        if not (-he_tip < he0 < he_tip and -b_tip < b0 < b_tip):
            return (f"{path}: curve {br.name!r} begins at ({he0:.4g} Oe, {b0:.5g} G), outside the "
                    f"major loop of {major[1].name!r} (tip +-{he_tip:.4g} Oe, +-{b_tip:.5g} G"
                    f"{', H_e' if d_m is not None else ''}); an ascending curve must begin on the "
                    "loop's descending branch")
    for (_, lo), (path, hi) in itertools.pairwise(rising):
        if lo.b_g[0] == hi.b_g[0]:
            return (f"{path}: curves {lo.name!r} and {hi.name!r} both begin at B = "
                    f"{float(hi.b_g[0]):.6g} G; the table needs ascending curves that begin apart")
    return None
