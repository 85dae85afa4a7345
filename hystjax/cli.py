"""The ``hystjax`` command line.

    hystjax simulate [--preset NAME] [--orbits N] [--dt S] [--field dipole|igrf]
                     [--rod-update report|stage] [--curves FILE] [--out DIR]
    hystjax trace CURVES.json FIELD.csv [-o OUT.csv] [--initial-direction up|down]
                  [--capacity N] [--plot PLOT.png]
    hystjax fit INPUT... --out CURVES.json [--format long|wpd|rig] [--h-unit U] [--b-unit U]
                [--demag D_M] [--stretch none|auto|F] [--joint] [--plot FIT.png]
    hystjax check CURVES.json

Bad input gives a one-line ``hystjax: error: ...`` message on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from ._cli_common import fail


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other input error
        self.exit(2, f"hystjax: error: {message}\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hystjax",
        description="Magnetic hysteresis rod tracing (GE HYSTOR, 1964) in JAX.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser(
        "trace",
        help="trace a rod's flux density for a field history",
        description="Trace B for the field history in FIELD.csv (column H, in the curves' H "
        "unit, one row per accepted step) and write H,B,depth (B in the curves' B unit).",
    )
    p.add_argument("curves", metavar="CURVES.json", help="reference-curve table")
    p.add_argument("field", metavar="FIELD.csv", help="CSV with a column H")
    p.add_argument("-o", "--output", metavar="OUT.csv", help="output CSV (default: stdout)")
    p.add_argument(
        "--initial-direction",
        choices=["up", "down"],
        help="branch of the major loop at the first row (default: from the first change in H)",
    )
    p.add_argument(
        "--capacity", type=int, default=None, help="reversal stack capacity per rod (default 128)"
    )
    p.add_argument("--plot", metavar="PLOT.png", help="also write a B-H plot")

    m = sub.add_parser(
        "simulate",
        help="simulate a satellite damped by hysteresis rods and plot it",
        description="Simulate a preset (default nwl) and write trajectory.csv, summary.json and "
        "PNG plots to the output folder.",
    )
    m.add_argument("--preset", default="nwl", help="preset name: nwl or quetzal1 (default nwl)")
    m.add_argument("--orbits", type=float, help="length of the run, orbits (default: the preset's)")
    m.add_argument("--dt", type=float, help="integration step, s (default: the preset's)")
    m.add_argument("--field", choices=["dipole", "igrf"], help="geomagnetic field model")
    m.add_argument("--rod-update", choices=["stage", "report"],
                   help="rod coupling inside a step: B at every RK4 stage (the presets' default) "
                   "or the 1964 scheme (first order, biased; to reproduce the report)")
    m.add_argument("--steps-per-save", type=int, help="accepted steps between saved rows")
    m.add_argument("--curves", metavar="FILE", help="reference-curve table for the rods (JSON)")
    m.add_argument("--out", default="out", metavar="DIR", help="output folder (default ./out)")
    m.add_argument("--no-progress", action="store_true", help="no progress bar")
    m.add_argument("--force", action="store_true",
                   help="run even beyond the size limits (50 M steps, 2 GB of trajectory.csv)")

    from .cli_fit import add_parser as add_fit_parser

    add_fit_parser(sub)

    c = sub.add_parser(
        "check",
        help="validate a reference-curve table and report unphysical branches",
        description="Validate CURVES.json and report branches that are not monotonic, curves "
        "out of order, and a curve 1 that misses the tip.",
    )
    c.add_argument("curves", metavar="CURVES.json")

    from .cli_sweep import add_parser as add_sweep_parser

    add_sweep_parser(sub)

    from .cli_calibrate import add_parser as add_calibrate_parser

    add_calibrate_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 failed run, 2 bad input)."""
    try:
        args = _build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse has printed its one-line error (or --help)
        return exc.code if isinstance(exc.code, int) else 2
    from .xla_cpu import prefer_sequential_schedule

    prefer_sequential_schedule()  # before JAX's first computation (see hystjax.xla_cpu)
    import jax

    jax.config.update("jax_enable_x64", True)
    _enable_compilation_cache(jax)

    from fitting.readers import LoopFileError

    from .curves import CurvesFileError
    from .fieldio import FieldFileError

    try:
        if args.command == "trace":
            return _trace(args)
        if args.command == "check":
            return _check(args)
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "fit":
            from .cli_fit import run as run_fit

            return run_fit(args)
        if args.command == "sweep":
            from .cli_sweep import run as run_sweep

            return run_sweep(args)
        if args.command == "calibrate":
            from .cli_calibrate import run as run_calibrate

            return run_calibrate(args)
    except (CurvesFileError, FieldFileError, LoopFileError) as exc:
        return fail(str(exc))
    except OSError as exc:
        return fail(f"{exc.filename or ''}: {exc.strerror or exc}")
    except KeyboardInterrupt:
        return 130
    raise AssertionError(args.command)


def _enable_compilation_cache(jax) -> None:
    """Keep compiled programs between runs (XDG cache folder), so a second ``hystjax simulate``
    skips most of its compile time. HYSTJAX_NO_CACHE=1 turns this off."""
    if os.environ.get("HYSTJAX_NO_CACHE"):
        return
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    try:
        path = os.path.join(base, "hystjax", "jax")
        os.makedirs(path, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    except OSError:
        pass  # a read-only home: run without the cache


def _trace(args) -> int:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from . import units
    from .curves import read_curves_file
    from .fieldio import columns_csv_text, read_field_csv, write_columns_csv
    from .hysteresis import DEFAULT_CAPACITY
    from .trace import health_messages, trace

    capacity = DEFAULT_CAPACITY if args.capacity is None else args.capacity
    if capacity < 4:
        return fail(f"--capacity must be at least 4, got {capacity}")
    for path, what in ((args.output, "-o"), (args.plot, "--plot")):
        if not path:
            continue
        if not Path(path).resolve().parent.is_dir():
            return fail(f"{what} {path}: folder does not exist")
        if Path(path).is_dir():
            return fail(f"{what} {path}: is a folder, expected a file name")
    if args.plot:
        formats = _plot_formats()
        suffix = Path(args.plot).suffix.lower().lstrip(".")
        if suffix not in formats:
            return fail(f"--plot {args.plot}: unknown image type {suffix!r}; use one of "
                        + ", ".join(sorted(formats)))
    doc = read_curves_file(args.curves)
    fields = read_field_csv(args.field, "H", min_rows=2)
    fields_oe = units.h_to_oe(fields, doc.h_unit)
    increment = {"up": 1.0, "down": -1.0, None: None}[args.initial_direction]
    run = jax.jit(trace, static_argnames="capacity")
    result = run(doc.curves, jnp.asarray(fields_oe), initial_increment=increment, capacity=capacity)
    b = units.b_from_g(np.asarray(result.b), doc.b_unit)
    depth = np.asarray(result.depth)
    if not np.all(np.isfinite(b)):
        print(f"hystjax: error: {args.curves}: traced B is not finite; check the table with "
              f"'hystjax check {args.curves}'", file=sys.stderr)
        return 1
    columns = {"H": fields, "B": b, "depth": depth}
    from . import __version__

    provenance = {"written_by": f"hystjax {__version__} trace", "curves": args.curves,
                  "curves_provenance": doc.provenance, "field": args.field,
                  "units": f"H in {doc.h_unit}, B in {doc.b_unit}"}
    if args.output:
        write_columns_csv(args.output, columns, provenance)
    else:
        sys.stdout.write(columns_csv_text(columns, provenance))
    if args.plot:
        _plot_trace(args.plot, fields, b, depth, doc.h_unit, doc.b_unit, args.curves)
    for message in health_messages(result.final, name=str(args.field)):
        print(f"hystjax: warning: {message}", file=sys.stderr)
    return 0


def _plot_formats() -> set[str]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    return set(FigureCanvasAgg.get_supported_filetypes())


def _plot_trace(path, h, b, depth, h_unit, b_unit, title):
    from .plots import new_figure, save_figure

    fig, (ax_loop, ax_time) = new_figure(1, 2, figsize=(11, 4.5))
    ax_loop.plot(h, b, lw=1.0)
    ax_loop.set_xlabel(f"H [{h_unit}]")
    ax_loop.set_ylabel(f"B [{b_unit}]")
    ax_loop.set_title(f"traced B-H ({Path(title).name})")
    ax_loop.grid(alpha=0.3)
    steps = range(len(h))
    ax_time.plot(steps, b, lw=1.0, label=f"B [{b_unit}]")
    ax_time.set_xlabel("accepted step")
    ax_time.set_ylabel(f"B [{b_unit}]")
    ax_time.grid(alpha=0.3)
    twin = ax_time.twinx()
    twin.step(steps, depth, where="post", color="tab:red", lw=0.8, label="stack depth J")
    twin.set_ylabel("stack depth J", color="tab:red")
    ax_time.set_title("flux density and reversal-stack depth")
    save_figure(fig, path)


#: The files ``hystjax simulate`` writes; a new run removes the previous run's before it starts.
SIMULATE_OUTPUTS = ("trajectory.csv", "trajectory.csv.partial", "summary.json", "angles.png",
                    "rates.png", "envelope.png", "rods_bh.png")
#: ``hystjax simulate`` refuses a run beyond these without ``--force``: steps, and bytes of CSV.
MAX_STEPS = 50_000_000
MAX_CSV_BYTES = 2 * 10**9
#: Rough single-trajectory speed for the up-front time estimate, steps/s (2 CPU cores).
ESTIMATE_STEPS_PER_S = 20_000.0
#: The fewest RK4 steps per orbit ``hystjax simulate`` accepts.
MIN_STEPS_PER_ORBIT = 20


def _simulate(args) -> int:
    import shutil
    import signal
    import time
    import warnings

    import jax

    from . import __version__, presets, run
    from .curves import read_curves_file
    from .plots import plot_attitude, plot_envelope, plot_rates, plot_rods
    from .simulator import initial_state

    if args.preset not in presets.PRESETS:
        return fail(f"--preset {args.preset!r}: unknown; choose one of {', '.join(presets.PRESETS)}")
    for name in ("orbits", "dt"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            return fail(f"--{name} {value!r}: must be a positive number")
    if args.steps_per_save is not None and args.steps_per_save < 1:
        return fail(f"--steps-per-save {args.steps_per_save}: must be at least 1")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        return fail(f"--out {out}: exists and is not a folder")
    preset = presets.get(args.preset)
    run_cfg = preset["run"]
    for key, value in (("orbits", args.orbits), ("dt_s", args.dt), ("field", args.field),
                       ("rod_update", args.rod_update), ("steps_per_save", args.steps_per_save)):
        if value is not None:
            run_cfg[key] = value
    curves_doc = None
    if args.curves:
        curves_doc = read_curves_file(args.curves)
        preset["spacecraft"]["curves"] = str(args.curves)
    params, config, initial, run_cfg = presets.build(
        preset, curves=None if curves_doc is None else curves_doc.curves)
    period = float(params.orbit.period)
    if period / config.dt < MIN_STEPS_PER_ORBIT:
        flag = "--dt" if args.dt is not None else f"the preset's dt_s {config.dt:g}"
        return fail(f"{flag} {config.dt:g}: gives {period / config.dt:.3g} steps per orbit of "
                    f"{period:.0f} s; RK4 needs at least {MIN_STEPS_PER_ORBIT} (dt <= "
                    f"{period / MIN_STEPS_PER_ORBIT:.0f} s)")
    num_steps = run.steps_for(run_cfg["orbits"], period, config.dt)
    rows = math.ceil(num_steps / config.steps_per_save) + 1
    columns = run.column_count(params, config)
    csv_bytes = rows * (16 * columns + 1)
    eta_s = num_steps / ESTIMATE_STEPS_PER_S
    plan = (f"{run_cfg['orbits']:g} orbits = {num_steps} steps of {config.dt:g} s, "
            f"{rows} rows of trajectory.csv (about {_size(csv_bytes)}), about {_duration(eta_s)} "
            f"at {ESTIMATE_STEPS_PER_S / 1e3:.0f} k steps/s")
    if not args.force and (num_steps > MAX_STEPS or csv_bytes > MAX_CSV_BYTES):
        return fail(f"--orbits {run_cfg['orbits']:g}: {plan}; beyond the limits of "
                    f"{MAX_STEPS:.0e} steps and {_size(MAX_CSV_BYTES)}: shorten the run, raise "
                    "--steps-per-save, or add --force")
    out.mkdir(parents=True, exist_ok=True)
    free = shutil.disk_usage(out).free
    if csv_bytes > free:
        return fail(f"--out {out}: {plan}, but only {_size(free)} are free there")
    old = [name for name in SIMULATE_OUTPUTS if (out / name).exists()]
    for name in old:
        (out / name).unlink()
    if old:
        print(f"hystjax: removed the previous run's {', '.join(old)} from {out}/", file=sys.stderr)
    if eta_s > 60:
        print(f"hystjax: {plan}", file=sys.stderr)

    curves_name = preset["spacecraft"]["curves"]
    curves_file = curves_doc or presets.embedded_curves_file(curves_name)
    metric = presets.metric(preset)
    provenance = {
        "written_by": f"hystjax {__version__} simulate",
        "preset": preset["name"],
        "curves": curves_name,
        "curves_provenance": curves_file.provenance,
    }

    got_sigterm = []

    def on_sigterm(signum, frame):
        got_sigterm.append(signum)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        t0 = time.perf_counter()
        state0 = jax.jit(initial_state, static_argnums=1)(params, config, **initial)
        final, obs = run.run(params, config, state0, num_steps, progress=not args.no_progress,
                             csv_path=out / "trajectory.csv", comments=provenance)
    except run.RunInterrupted as stop:
        kept = ("nothing was kept" if stop.partial_path is None else
                f"the {stop.rows_written} finished rows are in {stop.partial_path}")
        print(f"hystjax: interrupted after {stop.steps_done} of {num_steps} steps "
              f"({stop.steps_done * config.dt / period:.2f} of {num_steps * config.dt / period:.2f} "
              f"orbits); {kept}; no summary or plots were written", file=sys.stderr)
        return 143 if got_sigterm else 130
    except KeyboardInterrupt:
        print("hystjax: interrupted before the first chunk finished; nothing was written",
              file=sys.stderr)
        return 143 if got_sigterm else 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    wall = time.perf_counter() - t0
    health = run.health(final)
    whole = run.whole_orbits(obs["orbit"], config.dt, period)
    judged = run.envelopes(obs, metric, whole)
    summary = {
        "preset": preset,
        "config": {k: getattr(config, k) for k in config.__dataclass_fields__},
        "curves_provenance": curves_file.provenance,
        "written_by": provenance["written_by"],
        "steps": num_steps,
        "simulated_s": float(obs["t"][-1]),
        "simulated_orbits": float(obs["orbit"][-1]),
        "whole_orbits": whole,
        "orbit_period_s": period,
        "wall_time_s": wall,
        "health": health,
        "judged_by": metric,
        **judged,
        "columns": {name: {"unit": unit, "description": desc}
                    for name, (unit, desc) in run.OUTPUT_UNITS.items()},
    }
    run.write_summary(out / "summary.json", summary)
    title = (f"{preset['name']}: {config.field} field, dt {config.dt:g} s, {config.rod_update} "
             "rod update")
    plot_rods(obs, params.spacecraft.curves, out / "rods_bh.png", title=title)
    if metric == "off_vertical":
        envelope = judged["off_vertical_max_deg_per_orbit"]
        plot_attitude(obs, out / "angles.png", title=title, period_s=period, envelope=envelope)
        plot_envelope(envelope, out / "envelope.png", title=title,
                      ylabel="max boom off-vertical angle in the orbit [deg]")
        plots = "angles.png, envelope.png, rods_bh.png"
    else:
        envelope = judged["body_rate_max_deg_s_per_orbit"]
        plot_rates(obs, out / "rates.png", title=title, period_s=period)
        plot_envelope(envelope, out / "envelope.png", title=title, labels=["|omega_x|", "|omega_y|",
                      "|omega_z|"], ylabel="max body rate in the orbit [deg/s]")
        plots = "rates.png, envelope.png, rods_bh.png"
    print(f"hystjax: {num_steps} steps ({summary['simulated_orbits']:.2f} orbits) in {wall:.1f} s; "
          f"wrote {out}/trajectory.csv, summary.json, {plots}", file=sys.stderr)
    print(f"hystjax: {run.headline(obs, metric, judged)}", file=sys.stderr)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            run.raise_health(health)
        except FloatingPointError as exc:
            print(f"hystjax: error: {exc}", file=sys.stderr)
            return 1
    for w in caught:
        print(f"hystjax: warning: {w.message}", file=sys.stderr)
    return 0


def _size(n_bytes: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes:.0f} B"


def _duration(seconds: float) -> str:
    for unit, scale in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds:.2g} s"


def _check(args) -> int:
    from .curves import check_curves, read_curves_file

    doc = read_curves_file(args.curves)
    findings = check_curves(doc.curves)
    k, n = doc.curves.coefficients.shape
    print(f"{args.curves}: {k} curves of degree {n - 1}, tip {float(doc.curves.h_tip):.6g} Oe, "
          f"{float(doc.curves.b_tip):.6g} G")
    for line in findings:
        print(f"{args.curves}: {line}")
    if not findings:
        print(f"{args.curves}: every branch is monotonic and ordered over its usable range, and "
              "the major loop does not cross itself")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
