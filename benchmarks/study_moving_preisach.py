"""A Preisach table with a mean field (the "moving" Preisach model, B = P(H + alpha B)) fitted to
a Jiles-Atherton rod, its alpha chosen from one measured small symmetric loop, judged on the
energy per cycle of the other symmetric loops and on random histories. Prints its figures;
asserts nothing.

    python benchmarks/study_moving_preisach.py [--alphas -3e-6,...,0] [--train 0.15]

Why: every Preisach model has congruent minor loops, and the Jiles-Atherton truth of
``study_rod_models.py`` has not (its steady loop between +-0.1 of the tip rises 1.158 times as
much as its reversal curve over the same fields: ``study_rod_models.py --congruency``), so a
plain Preisach fit to the truth's major loop and reversal curves gives 0.763 of the truth's loop
energy at 0.1 of the tip. A mean field breaks the congruency. It needs no new solver: the
Preisach rod already solves H_i = H_e - D_M B exactly at every step (:mod:`hystjax.preisach`),
so the moving model of coefficient alpha is the Preisach table identified in H_e + alpha B with
D_M = -alpha (``fitting.models.fit_model``'s ring-data route).

The branches fit equally well for every alpha (the table absorbs it), so they cannot choose it.
A measured steady symmetric loop can: ``--train`` gives its amplitude (a fraction of the tip;
it is not among the amplitudes judged). Each alpha of the grid is fitted to the branches, the
training loop's area error is printed beside the held-out figures, and the alpha of the
smallest training error is named. Last, ``fitting.models.fit_model`` is given the training
loop as a ``cycle`` branch and chooses alpha itself (its rule: the steady loops the
branches' table predicts, nearest the measured ones, then the table refitted to everything);
its figures are printed on the same held-out loops and histories.
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np
import study_rod_models as study

from fitting import models, readers

JUDGED = (0.1, 0.2, 0.3, 0.5, 0.7, 1.0)


def _steady_loop_area(traced_b, cycle):
    return study._area(cycle, traced_b[-cycle.size:])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--alphas", default="0,-5e-7,-1e-6,-1.5e-6,-2e-6,-2.5e-6,-3e-6",
                        help="mean-field coefficients to fit, Oe/G (comma-separated)")
    parser.add_argument("--train", type=float, default=0.15,
                        help="amplitude of the measured training loop, fraction of the tip")
    parser.add_argument("--random", type=int, default=20, help="random histories (default 20)")
    args = parser.parse_args(argv)
    alphas = [float(a) for a in args.alphas.split(",")]
    h_tip, n = 0.4, 60
    truth = study._ja_truth(h_tip)
    b_tip = float(truth.tip()[1])

    measured = study.ja_rod_branches(h_tip, n)

    paths = study.random_histories(h_tip, args.random)
    phase = np.linspace(0.0, 2.0 * np.pi, 240, endpoint=False)
    amplitudes = (args.train, *JUDGED)
    cycles = [-f * h_tip * np.cos(phase) for f in amplitudes]
    drives = np.stack([np.tile(c, 3) for c in cycles])
    b_true = study._traced(truth, paths)
    true_areas = [_steady_loop_area(t, c) for t, c in zip(study._traced(truth, drives), cycles, strict=True)]

    print(f"truth: a Jiles-Atherton rod (B_tip {b_tip:.0f} G), {len(measured)} branches of {n} "
          f"samples; training loop at {args.train:g} of the tip; {args.random} random histories "
          f"(RMS as % of B_tip); loop-energy ratios traced/true at {', '.join(map(str, JUDGED))}")
    rows = []
    for alpha in alphas:
        branches = [readers.Branch(b.name, b.kind, b.h_oe + alpha * b.b_g, b.b_g)
                    for b in measured]
        t0 = time.perf_counter()
        fit = models.fit_model("preisach", branches, d_m=-alpha if alpha else None)
        took = time.perf_counter() - t0
        rms = np.sqrt(np.mean((study._traced(fit.model, paths) - b_true) ** 2)) / b_tip
        areas = [_steady_loop_area(t, c) / a for t, c, a in
                 zip(study._traced(fit.model, drives), cycles, true_areas, strict=True)]
        rows.append((abs(areas[0] - 1.0), alpha))
        print(f"alpha {alpha:9.3g} Oe/G (fit {took:.0f} s, branches RMS {100 * fit.rms_g / b_tip:.2f} %): "
              f"training loop {areas[0]:.3f}; random {100 * rms:.2f} %; judged "
              + ", ".join(f"{r:.3f}" for r in areas[1:]))
    best = min(rows)[1]
    print(f"alpha chosen by the training loop's area alone: {best:.3g} Oe/G")

    given = study.ja_rod_branches(h_tip, n, cycle=args.train, cycle_samples=phase.size)
    t0 = time.perf_counter()
    fit = models.fit_model("preisach", given)
    took = time.perf_counter() - t0
    rms = np.sqrt(np.mean((study._traced(fit.model, paths) - b_true) ** 2)) / b_tip
    areas = [_steady_loop_area(t, c) / a for t, c, a in
             zip(study._traced(fit.model, drives), cycles, true_areas, strict=True)]
    print(f"fit_model with the training loop as a cycle (fit {took:.0f} s): alpha "
          f"{fit.mean_field:.3g} Oe/G; training loop {areas[0]:.3f}; random {100 * rms:.2f} %; "
          "judged " + ", ".join(f"{r:.3f}" for r in areas[1:]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
