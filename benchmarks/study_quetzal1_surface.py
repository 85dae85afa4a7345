"""How much do the aerodynamic and solar-pressure torques change Quetzal-1's week of decay and
its calibrated rod scale? Prints its figures; asserts nothing.

    python benchmarks/study_quetzal1_surface.py [--offsets-cm 0,1,2] [--solar-flux 140] [--dt 0.5]

The worked flight case of :mod:`fitting.cases.quetzal1` (its release, a week at ``--dt`` in
12-h intervals, the preset's GE table) is flown with the surface torques off, then with both
the aerodynamic torque (at the activity ``--solar-flux``, sfu) and solar radiation pressure on,
for the 1U box's geometric centre moved by each of ``--offsets-cm`` along the body Z axis from
the centre of mass (the CubeSat standard allows 2 cm; Quetzal-1's own offset is not published,
and with the box centred both torques are zero). For each, the last 12 h's body-rate envelope
at the GE calibration's rod_moment_scale 2.211 and the rod_moment_scale that brings the X and Y
envelope to the flight's 3.5 deg/s (the secant search of ``study_quetzal1_models.py``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import jax

jax.config.update("jax_enable_x64", True)

from study_quetzal1_models import matched_scale  # noqa: E402

from fitting.calibrate import simulated_envelope  # noqa: E402
from fitting.cases.quetzal1 import QUETZAL1_FLIGHT, quetzal1_observations, quetzal1_preset  # noqa: E402
from hystjax import presets, surface  # noqa: E402

GE_SCALE = 2.211  # the GE model's matched scale (study_quetzal1_models.py)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--offsets-cm", default="0,1,2",
                        help="the box centre's offsets along body Z from the centre of mass, cm")
    parser.add_argument("--solar-flux", type=float, default=140.0, help="F10.7, sfu (default 140)")
    parser.add_argument("--dt", type=float, default=0.5, help="RK4 step, s (default 0.5)")
    parser.add_argument("--tol", type=float, default=0.01)
    args = parser.parse_args(argv)
    obs = quetzal1_observations()
    target = QUETZAL1_FLIGHT["final_deg_s"]
    params, config, initial, _ = presets.build(quetzal1_preset())
    config = dataclasses.replace(config, dt=args.dt)
    preset_box = quetzal1_preset()["spacecraft"]["facets"]
    print(f"Quetzal-1 week, dt {args.dt:g} s, F10.7 {args.solar_flux:g} sfu; flight: "
          f"{QUETZAL1_FLIGHT['initial_deg_s']:g} -> {target:g} deg/s (X, Y)")
    cases = [("surface torques off", params, config)]
    for cm in (float(x) for x in args.offsets_cm.split(",")):
        box = surface.box(preset_box["box_m"], specular=preset_box["specular"],
                          diffuse=preset_box["diffuse"], offset_m=(0.0, 0.0, cm / 100.0))
        p = dataclasses.replace(params, spacecraft=dataclasses.replace(params.spacecraft, facets=box))
        c = dataclasses.replace(config, aerodynamic=True, solar_pressure=True,
                                solar_flux_sfu=args.solar_flux)
        cases.append((f"aero + SRP, offset {cm:g} cm", p, c))
    for label, p, c in cases:
        t0 = time.perf_counter()
        env = simulated_envelope({"rod_moment_scale": GE_SCALE}, p, c, initial, "rates",
                                 obs.interval_s, obs.num_segments)
        xs, fs = matched_scale(p, c, initial, obs, target, args.tol)
        scale, matched = math.exp(xs[-1]), fs[-1][1]
        print(f"{label:26s} at scale {GE_SCALE}: last 12 h X {env[-1, 0]:.3f}, Y {env[-1, 1]:.3f},"
              f" Z {env[-1, 2]:.3f} deg/s (first 12 h X {env[0, 0]:.2f}); matched scale "
              f"{scale:.4f} (X {matched[-1, 0]:.2f}, Y {matched[-1, 1]:.2f}); {len(xs)} runs, "
              f"{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
