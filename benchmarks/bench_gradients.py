"""Gradients through long runs: reverse-mode memory against the number of steps, and forward vs
gradient cost per step. Prints its figures (nothing is asserted).

    python benchmarks/bench_gradients.py [--steps 12000,120000,1200000] [--run-steps 24000]

The quetzal1 preset (1U CubeSat, two rods, 128-entry reversal stacks) at dt = 0.5 s; a week is
1.2 M steps. The loss is the sum of squares of the per-segment envelope of |omega| (deg/s), a
function of a factor on the rods' moment constant. Variants:

* ``simulate, all saves``: :func:`hystjax.simulator.simulate` with ``steps_per_save = 1`` (every
  step observed and returned; its checkpoint covers one step), the envelope taken afterwards;
* ``no checkpoint``: :func:`hystjax.longrun.reduce_segments` with ``checkpoint="none"``;
* ``one-level``: each block of 20 steps checkpointed (``"block"``; what ``simulate`` does with
  ``steps_per_save = 20``);
* ``two-level``: blocks and segments checkpointed (``"two-level"``, S ~ B ~ sqrt(N / 20)).

Beside each variant's times it prints the kernels XLA runs per pass of the largest loop body of
the compiled forward run and of the compiled gradient (:func:`timing.loop_kernels`): on the CPU
a kernel's launch, not its few dozen floating-point operations, sets its cost, so the ratio of
the two counts bounds how close the gradient can come to the forward run.

Memory is XLA's plan for the compiled gradient (``memory_analysis()``: temp bytes), so the
week-long gradient is measured without running it; the shorter run is timed.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import numpy as np

from hystjax import longrun, presets, simulator
from hystjax.xla_cpu import prefer_cpu_flags

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import best_of, loop_kernels

K = 20  # steps per block


def _setup():
    params, config, initial, _ = presets.build(presets.get("quetzal1"))
    return params, dataclasses.replace(config, dt=0.5, steps_per_save=K), initial


def _scaled(params, s):
    """Rod factor s, or (rod, magnet, inertia) factors when s has three elements."""
    sc = params.spacecraft
    s = jnp.asarray(s)
    rod, magnet, inertia = (s[0], s[1], s[2]) if s.ndim == 1 else (s, 1.0, 1.0)
    return dataclasses.replace(params, spacecraft=dataclasses.replace(
        sc, rod_moment_per_gauss=sc.rod_moment_per_gauss * rod,
        residual_moment=sc.residual_moment * magnet, inertia=sc.inertia * inertia))


def loss_fn(variant: str, n_steps: int):
    """The loss as a function of the rod factor, and the exact number of steps it runs."""
    params, config, initial = _setup()
    plan = longrun.plan_for(n_steps, config, checkpoint={"none": "none", "block": "block"}.get(variant, "two-level"))
    n = plan.num_steps(config)
    if variant == "simulate":
        cfg1 = dataclasses.replace(config, steps_per_save=1)

        def loss(s):
            p = _scaled(params, s)
            _, obs = simulator.simulate(p, cfg1, simulator.initial_state(p, cfg1, **initial), n)
            env = jnp.abs(obs["omega"]).reshape(plan.num_segments, -1, 3).max(axis=1)
            return jnp.sum(env**2)
    else:
        def loss(s):
            p = _scaled(params, s)
            _, env = longrun.envelope(p, config, simulator.initial_state(p, config, **initial), plan)
            return jnp.sum(env**2)
    return loss, n, plan


VARIANTS = {"simulate": "simulate, all saves", "none": "no checkpoint", "block": "one-level (20-step blocks)",
            "two-level": "two-level"}


def _time(fn, *args, repeat=2):
    jax.block_until_ready(fn(*args))
    return best_of(fn, *args, repeats=repeat)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", default="12000,120000,1200000",
                        help="step counts for the memory table (comma-separated)")
    parser.add_argument("--run-steps", type=int, default=24000, help="steps of the timed runs")
    args = parser.parse_args()
    prefer_cpu_flags()  # as the hystjax command does (hystjax.xla_cpu)
    steps = [int(x) for x in args.steps.split(",")]
    print(f"jax {jax.__version__} on {jax.devices()[0].platform} ({jax.device_count()} device(s)), float64; "
          f"quetzal1, dt 0.5 s, {K}-step blocks (a week = 1 209 600 steps)")
    print("\nreverse-mode gradient memory (XLA temp bytes of the compiled program, not run):")
    print(f"{'variant':28s} " + " ".join(f"{f'N={n:,d}':>16s}" for n in steps) + "   growth per 10x N")
    for key, label in VARIANTS.items():
        row = []
        for n in steps:
            loss, n_exact, _ = loss_fn(key, n)
            row.append(longrun.compiled_memory(jax.grad(loss), 1.0)["temp_bytes"])
        growth = (row[-1] / row[0]) ** (1.0 / max(np.log10(steps[-1] / steps[0]), 1e-9))
        print(f"{label:28s} " + " ".join(f"{b / 2**20:13.2f} MiB" for b in row) + f"   x{growth:5.2f}",
              flush=True)
    week = loss_fn("two-level", 1_209_600)
    mem = longrun.compiled_memory(jax.grad(week[0]), 1.0)["temp_bytes"]
    print(f"two-level, one week ({week[1]:,d} steps, plan {week[2].num_segments} x "
          f"{week[2].blocks_per_segment} x {K}): {mem / 2**20:.2f} MiB")

    n_run = args.run_steps
    print(f"\ncost per step, timed over {n_run:,d} steps (best of 2, after compiling):")
    print(f"{'variant':28s} {'forward':>12s} {'reverse grad':>14s} {'ratio':>7s}   kernels per loop pass "
          "(forward, gradient)")
    forward = None
    for key, label in VARIANTS.items():
        loss, n_exact, _ = loss_fn(key, n_run)
        fc = jax.jit(loss).lower(1.0).compile()
        gc = jax.jit(jax.grad(loss)).lower(1.0).compile()
        f, g = _time(fc, 1.0), _time(gc, 1.0)
        forward = forward or f
        print(f"{label:28s} {f / n_exact * 1e6:9.2f} us {g / n_exact * 1e6:11.2f} us {g / f:7.2f}   "
              f"{loop_kernels(fc)}, {loop_kernels(gc)}", flush=True)
    loss, n_exact, _ = loss_fn("two-level", n_run)
    jvp = _time(jax.jit(lambda s: jax.jvp(loss, (s,), (1.0,))), 1.0)
    jac3 = _time(jax.jit(jax.jacfwd(loss)), jnp.ones(3))
    print(f"{'forward mode, 1 tangent':28s} {'':12s} {jvp / n_exact * 1e6:11.2f} us {jvp / forward:7.2f}")
    print(f"{'forward mode, 3 tangents':28s} {'':12s} {jac3 / n_exact * 1e6:11.2f} us {jac3 / forward:7.2f}")
    print(f"(ratios against the plain forward run of '{VARIANTS['simulate']}'; a week's forward run at "
          f"this speed: {forward / n_exact * 1_209_600:.0f} s)")


if __name__ == "__main__":
    main()
