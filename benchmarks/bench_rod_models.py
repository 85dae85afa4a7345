"""The cost of each rod model inside the same simulator step, side by side in one run. Prints its
figures; asserts nothing about timings.

    python benchmarks/bench_rod_models.py [--steps 30000] [--batch 256] [--batch-steps 600]
                                          [--rod-update stage] [--rounds 3]

The physics is the nwl preset (tilted rotating dipole, full inertia, gravity gradient, four
rods, RK4) with its rods given, in turn, the shipped GE table and a Flatley-Henretty model of
the same scale (Bs 10 kG, Br 1922 G and Hc 0.059 Oe, the table's major-loop remanence and
coercivity) and a Jiles-Atherton model of that scale (Js 10 kG, a = k = 0.05 Oe, c 0.2, alpha 0,
tip 0.6 Oe) and a Preisach table of that scale (the surrogate's Everett function of
:mod:`fitting.surrogate` on grids of 41 and 81 nodes, its field axis at the table's tip and its
J scaled to the table's B_tip). Figures, all float64:

1. one trajectory: ``jax.jit`` of :func:`hystjax.simulator.simulate` (one save per 100 steps),
   steps/s, each model's figure and its cost per step relative to the GE table's;
2. a vmapped batch of members released at different pitch angles (``rod_branching`` False, as
   the sweep runs), member-steps/s and the same ratio;
3. the rod update alone: :func:`hystjax.tracing.trace` of an orbit-like field history,
   updates/s.

Every program is compiled first; then each round times every model in turn (best of three
calls each), and each figure is the model's best round, so that a change of the machine's
speed during the run (up to 1.7x within minutes on a shared VM) falls on every model alike.
XLA's sequential CPU schedule is selected first, as the ``hystjax`` command does.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import numpy as np

from hystjax import presets, simulator, tracing
from hystjax.flatley_henretty import FlatleyHenretty
from hystjax.jiles_atherton import JilesAtherton
from hystjax.preisach import Preisach, everett_table
from hystjax.xla_cpu import prefer_cpu_flags

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import best_of

SAVE_EVERY = 100


def preisach(table, nodes):
    from fitting.surrogate import PreisachModel

    sm, h_m = PreisachModel(), 0.285

    def everett(alpha, beta):  # the surrogate's J = B - H, on the table's field scale
        a, b = alpha * h_m / h_tip, beta * h_m / h_tip
        return sm.everett(a, b) + 0.5 * (sm.reversible(a) - a - sm.reversible(b) + b)

    h_tip, b_tip = float(table.h_tip), float(table.b_tip)
    e = everett_table(everett, h_tip, nodes)
    return Preisach.create(e * (b_tip - h_tip) / e[-1, 0], h_tip)


def models(table):
    fh = FlatleyHenretty.create(10_000.0, 1922.0, 0.059)
    ja = JilesAtherton.create(10_000.0, 0.05, 0.05, 0.0, 0.2, h_tip=0.6)
    return {"ge1964": table, "flatley-henretty": fh, "jiles-atherton (2 sub-steps)": ja,
            "jiles-atherton (1 sub-step)": dataclasses.replace(ja, substeps=1),
            "preisach (41 nodes)": preisach(table, 41), "preisach (81 nodes)": preisach(table, 81)}


def one_trajectory(scenario, model, steps, rod_update):
    """(timed call, steps it runs): ``jax.jit`` of :func:`hystjax.simulator.simulate`, one save
    per :data:`SAVE_EVERY` steps, compiled and run once."""
    sc = dataclasses.replace(scenario.params.spacecraft, rod_model=model)
    params = dataclasses.replace(scenario.params, spacecraft=sc)
    config = dataclasses.replace(scenario.config, steps_per_save=SAVE_EVERY, rod_update=rod_update)
    state = simulator.initial_state(params, config, **scenario.initial)
    run = jax.jit(simulator.simulate, static_argnums=(1, 3))
    saves = steps // SAVE_EVERY
    jax.block_until_ready(run(params, config, state, saves))
    return (lambda: run(params, config, state, saves)), saves * SAVE_EVERY


def batch(scenario, model, members, steps, rod_update):
    """(timed call, member-steps it runs): a vmapped batch released at different pitch angles."""
    sc = dataclasses.replace(scenario.params.spacecraft, rod_model=model)
    params = dataclasses.replace(scenario.params, spacecraft=sc)
    config = dataclasses.replace(scenario.config, steps_per_save=steps, rod_update=rod_update,
                                 rod_branching=False)
    pitch = jnp.linspace(-0.5, 0.5, members)
    init = {k: v for k, v in scenario.initial.items() if k != "pitch"}
    states = jax.vmap(lambda p: simulator.initial_state(params, config, pitch=p, **init))(pitch)
    run = jax.jit(jax.vmap(lambda s: simulator.simulate(params, config, s, 1)))
    jax.block_until_ready(run(states))
    return (lambda: run(states)), members * steps


def rod_alone(model, n):
    """(timed call, updates it runs): :func:`hystjax.tracing.trace` of an orbit-like field."""
    t = np.linspace(0.0, 40 * np.pi, n)
    h = jnp.asarray(0.3 * np.sin(t) + 0.05 * np.sin(7.3 * t))
    run = tracing.trace  # jitted
    jax.block_until_ready(run(model, h))
    return (lambda: run(model, h)), n


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--batch-steps", type=int, default=600)
    parser.add_argument("--rod-update", choices=["stage", "report"], default="stage")
    parser.add_argument("--rounds", type=int, default=3,
                        help="rounds of timing every model in turn; each figure is the best "
                        "round (default 3)")
    args = parser.parse_args(argv)
    prefer_cpu_flags()
    scenario = presets.build(presets.get("nwl"))
    print(f"nwl preset, {args.rod_update} coupling, {jax.devices()[0].platform}, float64; "
          f"best of {args.rounds} rounds, the models timed in turn in each")
    runs = {name: (one_trajectory(scenario, model, args.steps, args.rod_update),
                   batch(scenario, model, args.batch, args.batch_steps, args.rod_update),
                   rod_alone(model, 20_000))
            for name, model in models(scenario.params.spacecraft.rod_model).items()}
    best = {name: [math.inf] * 3 for name in runs}
    for _ in range(args.rounds):
        for name, calls in runs.items():
            for k, (call, _) in enumerate(calls):
                best[name][k] = min(best[name][k], best_of(call))
    rates = {name: [count / t for (_, count), t in zip(runs[name], best[name], strict=True)]
             for name in runs}
    base = rates["ge1964"]
    for name, (one, many, alone) in rates.items():
        print(f"{name:32s} one trajectory {one:9.0f} steps/s (cost x{base[0] / one:.2f}); "
              f"batch of {args.batch} {many:9.0f} member-steps/s (x{base[1] / many:.2f}); "
              f"rod alone {alone:9.0f} updates/s (x{base[2] / alone:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
