"""``hystjax simulate``: a preset simulated, written as trajectory.csv and summary.json, and
plotted.

    hystjax simulate [--preset NAME] [--orbits N] [--dt S] [--field dipole|axial-dipole|igrf]
                     [--field-degree N] [--gauss-file FILE] [--dipole-gauss G10,G11,H11]
                     [--no-earth-rotation] [--[no-]solar-pressure] [--[no-]aero]
                     [--solar-flux F107]
                     [--rod-update report|stage]
                     [--tle FILE | --omm FILE] [--curves FILE] [--out DIR]
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from ._common import fail
from ._field import add_field_arguments, apply_field_options, field_label
from ._orbit import add_orbit_arguments, apply_orbit_options, orbit_label
from ._torques import add_torque_arguments, apply_torque_options, torque_label


def add_parser(sub):
    """Register the ``simulate`` subcommand on an argparse subparsers object."""
    m = sub.add_parser(
        "simulate",
        help="simulate a satellite damped by hysteresis rods and plot it",
        description="Simulate a preset (default nwl) and write trajectory.csv, summary.json and "
        "PNG plots to the output folder.",
    )
    m.add_argument("--preset", default="nwl", help="preset name: nwl, quetzal1 or low3u (default nwl)")
    m.add_argument("--orbits", type=float, help="length of the run, orbits (default: the preset's)")
    m.add_argument("--dt", type=float, help="integration step, s (default: the preset's)")
    add_field_arguments(m)
    add_torque_arguments(m)
    m.add_argument("--rod-update", choices=["stage", "report"],
                   help="rod coupling inside a step: B at every RK4 stage (the presets' default) "
                   "or the 1964 scheme (first order, biased; to reproduce the report)")
    m.add_argument("--steps-per-save", type=int, help="accepted steps between saved rows")
    add_orbit_arguments(m)
    m.add_argument("--curves", metavar="FILE", help="the rods' model: a reference-curve table or "
                   "a hystjax-rod-model/1 file (JSON)")
    m.add_argument("--out", default="out", metavar="DIR", help="output folder (default ./out)")
    m.add_argument("--no-progress", action="store_true", help="no progress bar")
    m.add_argument("--force", action="store_true",
                   help="run even beyond the size limits (50 M steps, 2 GB of trajectory.csv)")
    return m


#: The files ``hystjax simulate`` writes; a new run removes the previous run's before it starts.
SIMULATE_OUTPUTS = ("trajectory.csv", "trajectory.csv.partial", "summary.json", "angles.png",
                    "rates.png", "ram.png", "torques.png", "envelope.png", "rods_bh.png")
#: ``hystjax simulate`` refuses a run beyond these without ``--force``: steps, and bytes of CSV.
MAX_STEPS = 50_000_000
MAX_CSV_BYTES = 2 * 10**9
#: Rough single-trajectory speed for the up-front time estimate, steps/s (2 CPU cores).
ESTIMATE_STEPS_PER_S = 20_000.0
#: The fewest RK4 steps per orbit ``hystjax simulate`` accepts.
MIN_STEPS_PER_ORBIT = 20


def run(args) -> int:
    """Run ``hystjax simulate``; returns the exit status."""
    import shutil
    import signal
    import time
    import warnings

    from .. import __version__, presets, run
    from ..modelfile import read_model_file
    from ..plots import plot_attitude, plot_envelope, plot_ram, plot_rates, plot_rods, plot_torques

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
    message = (apply_field_options(args, run_cfg) or apply_torque_options(args, preset)
               or apply_orbit_options(args, preset))
    if message:
        return fail(message)
    curves_doc = None
    if args.curves:
        curves_doc = read_model_file(args.curves)
        preset["spacecraft"]["curves"] = str(args.curves)
    params, config, initial, run_cfg = presets.build(
        preset, rod_model=None if curves_doc is None else curves_doc.model)
    period = float(params.orbit.period)
    if period / config.dt < MIN_STEPS_PER_ORBIT:
        flag = "--dt" if args.dt is not None else f"the preset's dt_s {config.dt:g}"
        return fail(f"{flag} {config.dt:g}: gives {period / config.dt:.3g} steps per orbit of "
                    f"{period:.0f} s; RK4 needs at least {MIN_STEPS_PER_ORBIT} (dt <= "
                    f"{period / MIN_STEPS_PER_ORBIT:.0f} s)")
    num_steps = run.steps_for(run_cfg["orbits"], period, config.dt)
    rows = math.ceil(num_steps / config.steps_per_save) + 1
    columns = run.column_count(params, config, **initial)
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
    try:
        metric = presets.metric(preset)
        ram_axis = presets.ram_axis(preset) if metric == "ram" else None
    except ValueError as exc:
        return fail(f"preset {preset['name']}: {exc}")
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
        state0 = run.start(params, config, **initial)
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
    judged = run.envelopes(obs, metric, whole, ram_axis_body=ram_axis,
                           earth_rotation=config.earth_rotation)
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
        "torque_rms_N_m": run.torque_rms(obs),
        "columns": {name: {"unit": unit, "description": desc}
                    for name, (unit, desc) in run.OUTPUT_UNITS.items()},
    }
    run.write_summary(out / "summary.json", summary)
    title = (f"{preset['name']}{orbit_label(preset)}: {field_label(config)}{torque_label(config)}, "
             f"dt {config.dt:g} s, "
             f"{config.rod_update} rod update")
    plot_rods(obs, params.spacecraft.rod_model, out / "rods_bh.png", title=title)
    if metric == "off_vertical":
        envelope = judged["off_vertical_max_deg_per_orbit"]
        plot_attitude(obs, out / "angles.png", title=title, period_s=period, envelope=envelope)
        plot_envelope(envelope, out / "envelope.png", title=title,
                      ylabel="max boom off-vertical angle in the orbit [deg]")
        plots = ["angles.png", "envelope.png"]
    elif metric == "ram":
        envelope = judged["ram_angle_max_deg_per_orbit"]
        axis_name = run.axis_name(ram_axis)
        plot_ram(obs, run.ram_angle_deg(obs, ram_axis, earth_rotation=config.earth_rotation),
                 out / "ram.png", title=title, period_s=period, axis_name=axis_name,
                 envelope=envelope)
        plot_envelope(envelope, out / "envelope.png", title=title,
                      ylabel=f"max angle between {axis_name}\nand the air stream in the orbit [deg]")
        plots = ["ram.png", "envelope.png"]
    else:
        envelope = judged["body_rate_max_deg_s_per_orbit"]
        plot_rates(obs, out / "rates.png", title=title, period_s=period)
        plot_envelope(envelope, out / "envelope.png", title=title, labels=["|omega_x|", "|omega_y|",
                      "|omega_z|"], ylabel="max body rate in the orbit [deg/s]")
        plots = ["rates.png", "envelope.png"]
    if config.solar_pressure or config.aerodynamic:
        plot_torques(obs, out / "torques.png", title=title, period_s=period)
        plots.append("torques.png")
    print(f"hystjax: {num_steps} steps ({summary['simulated_orbits']:.2f} orbits) in {wall:.1f} s; "
          f"wrote {out}/trajectory.csv, summary.json, {', '.join(plots + ['rods_bh.png'])}", file=sys.stderr)
    print(f"hystjax: {run.headline(obs, metric, judged)}", file=sys.stderr)
    if config.solar_pressure or config.aerodynamic:
        rms = summary["torque_rms_N_m"]
        print("hystjax: torque rms (N m): " + ", ".join(
            f"{source.replace('_', ' ')} {value:.2g}" for source, value in rms.items()),
            file=sys.stderr)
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
