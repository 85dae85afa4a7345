"""Simulator throughput and compile time, and the wall time of the default ``hystjax simulate``.
Prints its figures.

    python benchmarks/bench_simulator.py [--steps N] [--batch B] [--batch-steps M] [--xla-defaults]

For the nwl preset (4 rods) with the dipole and with IGRF-14 (degree 13): simulated RK4 steps per
second for one trajectory and for a vmapped batch of B trajectories, the compile time of each;
for quetzal1 (2 rods, its box moved 1 cm off the centre of mass) the same with the surface
torques off, with solar pressure, with the aerodynamic torque and with both; and (unless --no-cli) the wall time of ``hystjax simulate`` with no arguments, cold (no
compilation cache) and warm. XLA's CPU settings of :mod:`hystjax.xla_cpu` (the sequential
schedule, the elemental emitter) are selected first, as the ``hystjax`` command does;
``--xla-defaults`` keeps XLA's defaults.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import jax

jax.config.update("jax_enable_x64", True)

import dataclasses  # noqa: E402

import jax.numpy as jnp  # noqa: E402

from hystjax import presets, simulator, surface  # noqa: E402
from hystjax.xla_cpu import prefer_cpu_flags  # noqa: E402


def _bench(fn, *args):
    t0 = time.perf_counter()
    compiled = fn.lower(*args).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(*args))
    runs = []
    for _ in range(3):  # the best of three: the machine's other work only slows a run
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        runs.append(time.perf_counter() - t0)
    return compile_s, min(runs)


def _surface_torques(args) -> None:
    """quetzal1 with its box 1 cm off the centre of mass: one trajectory and a batch, with the
    surface torques off and on."""
    params, config, initial, _ = presets.build(presets.get("quetzal1"))
    sc = dataclasses.replace(params.spacecraft, facets=surface.box((0.1, 0.1, 0.1135),
                                                                   offset_m=(0.0, 0.0, 0.01)))
    params = dataclasses.replace(params, spacecraft=sc)
    base = None
    for srp, aero in ((False, False), (True, False), (False, True), (True, True)):
        cfg = dataclasses.replace(config, steps_per_save=10, solar_pressure=srp, aerodynamic=aero)
        s0 = jax.jit(simulator.initial_state, static_argnums=1)(params, cfg, **initial)
        one = jax.jit(lambda p, s, cfg=cfg: simulator.simulate(p, cfg, s, args.steps // 10))
        c1, r1 = _bench(one, params, s0)
        rates = jnp.linspace(-0.4, 0.4, args.batch)[:, None] * jnp.ones(3)
        states = jax.vmap(lambda w, cfg=cfg: simulator.initial_state(
            params, cfg, rates_orbital=w))(rates)
        cfg_b = dataclasses.replace(cfg, rod_branching=False)
        many = jax.jit(jax.vmap(lambda s, cfg=cfg_b: simulator.simulate(
            params, cfg, s, args.batch_steps // 10)))
        cb, rb = _bench(many, states)
        one_rate, many_rate = args.steps / r1, args.batch * args.batch_steps / rb
        base = base or (one_rate, many_rate)
        label = {(False, False): "none", (True, False): "solar pressure", (False, True): "aero",
                 (True, True): "aero + solar pressure"}[(srp, aero)]
        print(f"quetzal1 surface torques {label:22s} one trajectory {one_rate:9,.0f} steps/s "
              f"(x{base[0] / one_rate:4.2f} slower, compile {c1:5.2f} s); batch {args.batch} "
              f"{many_rate:10,.0f} trajectory-steps/s (x{base[1] / many_rate:4.2f} slower, compile "
              f"{cb:5.2f} s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=12000)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--batch-steps", type=int, default=600)
    parser.add_argument("--no-cli", action="store_true")
    parser.add_argument("--xla-defaults", action="store_true",
                        help="keep XLA's default CPU settings (see hystjax.xla_cpu)")
    args = parser.parse_args()
    if not args.xla_defaults:
        prefer_cpu_flags()  # as the hystjax command does, before the first computation
    print(f"jax {jax.__version__} on {jax.devices()[0].platform} ({jax.device_count()} device(s)), float64")
    for field in ("dipole", "igrf"):
        params, config, initial, _ = presets.build(presets.get("nwl"))
        config = simulator.SimConfig(dt=config.dt, steps_per_save=10, field=field)
        s0 = jax.jit(simulator.initial_state, static_argnums=1)(params, config, **initial)
        one = jax.jit(lambda p, s: simulator.simulate(p, config, s, args.steps // 10))
        c1, r1 = _bench(one, params, s0)
        print(f"{field:6s} one trajectory: {args.steps:>7,d} steps  compile {c1:6.2f} s  run {r1:7.3f} s  "
              f"{args.steps / r1:10,.0f} steps/s")
        pitches = jnp.linspace(-0.6, 0.6, args.batch)
        states = jax.vmap(lambda p: simulator.initial_state(params, config, roll=0.2, pitch=p))(pitches)
        many = jax.jit(jax.vmap(lambda s: simulator.simulate(params, config, s, args.batch_steps // 10),
                                in_axes=0))
        cb, rb = _bench(many, states)
        total = args.batch * args.batch_steps
        print(f"{field:6s} batch {args.batch:>5d} x {args.batch_steps:,d} steps  compile {cb:6.2f} s  "
              f"run {rb:7.3f} s  {total / rb:10,.0f} trajectory-steps/s")
    _surface_torques(args)
    # reverse-mode memory: fixed number of steps, more or fewer saves (checkpointed inner block)
    params, config, initial, _ = presets.build(presets.get("nwl"))
    total = 2400
    for k in (1, 10, 100):
        cfg = simulator.SimConfig(dt=config.dt, steps_per_save=k)

        def loss(rates, cfg=cfg, k=k):
            s = simulator.initial_state(params, cfg, **{**initial, "rates_orbital": rates})
            final, _ = simulator.simulate(params, cfg, s, total // k)
            return jnp.sum(final.omega**2)

        compiled = jax.jit(jax.grad(loss)).lower(jnp.zeros(3)).compile()
        mem = compiled.memory_analysis()
        temp = getattr(mem, "temp_size_in_bytes", float("nan")) if mem is not None else float("nan")
        print(f"grad over {total} steps, {total // k:>5d} saves of {k:>3d} steps: "
              f"temp memory {temp / 2**20:8.2f} MiB")
    if not args.no_cli:
        with tempfile.TemporaryDirectory() as tmp:
            exe = [sys.executable, "-m", "hystjax.cli", "simulate", "--no-progress", "--out", tmp]
            for label, env in (("cold", {"HYSTJAX_NO_CACHE": "1"}), ("warm", {"XDG_CACHE_HOME": tmp})):
                if label == "warm":  # fill the cache first
                    subprocess.run(exe, env={**os.environ, **env}, check=True, capture_output=True)
                t0 = time.perf_counter()
                subprocess.run(exe, env={**os.environ, **env}, check=True, capture_output=True)
                print(f"hystjax simulate (defaults, {label} compile cache): {time.perf_counter() - t0:6.1f} s wall")


if __name__ == "__main__":
    main()
