"""``hystjax sweep``: a Monte-Carlo sweep of releases from the command line (see
:mod:`hystjax.sweep` for what is drawn, computed and written).

    hystjax sweep --preset NAME --n N --orbits X [--seed S] [--vary FIELD=DIST ...] [--out DIR]
                  [--resume] [--chunk C] [--no-progress] [--dt S] [--steps-per-save K]
                  [--capacity N] [--threshold-deg X] [--rate-threshold-deg-s Y]
                  [--metric off_vertical|rate] [--curves FILE] [--cpu-devices N]
                  [--distributed] [--coordinator HOST:PORT --num-processes P --process-id I]

Bad input gives a one-line ``hystjax: error: ...`` and exit status 2; an interrupted sweep exits
with 130 and keeps every finished chunk for ``--resume``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from ._common import fail
from ._field import add_field_arguments, apply_field_options
from ._orbit import add_orbit_arguments, apply_orbit_options
from ._torques import add_torque_arguments, apply_torque_options

DEFAULT_CHUNK = 64
DEFAULT_OUT = "sweep"

#: The flag of each :class:`hystjax.sweep.SweepSpec` field that has one.
_FLAGS = {
    "preset": "--preset",
    "n": "--n",
    "orbits": "--orbits",
    "seed": "--seed",
    "vary": "--vary",
    "chunk": "--chunk",
    "dt_s": "--dt",
    "steps_per_save": "--steps-per-save",
    "capacity": "--capacity",
    "angle_threshold_deg": "--threshold-deg",
    "rate_threshold_deg_s": "--rate-threshold-deg-s",
    "metric": "--metric",
}

#: :func:`hystjax.sweep.run_sweep`'s words for its arguments (a message's beginning, then its
#: advice), and the flags that stand for them.
_ARGUMENT_PREFIXES = (("out=", "--out "), ("resume=True:", "--resume:"))
_ARGUMENT_ADVICE = (("pass resume=True", "use --resume"), ("another out folder", "another --out"))


def add_parser(sub) -> None:
    """Register the ``sweep`` subcommand on the ``add_subparsers`` object of the main parser."""
    p = sub.add_parser(
        "sweep",
        help="Monte-Carlo sweep of releases (attitude, rates, parameters) across all devices",
        description="Simulate N members of a preset released from attitudes, rates and parameters "
        "drawn from --seed, in chunks sharded across all devices, and write one file per chunk, "
        "then results.npz, members.csv, summary.json and plots to --out.",
        epilog="DIST: a number, const(x), uniform(a,b), normal(mu,sigma), lognormal(mu,sigma) or "
        "loguniform(a,b), in the field's unit; attitude=so3 (default), vertical(SPREAD_DEG) or "
        "rpy. "
        "FIELDS: attitude, roll_deg, pitch_deg, yaw_deg, rates_deg_s, rate_x_deg_s, rate_y_deg_s, "
        "rate_z_deg_s, inertia_xx_scale, inertia_yy_scale, inertia_zz_scale, rod_moment_scale, "
        "flux_stretch, field_stretch, residual_moment_x_A_m2, residual_moment_y_A_m2, "
        "residual_moment_z_A_m2, epoch_offset_days.",
    )
    p.add_argument("--preset", required=True, help="preset name: nwl, quetzal1 or low3u")
    add_field_arguments(p)
    add_torque_arguments(p)
    add_orbit_arguments(p)
    p.add_argument("--curves", metavar="FILE", help="the rods' model for every member: a "
                   "reference-curve table or a hystjax-rod-model/1 file (JSON); default the "
                   "preset's table")
    p.add_argument("--n", type=int, required=True, help="number of members")
    p.add_argument(
        "--orbits",
        type=float,
        required=True,
        help="length of each member's run, orbits (at least 1; a partial last orbit counts for "
        "the settling times, not for the per-orbit envelopes)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    p.add_argument(
        "--vary",
        action="extend",
        nargs="+",
        default=[],
        metavar="FIELD=DIST",
        help="distribution of one field (repeatable), e.g. 'rates_deg_s=normal(0,0.05)'",
    )
    p.add_argument(
        "--out", default=DEFAULT_OUT, metavar="DIR", help=f"output folder (default ./{DEFAULT_OUT})"
    )
    p.add_argument("--resume", action="store_true", help="continue the interrupted sweep in --out")
    p.add_argument(
        "--chunk",
        type=int,
        default=None,
        help=f"members per chunk and per file (default {DEFAULT_CHUNK}; on --resume the "
        "manifest's); larger on a GPU",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--dt",
        type=float,
        help="integration step, s (default the preset's; rounded "
        "down to a whole number of blocks per orbit)",
    )
    p.add_argument("--steps-per-save", type=int, help="steps between samples of angle and rate")
    p.add_argument(
        "--capacity", type=int, default=None, help="reversal-stack capacity per rod (default 128)"
    )
    p.add_argument(
        "--threshold-deg",
        type=float,
        default=None,
        help="off-vertical threshold of settling and inversion, deg (default 15)",
    )
    p.add_argument(
        "--rate-threshold-deg-s",
        type=float,
        default=1.0,
        help="body-rate threshold of the rate settling time, deg/s (default 1)",
    )
    p.add_argument(
        "--metric",
        choices=["off_vertical", "rate"],
        help="headline metric (default: rate for a magnet-stabilised preset)",
    )
    p.add_argument(
        "--cpu-devices",
        type=int,
        default=None,
        metavar="N",
        help="split the CPU into N jax devices (default: one per core, since one CPU "
        "device runs on one core; results agree to rounding whatever N)",
    )
    p.add_argument(
        "--distributed",
        action="store_true",
        help="several hosts: call jax.distributed.initialize() first (it finds SLURM, "
        "Open MPI, Cloud TPU set-ups itself; else give the three options below)",
    )
    p.add_argument(
        "--coordinator",
        metavar="HOST:PORT",
        help="address of process 0's coordinator (implies --distributed)",
    )
    p.add_argument(
        "--num-processes", type=int, metavar="P", help="number of processes (implies --distributed)"
    )
    p.add_argument(
        "--process-id",
        type=int,
        metavar="I",
        help="this process's id, 0..P-1 (implies --distributed)",
    )


def run(args) -> int:
    """The ``sweep`` command; returns the exit status."""

    import jax

    if args.cpu_devices is not None and args.cpu_devices < 1:
        return fail(f"--cpu-devices {args.cpu_devices}: must be at least 1")
    _split_cpu(jax, args.cpu_devices)
    explicit = (args.coordinator, args.num_processes, args.process_id)
    if args.distributed or any(x is not None for x in explicit):
        try:
            jax.distributed.initialize(
                coordinator_address=args.coordinator,
                num_processes=args.num_processes,
                process_id=args.process_id,
            )
        except (RuntimeError, ValueError) as exc:
            return fail(
                f"--distributed: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
            )

    from .. import presets, sweep
    from ..hysteresis import DEFAULT_CAPACITY

    if args.preset not in presets.PRESETS:
        return fail(
            f"--preset {args.preset!r}: unknown; choose one of {', '.join(presets.PRESETS)}"
        )
    preset = presets.get(args.preset)
    message = (apply_field_options(args, preset["run"]) or apply_torque_options(args, preset)
               or apply_orbit_options(args, preset))
    if message:
        return fail(message)
    out = Path(args.out)
    chunk = args.chunk
    if chunk is None:
        chunk = DEFAULT_CHUNK
        if args.resume and (out / "manifest.json").is_file():
            try:
                chunk = int(sweep.load_manifest(out)["chunk"])
            except (ValueError, KeyError, TypeError):
                pass  # run_sweep reports the bad manifest
    try:
        spec = sweep.SweepSpec(
            preset,
            n=args.n,
            orbits=args.orbits,
            seed=args.seed,
            vary=list(args.vary),
            chunk=chunk,
            dt_s=args.dt,
            steps_per_save=args.steps_per_save,
            capacity=DEFAULT_CAPACITY if args.capacity is None else args.capacity,
            angle_threshold_deg=sweep.DEFAULT_ANGLE_THRESHOLD_DEG
            if args.threshold_deg is None
            else args.threshold_deg,
            rate_threshold_deg_s=args.rate_threshold_deg_s,
            metric=args.metric,
            rod_model_file=args.curves,
        )
    except ValueError as exc:
        return fail(_as_cli(str(exc)))
    t0 = time.perf_counter()
    try:
        result = sweep.run_sweep(spec, out, resume=args.resume, progress=not args.no_progress)
    except ValueError as exc:
        return fail(_as_cli(str(exc)))
    except KeyboardInterrupt:
        print(
            f"hystjax: interrupted; the finished chunks are in {out}: continue with the same "
            "command and --resume",
            file=sys.stderr,
        )
        return 130
    wall = time.perf_counter() - t0
    s = result.summary
    if jax.process_index() != 0:
        return 0
    print(
        f"hystjax: {spec.n} members x {spec.orbits} orbits on {jax.device_count()} "
        f"{jax.devices()[0].platform} device(s) in {wall:.1f} s; wrote {out}/manifest.json, "
        "chunk-*.npz, results.npz, members.csv, summary.json, settling.png, envelopes.png, "
        "outcomes.png",
        file=sys.stderr,
    )
    if spec.metric == "rate":
        med = s["rate_settling_time_orbits"]["p50"]
        print(
            f"hystjax: |omega| below {spec.rate_threshold_deg_s:g} deg/s for an orbit: "
            f"{100 * s['fraction_rate_settled']:.1f} % of members; median settling time "
            f"{_orbits(med)}; median final max rate {s['final_rate_deg_s']['p50']:.3g} deg/s",
            file=sys.stderr,
        )
    else:
        med = s["settling_time_orbits"]["p50"]
        print(
            f"hystjax: off-vertical below {spec.angle_threshold_deg:g} deg for an orbit: "
            f"{100 * s['fraction_settled']:.1f} % of members; median settling time {_orbits(med)}; "
            f"inverted {100 * s['fraction_inverted']:.1f} %; median final amplitude "
            f"{s['final_amplitude_deg']['p50']:.1f} deg",
            file=sys.stderr,
        )
    h = s["health"]
    if h["members_nonfinite"]:
        print(
            f"hystjax: warning: {h['members_nonfinite']} member(s) became non-finite (NaN or inf): "
            "the step is probably too large for their rates; reduce --dt",
            file=sys.stderr,
        )
    if h["members_with_overflow"]:
        print(
            f"hystjax: warning: the reversal stacks of {h['members_with_overflow']} member(s) "
            "overflowed (the innermost minor loops were forgotten); raise --capacity",
            file=sys.stderr,
        )
    if h["members_beyond_tip"]:
        print(
            f"hystjax: warning: the field along the rods of {h['members_beyond_tip']} member(s) "
            "reached the major-loop tip; the reference curves do not cover the orbit's field",
            file=sys.stderr,
        )
    return 0


def _split_cpu(jax, count) -> None:
    """One jax CPU device per core (or ``count``), unless the user chose already (XLA_FLAGS or
    JAX_NUM_CPU_DEVICES) or the backends are running. Only matters where the CPU runs the sweep."""
    if count is None:
        if "xla_force_host_platform_device_count" in os.environ.get(
            "XLA_FLAGS", ""
        ) or os.environ.get("JAX_NUM_CPU_DEVICES"):
            return
        count = (
            len(os.sched_getaffinity(0))
            if hasattr(os, "sched_getaffinity")
            else os.cpu_count() or 1
        )
    if count > 1:
        try:
            jax.config.update("jax_num_cpu_devices", int(count))
        except (RuntimeError, ValueError, AttributeError):
            pass  # backends already initialised (e.g. called from Python): keep their devices


def _as_cli(message: str) -> str:
    """A one-line message of :mod:`hystjax.sweep` in the command line's words: the SweepSpec field
    it begins with, the run_sweep arguments it names and the setting a refused resume names become
    their flags (``dt_s`` -> ``--dt``, ``out=DIR`` -> ``--out DIR``, ``resume=True`` ->
    ``--resume``)."""
    for field, flag in _FLAGS.items():
        if message.startswith((f"{field}:", f"{field} ")):
            message = flag + message[len(field) :]
            break
    for words, flag in _ARGUMENT_PREFIXES:
        if message.startswith(words):
            message = flag + message[len(words) :]
    for words, flag in _ARGUMENT_ADVICE:
        message = message.replace(words, flag)
    head, sep, tail = message.partition("for other settings: ")
    field = tail.split(" ", 1)[0]
    if sep and field in _FLAGS:
        message = head + sep + _FLAGS[field] + tail[len(field) :]
    return message


def _orbits(x) -> str:
    import math

    return "not reached" if x is None or not math.isfinite(x) else f"{x:.2f} orbits"
