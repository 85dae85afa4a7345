"""``hystjax calibrate``: fit spacecraft parameters to an observed envelope (fitting.calibrate).

    hystjax calibrate OBS.csv --fit NAME[=INITIAL[,LOWER,UPPER]] [--fit ...] [--preset NAME]
                      [--dt S] [--sample S] [--curves FILE] [--rates X,Y,Z]
                      [--derivative auto|forward|reverse|secant] [--secant-step U]
                      [--adam-steps N] [--lbfgs-steps N] [--learning-rate LR] [--out DIR]

Writes DIR/calibration.json (fitted values, 1-sigma, correlations, predicted vs observed),
DIR/calibration-log.json (rewritten after every optimiser step) and DIR/predicted.csv, all
atomically; prints the report. Bad input: one line on stderr, exit status 2.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from ._common import fail
from ._field import add_field_arguments, apply_field_options
from ._orbit import add_orbit_arguments, apply_orbit_options
from ._torques import add_torque_arguments, apply_torque_options

HELP_FIT = ("parameter to fit, NAME[=INITIAL[,LOWER,UPPER]] (empty bound: none); NAME one of "
            "rod_moment_scale, flux_stretch, field_stretch, residual_moment_x|y|z_A_m2, "
            "inertia_xx|yy|zz|xy|xz|yz_kg_m2, inertia_xx|yy|zz_scale, epoch_offset_days (docs/calibration.md)")


def add_parser(sub):
    """Register the ``calibrate`` subcommand on an argparse subparsers object."""
    p = sub.add_parser(
        "calibrate",
        help="fit rod, magnet or inertia parameters to an observed envelope (optax + Gauss-Newton)",
        description="Fit chosen parameters of a preset so that the simulated per-interval envelope "
        "(max |omega| per axis, or max off-vertical angle) matches OBS.csv, with Adam then L-BFGS, "
        "and report the values with 1-sigma Gauss-Newton uncertainties.",
    )
    p.add_argument("observations", metavar="OBS.csv",
                   help="t_start [h],t_end [h],omega_x_max [deg/s],... or off_vertical_max [deg]")
    p.add_argument("--fit", action="append", required=True, metavar="NAME[=INITIAL[,LOWER,UPPER]]",
                   help=HELP_FIT)
    p.add_argument("--preset", default="quetzal1", help="preset name (default quetzal1)")
    p.add_argument("--dt", type=float, help="integration step, s (default: the preset's)")
    add_field_arguments(p)
    add_torque_arguments(p)
    add_orbit_arguments(p)
    p.add_argument("--sample", type=float, default=5.0, help="envelope sampling interval, s (default 5)")
    p.add_argument("--curves", metavar="FILE", help="the rods' model: a reference-curve table or "
                   "a hystjax-rod-model/1 file (JSON)")
    p.add_argument("--rates", metavar="X,Y,Z",
                   help="initial body rates relative to the orbital frame, deg/s (default: the preset's)")
    p.add_argument("--derivative", choices=["auto", "forward", "reverse", "secant"], default="auto",
                   help="derivatives: forward/reverse AD, or secant for tumbling long runs (default auto)")
    p.add_argument("--secant-step", type=float, default=0.05, help="secant step in free coordinates")
    p.add_argument("--adam-steps", type=int, default=30, help="Adam steps (default 30)")
    p.add_argument("--lbfgs-steps", type=int, default=20, help="L-BFGS iterations (default 20)")
    p.add_argument("--learning-rate", type=float, default=0.05, help="Adam learning rate (default 0.05)")
    p.add_argument("--scan", type=int, default=0, metavar="N",
                   help="first evaluate N starting points and start from the best (a guard against "
                        "local minima; one simulation each; default 0: none)")
    p.add_argument("--scan-starts", type=int, default=1, metavar="K",
                   help="run the optimisers from the K best scanned points and keep the lowest "
                        "(default 1)")
    p.add_argument("--scan-span", type=float, default=1.0,
                   help="half-width of the scanned box in free coordinates (log of a scale: 1 is a "
                        "factor e either way; default 1)")
    p.add_argument("--out", default="calibration", metavar="DIR",
                   help="output folder (default ./calibration; simulate writes ./out)")
    return p


def _parse_fit(text: str):
    name, _, rest = text.partition("=")
    name = name.strip()
    if not rest:
        return name, None, None, None
    parts = rest.split(",")
    if len(parts) not in (1, 3):
        raise ValueError(f"--fit {text!r}: expected NAME, NAME=INITIAL or NAME=INITIAL,LOWER,UPPER")

    def num(s, what):
        s = s.strip()
        if s == "":
            return None
        try:
            v = float(s)
        except ValueError:
            raise ValueError(f"--fit {text!r}: {what} {s!r} is not a number") from None
        if not math.isfinite(v):
            raise ValueError(f"--fit {text!r}: {what} must be finite")
        return v

    initial = num(parts[0], "initial value")
    lower = num(parts[1], "lower bound") if len(parts) == 3 else None
    upper = num(parts[2], "upper bound") if len(parts) == 3 else None
    return name, initial, lower, upper


def run(args) -> int:
    """The ``calibrate`` command; returns the exit status."""
    import dataclasses
    import json

    from fitting import calibrate as cal

    from .. import overrides, presets
    from ..modelfile import read_model_file
    from ..textfiles import write_text_atomic

    if args.preset not in presets.PRESETS:
        return fail(f"--preset {args.preset!r}: unknown; choose one of {', '.join(presets.PRESETS)}")
    for name in ("dt", "sample", "secant_step", "learning_rate", "scan_span"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            return fail(f"--{name.replace('_', '-')} {value!r}: must be a positive number")
    for name in ("adam_steps", "lbfgs_steps", "scan"):
        if getattr(args, name) < 0:
            return fail(f"--{name.replace('_', '-')} {getattr(args, name)}: must not be negative")
    if args.scan_starts < 1:
        return fail(f"--scan-starts {args.scan_starts}: must be at least 1")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        return fail(f"--out {out}: exists and is not a folder")
    try:
        fits = [_parse_fit(f) for f in args.fit]
    except ValueError as exc:
        return fail(str(exc))
    rates = None
    if args.rates is not None:
        try:
            rates = [float(x) for x in args.rates.split(",")]
        except ValueError:
            return fail(f"--rates {args.rates!r}: expected three numbers X,Y,Z in deg/s")
        if len(rates) != 3 or not all(math.isfinite(x) for x in rates):
            return fail(f"--rates {args.rates!r}: expected three finite numbers X,Y,Z in deg/s")
    try:
        observations = cal.read_observations(args.observations)
    except cal.ObservationFileError as exc:
        return fail(str(exc))
    preset = presets.get(args.preset)
    message = (apply_field_options(args, preset["run"]) or apply_torque_options(args, preset)
               or apply_orbit_options(args, preset))
    if message:
        return fail(message)
    if args.dt is not None:
        preset["run"]["dt_s"] = args.dt
    if rates is not None:
        preset["initial"]["rates_orbital_deg_s"] = rates
    curves = None
    if args.curves:
        curves = read_model_file(args.curves).model
        preset["spacecraft"]["curves"] = str(args.curves)
    params, config, initial, _ = presets.build(preset, rod_model=curves)
    try:
        specs = []
        for name, x0, lo, hi in fits:
            if overrides.ALIASES.get(name, name) not in cal.PARAMETERS:
                raise ValueError(f"--fit {name!r}: unknown parameter; choose one of {', '.join(cal.PARAMETERS)}")
            specs.append(cal.parameter(params, name, initial=x0, lower=lo, upper=hi))
        cal.make_setup(config, observations, sample_s=args.sample)  # checks dt against the interval
    except ValueError as exc:
        return fail(str(exc))
    out.mkdir(parents=True, exist_ok=True)

    def show(stage, step, cost, values):
        vals = ", ".join(f"{k} {v:.6g}" for k, v in values.items())
        print(f"hystjax: {stage} {step}: cost {cost:.6g}; {vals}", file=sys.stderr, flush=True)

    try:
        result = cal.calibrate(params, config, initial, observations, specs,
                               adam_steps=args.adam_steps, learning_rate=args.learning_rate,
                               lbfgs_steps=args.lbfgs_steps, derivative=args.derivative,
                               secant_step=args.secant_step, sample_s=args.sample,
                               log_path=out / "calibration-log.json", progress=show,
                               scan=args.scan, scan_span=args.scan_span,
                               scan_starts=args.scan_starts)
    except ValueError as exc:
        return fail(str(exc))
    summary = {"preset": args.preset, "observations": str(args.observations),
               "config": {k: getattr(config, k) for k in config.__dataclass_fields__},
               **result.to_dict()}
    write_text_atomic(out / "calibration.json", json.dumps(summary, indent=1) + "\n")
    pred = dataclasses.replace(observations, values=result.predicted, sigma=None,
                               source="predicted")
    cal.write_observations(out / "predicted.csv", pred,
                           comment=f"simulated envelope at the fitted values ({', '.join(result.names)})")
    print(result.report())
    print(f"hystjax: wrote {out}/calibration.json, calibration-log.json, predicted.csv", file=sys.stderr)
    return 0
