"""``hystjax fit``: a reference-curve table from measured B-H loops (fitting.ge1964, fitting.joint,
fitting.rig).

    hystjax fit INPUT... --out CURVES.json [--format long|wpd|rig] [--h-unit U] [--b-unit U]
                [--demag D_M] [--stretch none|auto|F] [--joint] [--plot FIT.png]
                [--model ge1964|preisach|flatley-henretty|jiles-atherton|all]

``--model`` other than ge1964 fits that rod model (fitting.models) and writes a
hystjax-rod-model/1 file; ``all`` fits every model, prints their leave-one-curve-out
comparison, writes each model's file (OUT with the model's name added) and names the best.
With ``--format rig`` the models are fitted to the recorded steady loops, and ``all`` leaves
each recording out in turn (a recording at another amplitude is then predicted).

Printed: the readers' cleaning report (stderr), then the per-curve residuals (max and RMS of
B_C - B, G) of the table after each stage -- the pipeline fit, after the joint fit, after the
stretch, the last being the table written -- each against the data as that table sees them.

Bad input: one line ``hystjax: error: <file>: ...`` on stderr, exit status 2. Suspicious but
usable input (a rig sample dropped as an outlier, a loop tip with an implausibly low B/H): a
``hystjax: warning: ...`` line on stderr.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
import warnings
from pathlib import Path

from ._common import fail, plot_problem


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
    f.add_argument("--model", default="ge1964",
                   choices=["ge1964", "preisach", "flatley-henretty", "jiles-atherton", "all"],
                   help="rod model to fit (default ge1964, the report's table); all: fit every "
                   "model, compare them on curves left out of their fit, write each")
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
        if args.model != "ge1964":
            for flag, value, default in (("--stretch", args.stretch, "none"),
                                         ("--joint", args.joint, False),
                                         ("--magnetization-curve", args.magnetization_curve, None)):
                if value != default:
                    return fail(f"{flag} applies to --model ge1964 only")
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
    """``hystjax fit`` of long or WebPlotDigitizer files: :func:`fitting.workflow.fit_loops`,
    then the residuals of each stage printed and the table written."""
    from fitting import readers, workflow

    from ..curves import check_curves

    if args.rx_ohm is not None:
        return fail("--rx-ohm is for --format rig")
    if args.format == "wpd" and (args.h_unit is None or args.b_unit is None):
        return fail("--format wpd: give --h-unit and --b-unit (a WebPlotDigitizer export has no units)")
    if args.joint_steps < 1:
        return fail(f"--joint-steps {args.joint_steps}: must be at least 1")
    settings = {"degree": args.degree, "d_m": args.demag,
                "joint_steps": args.joint_steps if args.joint else 0,
                "stretch": _stretch_setting(args.stretch), "magnetization_curve": None}
    if args.magnetization_curve is not None:
        try:
            settings["magnetization_curve"] = [tuple(float(x) for x in item.split(":"))
                                               for item in args.magnetization_curve.split(",")]
        except ValueError:
            return fail(f"--magnetization-curve {args.magnetization_curve!r}: expected at least three "
                        "positive H:B pairs (H_e in Oe, B in kG), e.g. 0.14:4,0.202:6,0.405:8")
    try:
        workflow.check_settings(**settings)
    except workflow.FitInputError as exc:
        return fail(exc.spelled(_FLAGS.get))
    if problem := _output_problem(args):
        return fail(problem)
    out = Path(args.out)

    loop_sets = []
    for path in args.inputs:
        if args.format == "long":
            loops = readers.read_long_csv(path, h_unit=args.h_unit, b_unit=args.b_unit)
        else:
            loops = readers.read_wpd_csv(path, h_unit=args.h_unit, b_unit=args.b_unit)
        print(loops.report, file=sys.stderr)
        loop_sets.append(loops)
    if args.model != "ge1964":
        return _fit_models(args, loop_sets)
    cycles = [br.name for ls in loop_sets for br in ls.cycles()]
    if cycles:
        print(f"hystjax: the GE table does not use the steady loops ({', '.join(cycles)}); "
              "--model preisach or all fits and judges the models on them", file=sys.stderr)
    try:
        result = workflow.fit_loops(loop_sets, **settings)
    except workflow.FitInputError as exc:
        return fail(exc.spelled(_FLAGS.get))
    if result.joint is not None:
        print(result.joint.note())
    result.save(out, inputs=f"{args.format} file(s) {', '.join(str(p) for p in args.inputs)}")
    table = result.table
    print(result.residual_table(out))
    print(f"wrote {out}: {table.coefficients.shape[0]} curves, tip {float(table.h_tip):.6g} Oe, "
          f"{float(table.b_tip):.6g} G")
    for finding in check_curves(table):
        print(f"hystjax: warning: {out}: {finding}", file=sys.stderr)
    if args.plot:
        _plot_fit(args.plot, table, result.branches, args.demag, result.stretch)
    return 0


def _fit_models(args, loop_sets) -> int:
    """``hystjax fit --model NAME|all`` of measured branches: fit the rod model(s)
    (fitting.models) to every branch, print each fit's errors and, for ``all``, the
    leave-one-curve-out comparison; write each model's file."""
    from fitting import ge1964, models

    branches = [br for ls in loop_sets for br in ls.branches]
    inputs = f"{args.format} file(s) {', '.join(str(p) for p in args.inputs)}"
    note = "" if args.demag is None else f", ring data corrected by D_M {args.demag:g} Oe/G"

    def save_table(path, table, extra):
        ge1964.save(path, table, inputs=inputs, degree=args.degree, d_m=args.demag, extra=extra)

    return _compare_models(
        args, lambda name: models.fit_model(name, branches, d_m=args.demag, degree=args.degree),
        lambda name, fit: models.cross_validate(name, branches, d_m=args.demag,
                                                degree=args.degree, fit=fit),
        models.experiments(branches, d_m=args.demag).b_tip, inputs + note, save_table,
        "curve")


def _fit_rig_models(args, loops) -> int:
    """``hystjax fit --format rig --model NAME|all``: the models fitted to the rig's steady
    loops (fitting.models.fit_rig_model); ``all`` leaves each recording out in turn."""
    from fitting import ge1964, models

    inputs = f"rig recording(s) {', '.join(str(p) for p in args.inputs)}"
    if args.model == "all" and len(loops) < 2:
        return fail("--model all with --format rig: give at least two recordings (each is left "
                    "out in turn and predicted from the others)")

    def save_table(path, table, extra):
        ge1964.save(path, table, inputs=inputs, degree=args.degree, extra=extra)

    return _compare_models(
        args, lambda name: models.fit_rig_model(name, loops, degree=args.degree),
        lambda name, fit: models.cross_validate_rig(name, loops, degree=args.degree, fit=fit),
        models.rig_experiments(loops).b_tip, inputs, save_table, "recording")


def _compare_models(args, fit_one, cross_one, b_tip, inputs, save_table, unit) -> int:
    """Fit each model of ``args.model`` (``fit_one(name)``), cross-validate them for ``all``
    (``cross_one(name, fit)``, leaving out each ``unit``: curve or recording), print the
    comparison and write each model's file (a GE table through ``save_table(path, table,
    note)``)."""
    from fitting import models, workflow

    from .. import rodmodel
    from ..curves import check_curves
    from ..modelfile import save_model_file

    names = list(models.MODEL_NAMES) if args.model == "all" else [args.model]
    out = Path(args.out)
    fits, cvs = [], []
    try:
        for name in names:
            t0 = time.perf_counter()
            fits.append(fit_one(name))
            took = f"fitted {name} in {time.perf_counter() - t0:.0f} s"
            if args.model == "all":
                t0 = time.perf_counter()
                cvs.append(cross_one(name, fits[-1]))
                took += f", left each {unit} out in turn in {time.perf_counter() - t0:.0f} s"
            else:
                cvs.append(None)
            print(f"hystjax: {took}", file=sys.stderr)
    except workflow.FitInputError as exc:
        return fail(f"{', '.join(args.inputs)}: {exc.spelled(_FLAGS.get)}")
    print(f"{'model':18s} {'fit RMS':>9s} {'fit max':>9s} {'held-out RMS / B_tip':>21s}  file")
    written = []
    for fit, cv in zip(fits, cvs, strict=True):
        path = out if len(names) == 1 else out.with_name(f"{out.stem}-{fit.name}{out.suffix}")
        note = (f"hystjax fit --model {fit.name} of {inputs}"
                + f"; traced error over every branch: RMS {fit.rms_g:.1f} G, max {fit.max_g:.1f} G"
                + ("" if cv is None else f"; leave-one-{unit}-out RMS {100 * cv.score:.2f} % of B_tip")
                + _mean_field_note(fit))
        if rodmodel.name_of(fit.model) == "ge1964":
            save_table(path, fit.model, note)
            for finding in check_curves(fit.model):
                print(f"hystjax: warning: {path}: {finding}", file=sys.stderr)
        else:
            save_model_file(path, fit.model, provenance=note)
        held = "" if cv is None else f"{100 * cv.score:20.2f}%"
        print(f"{fit.name:18s} {fit.rms_g:7.1f} G {fit.max_g:7.1f} G {held:>21s}  {path}")
        written.append((fit, cv, path))
    for fit, _, _ in written:
        if fit.mean_field:
            print(f"{fit.name}: mean field alpha {fit.mean_field:.4g} Oe/G, chosen from the cycles "
                  "(B = P(H + alpha B))")
    if args.model == "all":
        best = min(written, key=lambda w: w[1].score)
        print(f"best on the {unit}s left out of its fit: {best[0].name} "
              f"({100 * best[1].score:.2f} % of B_tip {b_tip:.0f} G, mean over "
              f"{len(best[1].held_out)} {unit}s): {best[2]}")
        for fit, cv, _ in written:
            print(f"  {fit.name}: " + ", ".join(f"{n} {100 * e:.2f} %" for n, e in cv.held_out))
    return 0


def _mean_field_note(fit) -> str:
    """The provenance of a Preisach fit's mean field (fitting.models.fit_model), or ""."""
    if not fit.mean_field:
        return ""
    return (f"; mean field alpha {fit.mean_field:.4g} Oe/G (B = P(H + alpha B)), chosen from the "
            "cycles: the file's D_M is the data's D_M less alpha")


def _output_problem(args) -> str | None:
    """What is wrong with ``--out`` (not a file in an existing folder) or ``--plot``, as a
    one-line message; None when nothing is."""
    out = Path(args.out)
    if not out.resolve().parent.is_dir() or out.is_dir():
        return f"--out {out}: not a file in an existing folder"
    if args.plot:
        return plot_problem("--plot", args.plot)
    return None


#: The flag of each setting of :func:`fitting.workflow.fit_loops`, for its error messages.
_FLAGS = {"degree": "--degree", "d_m": "--demag", "joint_steps": "--joint-steps",
          "stretch": "--stretch", "magnetization_curve": "--magnetization-curve"}


def _stretch_setting(text: str):
    """``--stretch``: none -> None, auto -> "auto", a number -> that flux factor; anything else
    is passed on as given, for :func:`fitting.workflow.check_settings` to refuse by name."""
    if text in ("none", "auto"):
        return None if text == "none" else "auto"
    try:
        return float(text)
    except ValueError:
        return text


def _fit_rig(args) -> int:
    """``hystjax fit --format rig``: rig recordings of the rod's major loop -> a Preisach model
    in the applied field -> generated reversal curves -> the GE table (fitting.rig)."""
    from fitting import ge1964, rig, workflow

    from ..curves import check_curves

    for flag, value, default in (("--demag", args.demag, None), ("--stretch", args.stretch, "none"),
                                 ("--joint", args.joint, False), ("--h-unit", args.h_unit, None),
                                 ("--b-unit", args.b_unit, None)):
        if value != default:
            return fail(f"{flag} does not apply to --format rig: a rig records the rod's apparent "
                        "loop in the applied field, in Oe and G")
    if args.rx_ohm is not None and not (math.isfinite(args.rx_ohm) and args.rx_ohm > 0):
        return fail(f"--rx-ohm {args.rx_ohm!r}: must be a positive resistance in ohm")
    try:
        workflow.check_settings(degree=args.degree)
    except workflow.FitInputError as exc:
        return fail(exc.spelled(_FLAGS.get))
    if problem := _output_problem(args):
        return fail(problem)
    out = Path(args.out)
    loops = []
    for path in args.inputs:
        rx = args.rx_ohm
        if rx is None:
            if Path(path).parent.name not in rig.USST_RX_OHM:
                return fail(f"{path}: the drive's series resistor is not known for folder "
                            f"{Path(path).parent.name!r}: give --rx-ohm")
            rx = rig.usst_rx_ohm(path)
        loops.append(rig.read_rig_csv(path, rx_ohm=rx))
    for loop in loops:
        print(f"{loop.source}: {loop.frequency_hz:.3g} Hz, {loop.n_cycles} cycles, amplitude "
              f"{loop.h_amplitude_oe:.4g} Oe, Hc {loop.coercivity_oe:.4g} Oe, Br {loop.remanence_g:.4g} G, "
              f"area {loop.area_g_oe:.4g} G Oe", file=sys.stderr)
    if args.model != "ge1964":
        return _fit_rig_models(args, loops)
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
    from fitting.workflow import in_table_field

    in_field = [Branch(br.name, br.kind, *in_table_field(br, d_m, stretch)) for br in branches]
    plot_fit(table, in_field, path=path,
             title="data (points) and the table's curves (lines)"
             + (", stretched like the table" if stretch is not None else ""))
