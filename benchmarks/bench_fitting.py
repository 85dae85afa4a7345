"""Timings and held-out errors of the fitting pipeline and the joint fit on the surrogate data.

    python benchmarks/bench_fitting.py [--lbfgs-steps N] [--prior W]

Prints: the wall time of the report's pipeline (read, build_table, stretch), of the joint fit
(L-BFGS from the pipeline's table, compile included), of making the held-out histories from the
Preisach rod response, and the side-by-side traced errors on training and held-out groups
(fitting.validation; with, per group, on how many measurements the joint fit beats the pipeline,
and where each table's largest random-history error lies), for the joint table as fitted and with its interpolated (even) curves
rebuilt from the fitted odd ones (ge1964.reinterpolate). Float64, CPU unless JAX finds an accelerator.
"""

from __future__ import annotations

import argparse
import importlib.resources
import time

import jax

jax.config.update("jax_enable_x64", True)

import hystjax
from fitting import ge1964, joint, readers, surrogate, validation


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lbfgs-steps", type=int, default=200)
    ap.add_argument("--prior", type=float, default=0.0, help="ridge weight towards the pipeline table")
    ap.add_argument("--all-curves", action="store_true",
                    help="fit the interpolated curves 2, 4, ..., 10 too (default: 1, 3, 5, 7, 9)")
    args = ap.parse_args()
    d_m = ge1964.D_M_REPORT

    t0 = time.perf_counter()
    source = importlib.resources.files("fitting") / "data" / "surrogate-al-8kg.csv"
    with importlib.resources.as_file(source) as path:
        loops = readers.read_long_csv(path)
    major = loops.major_ascending()
    h_i, b_tip = float(major.h_oe[-1]), float(major.b_g[-1])
    t1 = time.perf_counter()
    table = ge1964.build_table(major, loops.ascending(), h_tip_oe=h_i, b_tip_g=b_tip, d_m=d_m)
    t2 = time.perf_counter()
    factors = ge1964.stretch_factors(1.15, b_tip_kg=b_tip / 1000.0, h_tip_oe=float(table.h_tip))
    ge1964.stretch(table, factors.flux_factor, factors.c)
    t3 = time.perf_counter()
    print(f"device: {jax.devices()[0].device_kind}, {jax.device_count()} device(s)")
    print(f"pipeline: read {1e3 * (t1 - t0):.1f} ms, build_table {1e3 * (t2 - t1):.1f} ms, "
          f"stretch {1e3 * (t3 - t2):.2f} ms; check_curves findings: {len(hystjax.check_curves(table))}")
    print(ge1964.residual_report([major, *loops.ascending()], table, d_m=d_m))

    train = validation.training_measurements(loops, d_m)
    fitted, history = joint.joint_fit(table, train, steps=0, lbfgs_steps=args.lbfgs_steps,
                                      penalties=joint.Penalties(prior=args.prior),
                                      fit_curves=None if args.all_curves else (1, 3, 5, 7, 9))
    print(f"joint fit: {history.stages} {history.loss.size} steps in {history.seconds:.1f} s "
          f"(compile included); terms {history.terms}; check_curves findings: "
          f"{len(hystjax.check_curves(fitted))}")

    t4 = time.perf_counter()
    groups = validation.holdout_groups(surrogate.PreisachModel(), h_m_oe=h_i, d_m=d_m)
    t5 = time.perf_counter()
    print(f"held-out histories from the Preisach rod response: {t5 - t4:.1f} s")
    shipped = loops.descending()[0]
    report = joint.compare(table, fitted, {"training": train, **groups}, train=("training",),
                           note=f"B_tip = {b_tip:.0f} G; shipped held-out branch: {shipped.name}")
    print(report)
    print("\nlargest error on the random histories, and the branch the tracer was on there:")
    for label, t in (("pipeline", table), ("joint", fitted)):
        print(f"  {label}: {validation.worst_sample(t, groups['random histories'])}")
    mended = ge1964.reinterpolate(fitted)
    print("\nthe joint fit's table with its interpolated curves rebuilt from the fitted neighbours "
          "(ge1964.reinterpolate):")
    print(joint.compare(table, mended, {"training": train, **groups}, train=("training",),
                        labels=("pipeline", "joint+reint")))
    print("\nsteady symmetric loops (energy per cycle, the damping), pipeline table vs the Preisach rod:")
    for la in validation.steady_loop_areas(table, surrogate.PreisachModel(), h_m_oe=h_i, d_m=d_m):
        print(f"  amplitude {la.amplitude_oe:.3f} Oe: true {la.true_g_oe:7.1f} G Oe, traced "
              f"{la.traced_g_oe:7.1f} G Oe, ratio {la.ratio:.3f}, max B error {la.max_error_g:.0f} G")
    for ms in groups.values():
        a, b = joint.traced_errors(table, ms), joint.traced_errors(fitted, ms)
        for m, x, y in zip(ms, a, b, strict=True):
            print(f"  {m.name:34s} pipeline {x[0]:7.1f} / {x[1]:6.1f}   joint {y[0]:7.1f} / {y[1]:6.1f}")


if __name__ == "__main__":
    main()
