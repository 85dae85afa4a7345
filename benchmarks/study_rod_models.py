"""Every rod model fitted to the shipped surrogate's ring-sample curves, judged on histories none
of them saw, from the surrogate's known rod response. Prints its figures; asserts nothing.

    python benchmarks/study_rod_models.py [--random 20] [--no-cross] [--congruency]

The truth is the surrogate's Preisach model (fitting.surrogate), a family none of the fitted
models belongs to, driven as a rod (H_e = H_i + D_M B solved exactly, the report's D_M). Each
model is fitted by fitting.models.fit_model to every shipped branch (in H_e), then traced on
fitting.validation.holdout_groups: 10 FORCs across the range, 5 descending minor branches and
``--random`` random applied-field histories inside the major loop; and on steady symmetric
loops from 0.1 to 1.0 of the tip (energy per cycle: the damping). Errors are RMS over the
group's measured samples, as a percentage of B_tip.

Then the reverse (``--cross``, on by default): a Jiles-Atherton rod (Js 10 kG, a 0.06 Oe, k 0.04
Oe, c 0.25, tip 0.4 Oe) makes the measured branches (the major loop both ways, four reversal
curves from the descending branch and one descending curve from the ascending branch, 60
samples each), every model is fitted to them and judged on ``--random`` random histories and on
the energy per cycle of symmetric loops, all traced by the Jiles-Atherton rod itself; and how
far that rod is from the congruency of minor loops that every Preisach model has
(``--congruency`` prints only this).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import numpy as np

from fitting import ge1964, joint, models, readers, surrogate, validation
from hystjax import JilesAtherton, tracing

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from helpers import random_histories


def loop_area_ratios(model, truth, *, h_m_oe, d_m, h_tip, fractions, samples=240, cycles=3):
    """Traced / true area of the last of ``cycles`` symmetric cycles at each amplitude."""
    phase = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    out = []
    for frac in fractions:
        cycle = -frac * h_tip * np.cos(phase)
        path = np.tile(cycle, cycles)
        true_b, _ = truth.rod_trace(path, d_m=d_m, h_m=h_m_oe)
        traced = np.asarray(tracing.trace(model, jnp.asarray(path), initial_increment=1.0).b)
        out.append(_area(cycle, traced[-samples:]) / _area(cycle, true_b[-samples:]))
    return out


def _area(h, b):
    """The closed-loop integral of H dB over one cycle (G Oe)."""
    h, b = np.r_[h, h[0]], np.r_[b, b[0]]
    return float(np.sum(0.5 * (h[1:] + h[:-1]) * np.diff(b)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--random", type=int, default=20, help="random histories (default 20)")
    parser.add_argument("--no-cross", dest="cross", action="store_false",
                        help="skip the Jiles-Atherton truth")
    parser.add_argument("--congruency", action="store_true",
                        help="print only the Jiles-Atherton truth's departure from congruency")
    args = parser.parse_args(argv)
    fractions = (0.1, 0.3, 0.5, 0.7, 1.0)
    if args.congruency:
        congruency(fractions)
        return 0
    d_m = ge1964.D_M_REPORT
    loops = readers.read_long_csv(surrogate.DATA_FILE)
    branches = list(loops.branches)
    h_i = float(np.max(loops.major_ascending().h_oe))
    truth = surrogate.PreisachModel()
    t0 = time.perf_counter()
    groups = validation.holdout_groups(truth, h_m_oe=h_i, d_m=d_m, n_random=args.random)
    print(f"held-out histories from the Preisach rod: {time.perf_counter() - t0:.0f} s")
    ex = models.experiments(branches, d_m=d_m)
    b_tip = ex.b_tip
    print(f"B_tip {b_tip:.0f} G; errors RMS as % of B_tip; loop-area ratios traced/true at "
          f"{', '.join(f'{f:g}' for f in fractions)} of the tip")
    for name in models.MODEL_NAMES:
        t0 = time.perf_counter()
        fit = models.fit_model(name, branches, d_m=d_m)
        took = time.perf_counter() - t0
        cells = []
        for label, group in groups.items():
            errors = joint.traced_errors(fit.model, group)
            counts = [int(np.count_nonzero(m.measured)) for m in group]
            rms = np.sqrt(sum(n * e[1] ** 2 for e, n in zip(errors, counts, strict=True)) / sum(counts))
            cells.append(f"{label} {100 * rms / b_tip:.2f} %")
        ratios = loop_area_ratios(fit.model, truth, h_m_oe=h_i, d_m=d_m, h_tip=ex.h_tip,
                                  fractions=fractions)
        print(f"{name:17s} (fit {took:.0f} s, training RMS {100 * fit.rms_g / b_tip:.2f} %): "
              + "; ".join(cells) + "; areas " + ", ".join(f"{r:.3f}" for r in ratios))
    if args.cross:
        cross_family(args.random, fractions)
        congruency(fractions)
    return 0


def _traced(model, paths):
    run = jax.vmap(lambda h: tracing.trace(model, h, initial_increment=1.0).b)
    return np.asarray(jax.jit(run)(jnp.asarray(paths)))


def _ja_truth(h_tip):
    return JilesAtherton.create(10_000.0, 0.06, 0.04, 0.0, 0.25, h_tip=h_tip)


def ja_rod_branches(h_tip=0.4, n=60, *, cycle=None, cycle_samples=120):
    """The branches the Jiles-Atherton truth makes (H in Oe, B in G): its major loop both
    ways, four reversal curves from the descending branch (at -0.8, -0.4, 0 and 0.4 of the
    tip) and one from the ascending branch (+0.3 down to -0.75), ``n`` samples each; with
    ``cycle`` (a fraction of the tip), also its steady loop there, ``cycle_samples`` in time
    order from the smallest field (examples/ja-rod-loops.csv is this with cycle 0.15)."""
    up = np.linspace(-h_tip, h_tip, n)
    shapes = [("major-ascending", "major-ascending", up),
              ("major-descending", "major-descending", up[::-1])]
    shapes += [(f"ascending{f:+.1f}", "ascending", np.linspace(f * h_tip, h_tip, n))
               for f in (-0.8, -0.4, 0.0, 0.4)]
    shapes += [("descending+0.3", "descending", np.linspace(0.3 * h_tip, -0.75 * h_tip, n))]
    if cycle is not None:
        phase = np.linspace(0.0, 2.0 * np.pi, cycle_samples, endpoint=False)
        shapes += [(f"cycle{cycle:g}", "cycle", -cycle * h_tip * np.cos(phase))]
    return models.replay(_ja_truth(h_tip), [readers.Branch(a, k, h, np.zeros_like(h))
                                            for a, k, h in shapes])


def congruency(fractions, h_tip=0.4, n=120):
    """How far the Jiles-Atherton truth is from the congruency that every Preisach model has.
    In a Preisach model the rise of B along an ascending branch from a reversal at H_r depends
    on H_r alone (2 E(H, H_r), Mayergoyz 1991), so the steady symmetric loop between +-f h_tip
    and the reversal curve from the descending major loop at -f h_tip rise by the same amount
    from -f h_tip to +f h_tip. Prints the truth's two rises and their ratio per fraction f: a
    ratio away from 1 is a loop no Preisach fit to the reversal curves can reproduce."""
    truth = _ja_truth(h_tip)
    phase = np.linspace(0.0, 2.0 * np.pi, 240, endpoint=False)
    print("Jiles-Atherton truth against Preisach congruency: rise of B (G) from -f to +f of the tip")
    for f in fractions:
        ascending = np.linspace(-f * h_tip, f * h_tip, n)
        cycles = np.tile(-f * h_tip * np.cos(phase), 3)
        loop = np.asarray(tracing.trace(truth, jnp.asarray(np.r_[cycles, ascending]),
                                        initial_increment=1.0).b)
        down = np.linspace(h_tip, -f * h_tip, 200)
        forc = np.asarray(tracing.trace(truth, jnp.asarray(np.r_[down, ascending]),
                                        initial_increment=-1.0).b)
        rise_loop, rise_forc = loop[-1] - loop[-n], forc[-1] - forc[-n]
        print(f"  f {f:g}: steady symmetric loop {rise_loop:.1f}, reversal curve from the major "
              f"loop {rise_forc:.1f}, ratio {rise_loop / rise_forc:.3f}")


def cross_family(n_random, fractions, h_tip=0.4, n=60):
    """Every model fitted to a Jiles-Atherton rod's branches, judged by that rod."""
    truth = _ja_truth(h_tip)
    branches = ja_rod_branches(h_tip, n)
    paths = random_histories(h_tip, n_random)
    phase = np.linspace(0.0, 2.0 * np.pi, 240, endpoint=False)
    cycles = [np.tile(-f * h_tip * np.cos(phase), 3) for f in fractions]
    b_true, loops_true = _traced(truth, paths), _traced(truth, np.stack(cycles))
    b_tip = float(truth.tip()[1])
    print(f"\ntruth: a Jiles-Atherton rod (B_tip {b_tip:.0f} G), {len(branches)} branches of {n} "
          f"samples; {n_random} random histories; errors RMS as % of B_tip")
    for name in models.MODEL_NAMES:
        t0 = time.perf_counter()
        fit = models.fit_model(name, branches)
        took = time.perf_counter() - t0
        rms = np.sqrt(np.mean((_traced(fit.model, paths) - b_true) ** 2)) / b_tip
        loops = _traced(fit.model, np.stack(cycles))
        ratios = [_area(c[-240:], lf[-240:]) / _area(c[-240:], lt[-240:])
                  for c, lf, lt in zip(cycles, loops, loops_true, strict=True)]
        print(f"{name:17s} (fit {took:.0f} s, training RMS {100 * fit.rms_g / b_tip:.2f} %): "
              f"random {100 * rms:.2f} %; areas " + ", ".join(f"{r:.3f}" for r in ratios))


if __name__ == "__main__":
    raise SystemExit(main())
