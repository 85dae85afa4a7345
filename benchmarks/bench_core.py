"""The integration core against a compiled scalar loop of the same step, side by side in one run.
Prints its figures; asserts nothing about timings.

    python benchmarks/bench_core.py [--steps 60000] [--batches 1,16,256,1024,4096]
                                    [--batch-steps 600] [--threads 1,2] [--rod-update stage]

Needs the ``bench`` extra (numba). The physics on both sides is :func:`hystjax.simulator.step`
on the nwl preset: circular orbit, tilted rotating dipole (IGRF's degree-1 terms), full inertia
tensor, gravity gradient, four GE rods on the shipped table, RK4, the chosen rod coupling. The
reference is ``benchmarks/reference_numba.py`` (numba ``@njit``), which a user would write
instead of the JAX code; it is first checked against the project (largest relative difference
of omega, q, rod B and work after 1000 steps, must be below 1e-9; the script stops otherwise).

Figures, all float64 on this process's CPU devices:

1. one trajectory: ``jax.jit`` of :func:`hystjax.simulator.simulate` (one save per 100 steps,
   so ``observe`` costs 1 % of a step) against ``reference_numba.run``: compile time, steps/s,
   and XLA's FLOPs per step from the cost analysis of :func:`hystjax.simulator.advance` over
   one step (which counts the environment at three times; a longer block needs two per step),
   and the kernels XLA runs per step of the compiled loop with the time per kernel;
2. a batch: ``jax.vmap`` of the same simulate over members released at different pitch angles,
   member-steps/s against the batch size, each member reading its own time from its state and
   ("shared") with the common start time passed as ``start_time``, which computes the
   environment once for all members; against ``reference_numba.run_batch`` (``numba.prange``
   over members) on each thread count. The batch runs with ``SimConfig.rod_branching`` False,
   as the sweep does (under ``vmap`` the full rod path alone is cheaper);
3. the ratio of each JAX figure to the best numba figure at the same size.

XLA's CPU settings of :mod:`hystjax.xla_cpu` (the sequential schedule, the elemental emitter) are
selected first, as the ``hystjax`` command does; ``--xla-defaults`` keeps XLA's defaults to
compare.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp

from hystjax import presets, simulator
from hystjax.xla_cpu import prefer_cpu_flags

sys.path.insert(0, str(Path(__file__).resolve().parent))
try:
    import numba
    import reference_numba as ref
    from timing import best_of, loop_kernels
except ImportError as exc:  # the bench extra is optional
    raise SystemExit(f"bench_core.py needs numba: pip install -e '.[bench]' ({exc})") from None

SAVE_EVERY = 100  # steps per saved observation


def _step_flops(fn, *args) -> float:
    """XLA's FLOP count of ``fn(*args)`` compiled (one step: a loop's body is counted once, so
    the count of a whole run would say nothing)."""
    cost = jax.jit(fn).lower(*args).compile().cost_analysis()
    if isinstance(cost, (list, tuple)):
        cost = cost[0] if cost else {}
    return float((cost or {}).get("flops", math.nan))


def _problem(rod_update: str):
    params, config, initial, _ = presets.build(presets.get("nwl"))
    config = simulator.SimConfig(dt=config.dt, steps_per_save=SAVE_EVERY, field="dipole",
                                 rod_update=rod_update, capacity=config.capacity)
    return params, config, initial


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=60_000, help="one trajectory's steps")
    parser.add_argument("--batches", default="1,16,256,1024,4096")
    parser.add_argument("--batch-steps", type=int, default=600, help="steps per member")
    parser.add_argument("--threads", default="1,2", help="numba thread counts")
    parser.add_argument("--rod-update", default="stage", choices=("stage", "report"))
    parser.add_argument("--xla-defaults", action="store_true",
                        help="keep XLA's default CPU settings (see hystjax.xla_cpu)")
    args = parser.parse_args()
    if not args.xla_defaults:
        prefer_cpu_flags()  # as the hystjax command does, before the first computation
    batches = [int(b) for b in args.batches.split(",")]
    threads = [int(t) for t in args.threads.split(",")]
    steps = max(SAVE_EVERY, args.steps // SAVE_EVERY * SAVE_EVERY)
    batch_steps = max(SAVE_EVERY, args.batch_steps // SAVE_EVERY * SAVE_EVERY)
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; jax {jax.__version__} "
          f"({jax.device_count()} {jax.devices()[0].platform} device(s)), numba {numba.__version__} "
          f"(fastmath={'contract' if ref.CONTRACT else 'off'}); float64; nwl, dipole, "
          f"rod_update {args.rod_update!r}; XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}")

    params, config, initial = _problem(args.rod_update)
    s0 = jax.jit(simulator.initial_state, static_argnums=1)(params, config, **initial)
    prepared = ref.prepare(params, config, s0)
    t0 = time.perf_counter()
    ref.run(prepared, 1)
    numba_compile = time.perf_counter() - t0
    agreement = ref.check("nwl", args.rod_update, 1000)
    worst = max(agreement[k] for k in ("omega", "q", "rod_b", "work"))
    print(f"agreement after 1000 steps: largest relative difference {worst:.1e} "
          f"({'below' if worst < 1e-9 else 'NOT below'} 1e-9)")
    if not worst < 1e-9:
        raise SystemExit("the numba reference does not reproduce the project's step; no speed figure")

    # 1. one trajectory
    one = jax.jit(lambda p, s: simulator.simulate(p, config, s, steps // SAVE_EVERY)[0])
    t0 = time.perf_counter()
    compiled = one.lower(params, s0).compile()
    compile_s = time.perf_counter() - t0
    flops = _step_flops(lambda p, s: simulator.advance(p, config, s, 1), params, s0)
    kernels = loop_kernels(compiled)
    jax_one = steps / best_of(compiled, params, s0)
    numba_one = steps / best_of(ref.run, prepared, steps)
    print(f"\none trajectory, {steps:,d} steps:")
    print(f"  hystjax  compile {compile_s:5.1f} s  {jax_one:12,.0f} steps/s   XLA {flops:,.0f} FLOP/step, "
          f"{kernels} kernels/step ({1e9 / jax_one / max(kernels, 1):.0f} ns each)")
    print(f"  numba    compile {numba_compile:5.1f} s  {numba_one:12,.0f} steps/s")
    print(f"  hystjax / numba: {jax_one / numba_one:.3f}")

    # 2. batches
    print(f"\nbatch, {batch_steps:,d} steps per member (member-steps/s; 'shared': the members' "
          "common start time passed outside the state, as a sweep can):")
    head = f"  {'members':>8s} {'hystjax':>12s} {'shared':>12s} {'compile':>8s} {'FLOP/m-step':>12s}"
    head += "".join(f" {f'numba {t} thr':>13s}" for t in threads) + f" {'ratio':>7s} {'shared':>7s}"
    print(head)
    compiled_batch_ref = False
    config = dataclasses.replace(config, rod_branching=False)  # vmapped members (SimConfig)
    for n in batches:
        pitches = jnp.linspace(-0.6, 0.6, n)
        states = jax.jit(jax.vmap(lambda p: simulator.initial_state(
            params, config, roll=0.2, pitch=p)))(pitches)
        rates_jax = []
        for start in (None, 0.0):
            many = jax.jit(jax.vmap(lambda s, start=start: simulator.simulate(
                params, config, s, batch_steps // SAVE_EVERY, start_time=start)[0]))
            t0 = time.perf_counter()
            cm = many.lower(states).compile()
            cb = time.perf_counter() - t0
            rates_jax.append(n * batch_steps / best_of(cm, states))
        fb = _step_flops(jax.vmap(lambda s: simulator.advance(params, config, s, 1)), states) / n
        batch = ref.prepare_batch(params, config, states)
        if not compiled_batch_ref:
            ref.run_batch(batch, 1)
            compiled_batch_ref = True
        rates = []
        for t in threads:
            numba.set_num_threads(t)
            rates.append(n * batch_steps / best_of(ref.run_batch, batch, batch_steps))
        line = f"  {n:8d} {rates_jax[0]:12,.0f} {rates_jax[1]:12,.0f} {cb:7.1f}s {fb:12,.0f}"
        line += "".join(f" {r:13,.0f}" for r in rates)
        line += f" {rates_jax[0] / max(rates):7.3f} {rates_jax[1] / max(rates):7.3f}"
        print(line)
    print("\nratio: hystjax / the best numba thread count at the same size")


if __name__ == "__main__":
    main()
