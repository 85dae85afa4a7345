"""How the rod coupling inside an RK4 step biases the damping: the 1964 "report" scheme (B of the
last accepted step at every stage) against "stage" (B along the present curve at every stage),
on the nwl preset with its embedded table, against a converged reference. Prints its figures.

    python benchmarks/study_rod_coupling.py [--orbits 5] [--ref-dt 0.625]

For each scheme and step: the magnetic work over the run (the energy the rods take out of the
libration, J), its relative error against the reference (stage at --ref-dt), and the largest
off-vertical angle in the last orbit. The observed order follows from the errors at successive
halvings of the step.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from hystjax import presets, simulator  # noqa: E402
from hystjax.run import per_orbit_max, steps_for  # noqa: E402

SIM = jax.jit(simulator.simulate, static_argnums=(1, 3))


def run(rod_update: str, dt: float, orbits: float):
    params, config, initial, _ = presets.build(presets.get("nwl"))
    period = float(params.orbit.period)
    steps = steps_for(orbits, period, dt)
    per_save = max(1, int(round(60.0 / dt)))
    config = dataclasses.replace(config, dt=dt, steps_per_save=per_save, rod_update=rod_update)
    s0 = simulator.initial_state(params, config, **initial)
    saves = math.ceil(steps / per_save)
    final, obs = SIM(params, config, s0, saves)
    orbit = np.asarray(obs["orbit"])
    last = per_orbit_max(orbit, np.asarray(obs["off_vertical"]), int(orbits))[-1]
    return float(final.work), last


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--orbits", type=float, default=5.0)
    ap.add_argument("--ref-dt", type=float, default=0.625)
    args = ap.parse_args()
    t0 = time.perf_counter()
    ref_work, ref_last = run("stage", args.ref_dt, args.orbits)
    print(f"nwl, {args.orbits:g} orbits, embedded table; reference: stage at dt {args.ref_dt:g} s: "
          f"magnetic work {ref_work:.6e} J, last-orbit max off-vertical {ref_last:.4f} deg "
          f"({time.perf_counter() - t0:.0f} s)")
    print(f"{'scheme':>7s} {'dt [s]':>7s} {'work [J]':>13s} {'rel. error':>11s} {'order':>6s} "
          f"{'last max [deg]':>15s}")
    for scheme in ("report", "stage"):
        previous = None
        for dt in (20.0, 10.0, 5.0, 2.5):
            work, last = run(scheme, dt, args.orbits)
            err = abs(work - ref_work) / abs(ref_work)
            order = "" if previous is None else f"{math.log2(previous / err):6.2f}"
            print(f"{scheme:>7s} {dt:7g} {work:13.6e} {err:11.2e} {order:>6s} {last:15.4f}")
            previous = err


if __name__ == "__main__":
    main()
