"""Forward against reverse mode in a calibration, by the number of free parameters. Prints its
figures (nothing is asserted).

    python benchmarks/bench_calibration_derivatives.py [--counts 1,4,8,12] [--derivatives forward,reverse]

The problem is the test suite's nwl calibration: dt 20 s, the off-vertical envelope in 24
quarter-orbit intervals (6 orbits), 60 s samples. For each count n the first n names of
:data:`NAMES` are free. For each derivative it prints the first :func:`fitting.calibrate.calibrate`
call (one Adam step, no L-BFGS; its compilation included) and the cost of one more Adam step:
a six-step call less a one-step call, both with the programs already compiled, over five. Every
call ends with the Gauss-Newton uncertainty, which takes the forward-mode Jacobian whatever the
derivative, so a reverse-mode calibration compiles two programs.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

from fitting import calibrate as cal
from hystjax import presets
from hystjax.xla_cpu import prefer_cpu_flags

#: The free parameters, in the order they are added (rod_moment_scale and flux_stretch change
#: the simulation alike, so only the first is here).
NAMES = ("rod_moment_scale", "residual_moment_x_A_m2", "residual_moment_y_A_m2",
         "residual_moment_z_A_m2", "inertia_xx_scale", "inertia_yy_scale", "inertia_zz_scale",
         "field_stretch", "inertia_xy_kg_m2", "inertia_xz_kg_m2", "inertia_yz_kg_m2",
         "epoch_offset_days")
#: Names whose base value is 0 (nwl): they start there, on a linear scale of 1 in their unit.
FROM_ZERO = ("residual_moment_x_A_m2", "residual_moment_y_A_m2", "residual_moment_z_A_m2",
             "inertia_xy_kg_m2", "inertia_xz_kg_m2", "inertia_yz_kg_m2", "epoch_offset_days")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default="1,4,8,12", help="numbers of free parameters")
    parser.add_argument("--derivatives", default="forward,reverse")
    args = parser.parse_args()
    prefer_cpu_flags()
    nwl = presets.build(presets.get("nwl"))
    params, initial = nwl.params, nwl.initial
    config = dataclasses.replace(nwl.config, dt=20.0)
    interval = round(float(params.orbit.period) / 4 / 20.0) * 20.0
    probe = cal.Observations("off_vertical", interval, np.arange(24), np.ones((24, 1)))
    setup = cal.make_setup(config, probe, sample_s=60.0)
    clean = np.asarray(jax.jit(lambda v: cal.predict(v, params, initial, setup, probe.segment))(
        {"rod_moment_scale": 0.7}))
    obs = cal.Observations("off_vertical", interval, probe.segment, clean + 0.1, 0.2, "synthetic")
    print(f"{'parameters':>10s} {'derivative':10s} {'first call':>11s} {'per Adam step':>14s}")
    for n in (int(c) for c in args.counts.split(",")):
        specs = [cal.parameter(params, name, initial=0.0, scale=1.0) if name in FROM_ZERO
                 else cal.parameter(params, name) for name in NAMES[:n]]

        def run(derivative, steps, specs=specs):
            t = time.perf_counter()
            cal.calibrate(params, config, initial, obs, specs, adam_steps=steps, lbfgs_steps=0,
                          derivative=derivative, sample_s=60.0)
            return time.perf_counter() - t

        for derivative in args.derivatives.split(","):
            first = run(derivative, 1)
            step = (run(derivative, 6) - run(derivative, 1)) / 5
            print(f"{n:10d} {derivative:10s} {first:9.1f} s {step * 1e3:11.0f} ms", flush=True)


if __name__ == "__main__":
    main()
