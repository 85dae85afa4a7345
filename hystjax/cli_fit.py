"""``hystjax fit``: a reference-curve table from measured B-H loops (fitting.ge1964, fitting.joint,
fitting.rig).

    hystjax fit INPUT... --out CURVES.json [--format long|wpd|rig] [--h-unit U] [--b-unit U]
                [--demag D_M] [--stretch none|auto|F] [--joint] [--plot FIT.png]

Printed: the readers' cleaning report (stderr), then the per-curve residuals (max and RMS of
B_C - B, G) of the table after each stage -- the pipeline fit, after the joint fit, after the
stretch, the last being the table written -- each against the data as that table sees them.

Bad input: one line ``hystjax: error: <file>: ...`` on stderr, exit status 2. Suspicious but
usable input (a rig sample dropped as an outlier, a loop tip with an implausibly low B/H): a
``hystjax: warning: ...`` line on stderr.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import sys
import warnings
from pathlib import Path

from ._cli_common import fail


def add_parser(sub):
    """Register the ``fit`` subcommand on an argparse subparsers object."""
    f = sub.add_parser(
        "fit",
        help="fit a reference-curve table to measured B-H loops (the GE 1964 pipeline)",
        description="Fit the 11-curve table of the GE report (section 4.3.1) to a major ascending "
        "branch and ascending curves that start on the descending branch, and write it as JSON.",
    )
    f.add_argument("inputs", nargs="+", metavar="INPUT", help="data files")
    f.add_argument("--out", required=True, metavar="CURVES.json", help="table to write")
    f.add_argument("--format", choices=["long", "wpd", "rig"], default="long",
                   help="long CSV (curve,kind,H,B), WebPlotDigitizer export, or rig recording")
    f.add_argument("--h-unit", choices=["Oe", "A/m"], help="unit of H in the inputs")
    f.add_argument("--b-unit", choices=["G", "kG", "T"], help="unit of B in the inputs")
    f.add_argument("--demag", type=float, metavar="D_M",
                   help="the inputs are ring-sample data in H_i: correct to H_e = H_i + D_M B "
                   "(D_M in Oe/G; the report's rods: 1.5e-5)")
    f.add_argument("--stretch", default="none", metavar="none|auto|F",
                   help="stretch the table by eq. 6 along the report's magnetization parabola "
                   "(Table 4-1): auto = the report's F = 1.15; a number = that F. Only for data "
                   "whose major loop is the report's 8 kG, 0.405 Oe loop")
    f.add_argument("--magnetization-curve", metavar="H:B,H:B,H:B[,...]",
                   help="for --stretch with another material: loop tips (H_e in Oe : B in kG) of "
                   "its magnetization curve, at least three, ordered by B; the parabola of eq. 3 "
                   "goes through the last three (default: the report's Table 4-1, printed "
                   "parabola)")
    f.add_argument("--degree", type=int, default=7, help="polynomial degree (default 7)")
    f.add_argument("--joint", action="store_true",
                   help="then refine all coefficients jointly with optax through the tracing "
                   "model, so the traced B of every measured branch matches the data")
    f.add_argument("--joint-steps", type=int, default=200,
                   help="L-BFGS steps of --joint, from the pipeline's table (default 200)")
    f.add_argument("--plot", metavar="FIT.png", help="plot data, fitted curves and residuals")
    f.add_argument("--rx-ohm", type=float, metavar="OHM",
                   help="--format rig: the drive's series (measuring) resistor, ohm (default: "
                   "from the USST-RADSAT folder name)")

    return f


def run(args) -> int:
    """Run ``hystjax fit``; returns the exit status. Every warning raised on the way (a
    :class:`fitting.readers.LoopDataWarning`: a dropped rig sample, a loop beyond a table's tip, an
    implausible loop tip) is shown as one ``hystjax: warning: <message>`` line on stderr."""
    with _warnings_on_stderr():
        if args.format == "rig":
            return _fit_rig(args)
        return _fit_loops(args)


@contextlib.contextmanager
def _warnings_on_stderr():
    """Show each warning raised inside as one ``hystjax: warning: <message>`` line on stderr,
    every time it is raised."""
    from fitting.readers import LoopDataWarning

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"hystjax: warning: {message}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("always", LoopDataWarning)
        warnings.showwarning = show
        yield


def _fit_loops(args) -> int:
    """``hystjax fit`` of long or WebPlotDigitizer files: the GE pipeline, optionally the joint
    fit and the stretch; prints the residuals of the table after each stage."""
    import numpy as np

    from fitting import ge1964, readers

    from .curves import check_curves

    if args.rx_ohm is not None:
        return fail("--rx-ohm is for --format rig")
    if args.format == "wpd" and (args.h_unit is None or args.b_unit is None):
        return fail("--format wpd: give --h-unit and --b-unit (a WebPlotDigitizer export has no units)")
    if args.demag is not None and not (math.isfinite(args.demag) and args.demag >= 0):
        return fail(f"--demag {args.demag!r}: must be a non-negative number of Oe per G")
    if not 2 <= args.degree <= 12:
        return fail(f"--degree {args.degree}: must be between 2 and 12")
    if args.joint_steps < 1:
        return fail(f"--joint-steps {args.joint_steps}: must be at least 1")
    if args.stretch not in ("none", "auto"):
        try:
            flux = float(args.stretch)
        except ValueError:
            return fail(f"--stretch {args.stretch!r}: expected none, auto or a positive number")
        if not (math.isfinite(flux) and flux > 0):
            return fail(f"--stretch {args.stretch!r}: the flux factor must be positive")
    parabola = ge1964.PRINTED_PARABOLA
    if args.magnetization_curve is not None:
        if args.stretch == "none":
            return fail("--magnetization-curve is used only with --stretch auto or a flux factor")
        try:
            tips = [tuple(float(x) for x in item.split(":")) for item in args.magnetization_curve.split(",")]
        except ValueError:
            tips = []
        if len(tips) < 3 or any(len(t) != 2 or not all(math.isfinite(v) and v > 0 for v in t) for t in tips):
            return fail(f"--magnetization-curve {args.magnetization_curve!r}: expected at least three "
                        "positive H:B pairs (H_e in Oe, B in kG), e.g. 0.14:4,0.202:6,0.405:8")
        if any(b1 >= b2 or h1 >= h2 for (h1, b1), (h2, b2) in itertools.pairwise(tips)):
            return fail(f"--magnetization-curve {args.magnetization_curve!r}: H and B must both "
                        "increase from pair to pair")
        parabola = ge1964.magnetization_parabola(tips)
    out = Path(args.out)
    if not out.resolve().parent.is_dir() or out.is_dir():
        return fail(f"--out {out}: not a file in an existing folder")
    if args.plot and (problem := _plot_problem(args.plot)):
        return fail(problem)

    found = []  # (file, branch)
    for path in args.inputs:
        if args.format == "long":
            loops = readers.read_long_csv(path, h_unit=args.h_unit, b_unit=args.b_unit)
        else:
            loops = readers.read_wpd_csv(path, h_unit=args.h_unit, b_unit=args.b_unit)
        print(loops.report, file=sys.stderr)
        found.extend((str(path), br) for br in loops.branches)
    majors = [(p, b) for p, b in found if b.kind == "major-ascending"]
    rising = [(p, b) for p, b in found if b.kind == "ascending"]
    if len(majors) != 1:
        return fail(f"{', '.join(args.inputs)}: need exactly one major-ascending branch, found {len(majors)}")
    if not rising:
        return fail(f"{', '.join(args.inputs)}: need at least one ascending curve that starts on "
                    "the descending branch")
    major = majors[0]
    rising.sort(key=lambda pb: float(pb[1].b_g[0]))  # table order: by beginning flux density
    problem = _unfit_input(major, rising, degree=args.degree, d_m=args.demag)
    if problem:
        return fail(problem)
    i_tip = int(np.argmax(major[1].h_oe))
    h_tip, b_tip = float(major[1].h_oe[i_tip]), float(major[1].b_g[i_tip])
    try:
        table = ge1964.build_table(major[1], [br for _, br in rising], degree=args.degree,
                                   h_tip_oe=h_tip, b_tip_g=b_tip, d_m=args.demag)
    except ValueError as exc:
        return fail(f"{', '.join(args.inputs)}: the pipeline cannot fit these curves: {exc}")
    curve_numbers = (1, *range(3, 3 + 2 * len(rising), 2))
    data = [_in_table_field(br, args.demag) for _, br in [major, *rising]]
    stages = [("pipeline fit", ge1964.residual_report(data, table, curve_numbers=curve_numbers))]
    joint_note = ""
    if args.joint:
        from fitting import joint

        ms = []
        for path, br in [major, *rising]:
            m, rep = joint.branch_measurement(br, h_tip_oe=float(table.h_tip), d_m=args.demag, source=path)
            if rep.dropped:
                print(f"joint fit, {br.name} cleaned again in H_e: {rep}", file=sys.stderr)
            ms.append(m)
        before = joint.traced_error(table, ms)
        odd = tuple(range(1, 2 * len(rising) + 2, 2))  # the curves that stand for measured branches
        table, _ = joint.joint_fit(table, ms, steps=0, lbfgs_steps=args.joint_steps,
                                         fit_curves=odd)
        after = joint.traced_error(table, ms)
        joint_note = (f"joint fit (fitting.joint, {args.joint_steps} L-BFGS steps, curves "
                      f"{', '.join(map(str, odd))}) of the traced "
                      f"branches: max/RMS {before[0]:.1f}/{before[1]:.1f} G -> {after[0]:.1f}/{after[1]:.1f} G")
        print(joint_note)
        stages.append(("after joint fit", ge1964.residual_report(data, table, curve_numbers=curve_numbers)))
    stretch = None
    if args.stretch != "none":
        he_tip = float(table.h_tip)
        b_tip_kg = float(table.b_tip) / 1e3
        on_curve = float(ge1964.parabola_field(b_tip_kg, parabola))
        if abs(on_curve - he_tip) > 0.1 * he_tip:
            source = ("the report's magnetization parabola (Table 4-1, its 8 kG, 0.405 Oe loop)"
                      if args.magnetization_curve is None else "the --magnetization-curve parabola")
            return fail(f"--stretch {args.stretch}: this major loop's tip ({b_tip_kg * 1e3:.0f} G, "
                        f"{he_tip:.4g} Oe) is not on {source}, which gives {on_curve:.4g} Oe at "
                        f"{b_tip_kg * 1e3:.0f} G; give the material's own --magnetization-curve")
        flux = 1.15 if args.stretch == "auto" else float(args.stretch)
        stretch = ge1964.stretch_factors(flux, b_tip_kg=b_tip_kg, h_tip_oe=he_tip, parabola=parabola)
        table = ge1964.stretch(table, stretch.flux_factor, stretch.c)
        stretched = [_in_table_field(br, args.demag, stretch) for _, br in [major, *rising]]
        stages.append(("after stretch", ge1964.residual_report(stretched, table, curve_numbers=curve_numbers)))
    inputs = f"{args.format} file(s) {', '.join(str(p) for p in args.inputs)}"
    ge1964.save(out, table, inputs=inputs, degree=args.degree, d_m=args.demag, stretch=stretch,
                extra=joint_note)
    print(_residual_table(stages, out, stretch))
    print(f"wrote {out}: {table.coefficients.shape[0]} curves, tip {float(table.h_tip):.6g} Oe, "
          f"{float(table.b_tip):.6g} G")
    for finding in check_curves(table):
        print(f"hystjax: warning: {out}: {finding}", file=sys.stderr)
    if args.plot:
        _plot_fit(args.plot, table, [br for _, br in [major, *rising]], args.demag, stretch)
    return 0


def _plot_problem(plot) -> str | None:
    """What is wrong with ``--plot PATH`` (no such folder, a folder, an image type matplotlib
    cannot write), as a one-line message; None when nothing is."""
    from .cli import _plot_formats

    if not Path(plot).resolve().parent.is_dir() or Path(plot).is_dir():
        return f"--plot {plot}: not a file in an existing folder"
    suffix = Path(plot).suffix.lower().lstrip(".")
    if suffix not in _plot_formats():
        return (f"--plot {plot}: unknown image type {suffix!r}; use one of "
                + ", ".join(sorted(_plot_formats())))
    return None


def _unfit_input(major, rising, *, degree, d_m):
    """The first reason the pipeline cannot fit these branches (``(file, Branch)`` pairs, H in
    Oe, B in G), as a one-line message naming the file and the curve; None when there is none.
    Warns (:class:`fitting.readers.LoopDataWarning`) when the loop's tip has B / H_e below 10 G/Oe
    (a relative permeability no soft magnetic rod or ring has: the units are likely wrong)."""
    import numpy as np

    from fitting import readers

    need = degree + 1
    for path, br in [major, *rising]:
        n = np.unique(br.h_oe).size
        if n < need:
            return (f"{path}: curve {br.name!r} has points at {n} distinct H value"
                    f"{'' if n == 1 else 's'}; a degree-{degree} fit needs at least {need} per curve "
                    "(digitize more points or lower --degree)")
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
                f"{readers.B_SATURATION_MAX_G / 1e4:.2f} T, iron-cobalt): check --b-unit or the "
                "file's '# units:' line")
    if b_tip < 10.0 * he_tip:
        warnings.warn(f"{path}: the major loop's tip, {b_tip:.4g} G at {he_tip:.4g} Oe, has B/H = "
                      f"{b_tip / he_tip:.3g} G/Oe, a relative permeability below 10 that no soft "
                      "magnetic rod or ring sample has: check --h-unit and --b-unit",
                      readers.LoopDataWarning, stacklevel=2)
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


def _in_table_field(branch, d_m, stretch=None):
    """A measured branch as the table sees it: ``(H_e, B)`` (Oe, G), H_e = H_i + D_M B (eq. 1;
    ``d_m`` in Oe/G, None for none); with a :class:`fitting.ge1964.StretchFactors`, stretched like
    the table (eq. 6: a stretched table traces F B(C H)), H_e -> H_e / C and B -> F B."""
    from fitting import ge1964

    he = ge1964.demag_correct(branch.h_oe, branch.b_g, 0.0 if d_m is None else d_m)
    if stretch is None:
        return he, branch.b_g.copy()
    return he / stretch.c, branch.b_g * stretch.flux_factor


def _residual_table(stages, out, stretch) -> str:
    """The per-curve residuals (max |B_C - B| and RMS, G) of each stage's table, side by side;
    ``stages``: (label, :class:`fitting.ge1964.ResidualReport`) in order, the last one written."""
    head = f"{'curve':>5s}  {'points':>6s}"
    sub = " " * len(head)
    for label, _ in stages:
        head += f"  {label:>21s}"
        sub += f"  {'max |B_C - B|':>13s} {'RMS':>7s}"
    title = ("residuals B_C - B of each curve against its data (G), by stage; the last column is "
             f"the table written to {out}")
    lines = [title, head, sub]
    for rows in zip(*(report.rows for _, report in stages)):
        lines.append(f"{rows[0][0]:5d}  {rows[0][1]:6d}"
                     + "".join(f"  {mx:13.3f} {rms:7.3f}" for _, _, mx, rms in rows))
    if stretch is not None:
        lines.append(f"after stretch: against the data stretched like the table (eq. 6), B -> F B "
                     f"and H_e -> H_e / C, F = {stretch.flux_factor:g}, C = {stretch.c:.6g}")
    return "\n".join(lines)


def _fit_rig(args) -> int:
    """``hystjax fit --format rig``: rig recordings of the rod's major loop -> a Preisach model
    in the applied field -> generated reversal curves -> the GE table (fitting.rig)."""
    from fitting import ge1964, readers, rig

    from .curves import check_curves

    for flag, value, default in (("--demag", args.demag, None), ("--stretch", args.stretch, "none"),
                                 ("--joint", args.joint, False), ("--h-unit", args.h_unit, None),
                                 ("--b-unit", args.b_unit, None)):
        if value != default:
            return fail(f"{flag} does not apply to --format rig: a rig records the rod's apparent "
                        "loop in the applied field, in Oe and G")
    if args.rx_ohm is not None and not (math.isfinite(args.rx_ohm) and args.rx_ohm > 0):
        return fail(f"--rx-ohm {args.rx_ohm!r}: must be a positive resistance in ohm")
    if not 2 <= args.degree <= 12:
        return fail(f"--degree {args.degree}: must be between 2 and 12")
    out = Path(args.out)
    if not out.resolve().parent.is_dir() or out.is_dir():
        return fail(f"--out {out}: not a file in an existing folder")
    if args.plot and (problem := _plot_problem(args.plot)):
        return fail(problem)
    loops = []
    for path in args.inputs:
        rx = args.rx_ohm
        if rx is None:
            if Path(path).parent.name not in readers.USST_RX_OHM:
                return fail(f"{path}: the drive's series resistor is not known for folder "
                            f"{Path(path).parent.name!r}: give --rx-ohm")
            rx = readers.usst_rx_ohm(path)
        loops.append(readers.read_rig_csv(path, rx_ohm=rx))
    for loop in loops:
        print(f"{loop.source}: {loop.frequency_hz:.3g} Hz, {loop.n_cycles} cycles, amplitude "
              f"{loop.h_amplitude_oe:.4g} Oe, Hc {loop.coercivity_oe:.4g} Oe, Br {loop.remanence_g:.4g} G, "
              f"area {loop.area_g_oe:.4g} G Oe", file=sys.stderr)
    try:
        table, fit = rig.rig_table(loops, degree=args.degree)
    except ValueError as exc:
        return fail(f"{', '.join(args.inputs)}: {exc}")
    p = fit.params
    note = (f"Preisach model in the applied field fitted to {len(loops)} rig loop(s) (fitting.rig): "
            f"w_irr {p.w_irr_g:.5g} G, Hc median {p.hc_median_oe:.4g} Oe, sigma_ln {p.sigma_ln:.4g}, "
            f"sigma_u {p.sigma_u_oe:.4g} Oe, mu_i {p.mu_i:.5g}, B_s {p.b_s_g:.5g} G; loop misfit "
            f"RMS {fit.rms_g:.1f} G, max {fit.max_g:.1f} G; reversal curves generated by the model "
            "(the rig records only the major loop)")
    ge1964.save(out, table, inputs=f"rig recording(s) {', '.join(str(x) for x in args.inputs)}",
                degree=args.degree, extra=note)
    print(note)
    print(f"{'recording':40s} {'amplitude':>10s} {'B RMS err':>10s} {'B max err':>10s} {'area traced/measured':>21s}")
    predictions = [rig.predict_loop(table, loop) for loop in loops]
    for loop, pred in zip(loops, predictions, strict=True):
        print(f"{Path(loop.source).name:40s} {pred.h_amplitude_oe:9.4g}  {pred.rms_g:9.1f}  "
              f"{pred.max_g:9.1f}  {pred.area_ratio:20.3f}")
    print(f"wrote {out}: {table.coefficients.shape[0]} curves, tip {float(table.h_tip):.6g} Oe, "
          f"{float(table.b_tip):.6g} G")
    for finding in check_curves(table):
        print(f"hystjax: warning: {out}: {finding}", file=sys.stderr)
    if args.plot:
        from fitting.plots import plot_rig_loops

        plot_rig_loops(table, loops, predictions=predictions, path=args.plot,
                       title="rig recordings and the fitted table's traced steady loops")
    return 0


def _plot_fit(path, table, branches, d_m, stretch):
    """Write ``path``: the data (curve 1 first, then the ascending curves) in the table's field,
    stretched like the table, against the table's curves, with the curves over their usable
    ranges and the residuals (:func:`fitting.plots.plot_fit`)."""
    from fitting.plots import plot_fit
    from fitting.readers import Branch

    in_field = [Branch(br.name, br.kind, *_in_table_field(br, d_m, stretch)) for br in branches]
    plot_fit(table, in_field, path=path,
             title="data (points) and the table's curves (lines)"
             + (", stretched like the table" if stretch is not None else ""))
