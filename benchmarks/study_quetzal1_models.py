"""Which rod model needs the least correction of its datasheet values to match Quetzal-1's
flight? Prints its figures; asserts nothing.

    python benchmarks/study_quetzal1_models.py [--models NAME,...] [--dt 0.5]

Every model of :data:`fitting.models.MODEL_NAMES` is made by the datasheet path for the
preset's rods (:func:`fitting.datasheet.rod_model`: HyMu-80, 95 x 1 mm, tip 0.6 Oe), so all of
them describe the same rod. Each is flown in the worked flight case of
:mod:`fitting.cases.quetzal1` (its release, a week at ``--dt`` in 12-h intervals), and its one
correction, ``rod_moment_scale`` (everything that scales the rods' torque), is solved for so
that the simulated X and Y body-rate envelope of the last 12 h is the flight's 3.5 deg/s: a
secant search in log(scale) on log(envelope), from 1 and the GE flight calibration's 2.22.
A scale of 1 would be the datasheet as it is. The chi-square of the worked case's five observed
values (:func:`fitting.cases.quetzal1.quetzal1_observations`) is printed at the solution.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

from fitting import datasheet, models
from fitting.calibrate import simulated_envelope
from fitting.cases.quetzal1 import QUETZAL1_FLIGHT, quetzal1_observations, quetzal1_preset
from hystjax import presets


def matched_scale(params, config, initial, obs, target, tol):
    """The secant search: log(scale) tried and (log misfit, envelope (intervals, 3) deg/s) at
    each, the last the solution."""

    def log_misfit(log_s):
        env = simulated_envelope({"rod_moment_scale": math.exp(log_s)}, params, config, initial,
                                 "rates", obs.interval_s, obs.num_segments)
        return math.log(float(np.mean(env[-1, :2])) / target), env

    xs = [0.0, math.log(2.22)]
    fs = [log_misfit(x) for x in xs]
    for _ in range(8):
        f0, f1 = fs[-2][0], fs[-1][0]
        if not (math.isfinite(f0) and math.isfinite(f1)) or abs(f1) < math.log1p(tol):
            break
        x = xs[-1] - f1 * (xs[-1] - xs[-2]) / (f1 - f0)
        xs.append(min(max(x, math.log(0.05)), math.log(50.0)))
        fs.append(log_misfit(xs[-1]))
    return xs, fs


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--models", default=",".join(models.MODEL_NAMES),
                        help="comma-separated model names (default: all)")
    parser.add_argument("--dt", type=float, default=0.5, help="RK4 step, s (default 0.5)")
    parser.add_argument("--tol", type=float, default=0.01,
                        help="stop when the last-interval envelope is within this fraction of "
                        "the flight's (default 0.01)")
    args = parser.parse_args(argv)
    obs = quetzal1_observations()
    target = QUETZAL1_FLIGHT["final_deg_s"]
    print(f"Quetzal-1: {QUETZAL1_FLIGHT['initial_deg_s']:g} deg/s to {target:g} deg/s (X, Y) in "
          f"{QUETZAL1_FLIGHT['days']:g} days; dt {args.dt:g} s")
    for name in args.models.split(","):
        t0 = time.perf_counter()
        model, _ = datasheet.rod_model(name, **datasheet.HYMU80, length_m=0.095,
                                       diameter_m=0.001, h_tip_oe=0.6)
        params, config, initial, _ = presets.build(quetzal1_preset(), rod_model=model)
        config = dataclasses.replace(config, dt=args.dt)

        xs, fs = matched_scale(params, config, initial, obs, target, args.tol)
        at_one = fs[0][1][-1]
        scale, env = math.exp(xs[-1]), fs[-1][1]
        resid = (env[obs.segment] - obs.values) / obs.sigma
        chi2 = float(np.nansum(resid**2))
        print(f"{name:17s} scale 1: last 12 h X {at_one[0]:.2f}, Y {at_one[1]:.2f} deg/s; "
              f"matched at rod_moment_scale {scale:.3f} (correction x{scale:.2f}, "
              f"|ln| {abs(math.log(scale)):.3f}): X {env[-1, 0]:.2f}, Y {env[-1, 1]:.2f}, "
              f"Z {env[-1, 2]:.2f} deg/s, chi2 {chi2:.2f} over 5 values; {len(xs)} runs, "
              f"{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
