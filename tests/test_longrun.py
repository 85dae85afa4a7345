"""hystjax.longrun: the segment/block reduction driver against the plain simulator, gradients of
a long-run loss against central differences, forward mode against reverse mode, and the
reverse-mode memory of the two-level checkpointing."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import scenario

from hystjax import longrun, simulator


def _nwl(dt, steps_per_save, **kw):
    nwl = scenario("nwl")
    config = dataclasses.replace(nwl.config, dt=dt, steps_per_save=steps_per_save, **kw)
    return nwl.params, config, nwl.initial


def _both(params, config, state):
    return {"rates": longrun.sample_abs_rates_deg(params, config, state),
            "off_vertical": longrun.sample_off_vertical_deg(params, config, state),
            "ke": 0.5 * state.omega @ params.spacecraft.inertia @ state.omega}


@pytest.mark.slow
def test_driver_equals_plain_simulator():
    params, config, initial = _nwl(20.0, 3)
    plan = longrun.Plan(num_segments=4, blocks_per_segment=10)
    state = simulator.initial_state(params, config, **initial)
    final, env = jax.jit(lambda s: longrun.reduce_segments(params, config, s, plan, _both, "max"))(state)
    _, mean = jax.jit(lambda s: longrun.reduce_segments(params, config, s, plan, _both, "mean"))(state)
    ref_final, obs = jax.jit(lambda s: simulator.simulate(params, config, s, 40))(state)
    rates = np.abs(np.asarray(obs["omega"])).reshape(4, 10, 3)
    off = np.asarray(obs["off_vertical"]).reshape(4, 10)
    ke = np.asarray(obs["kinetic_energy"]).reshape(4, 10)
    np.testing.assert_allclose(env["rates"], rates.max(axis=1), rtol=1e-12)
    np.testing.assert_allclose(env["off_vertical"], off.max(axis=1), rtol=1e-10)
    np.testing.assert_allclose(env["ke"], ke.max(axis=1), rtol=1e-12)
    np.testing.assert_allclose(mean["ke"], ke.mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(final.omega, ref_final.omega, rtol=1e-12)
    assert plan.num_steps(config) == 120 and plan.segment_seconds(config) == 600.0
    # the envelope moves: the libration decays from its 20/30 deg release
    assert np.ptp(np.asarray(env["off_vertical"])) > 1.0


#: A long-ish run for the gradient checks: the quetzal1 CubeSat tumbling at 25 deg/s per axis,
#: 20 segments x 100 blocks x 10 steps of 0.5 s = 20 000 steps, 1e4 s, 1.8 orbits.
LONG_PLAN = longrun.Plan(num_segments=20, blocks_per_segment=100)


def _mean_square_rates(params, config, state):
    return jnp.sum(longrun.sample_abs_rates_deg(params, config, state) ** 2)


def _long_loss(x):
    """Mean over the run of |omega|^2 (deg^2/s^2, per-segment means of block samples) as a
    function of the log of a factor on the rods' moment constant (x[0]) and on the magnet's
    moment (x[1]). (The per-segment *max* of a tumbling body's rates is differentiable too, but
    its kinks between samples make central differences converge only below 1e-7.)"""
    qz = scenario("quetzal1")
    params, initial = qz.params, qz.initial
    sc = params.spacecraft
    sc = dataclasses.replace(sc, rod_moment_per_gauss=sc.rod_moment_per_gauss * jnp.exp(x[0]),
                             residual_moment=sc.residual_moment * jnp.exp(x[1]))
    params = dataclasses.replace(params, spacecraft=sc)
    config = dataclasses.replace(qz.config, dt=0.5, steps_per_save=10)
    state = simulator.initial_state(params, config, **initial)
    _, seg = longrun.reduce_segments(params, config, state, LONG_PLAN, _mean_square_rates, "mean")
    return jnp.mean(seg)


@pytest.mark.slow
def test_long_run_gradient_matches_central_differences_and_forward_mode():
    x = jnp.zeros(2)
    value, grad = jax.jit(jax.value_and_grad(_long_loss))(x)
    f = jax.jit(_long_loss)
    assert float(f(x)) == pytest.approx(float(value), rel=1e-13)
    h = 1e-7
    fd = np.array([(f(x.at[i].add(h)) - f(x.at[i].add(-h))) / (2 * h) for i in range(2)])
    print(f"\nloss {float(value):.6f} deg^2/s^2, grad {np.asarray(grad)}, central differences {fd}")
    # measured: grad (-164.0659, -57.7178), relative differences 7e-8 and 5e-7
    assert np.all(np.abs(np.asarray(grad)) > 10.0)  # a real dependence, not a zero gradient
    np.testing.assert_allclose(np.asarray(grad), fd, rtol=1e-4)
    # forward mode: jax.value_and_grad of the wrapper runs value_and_jacfwd (one jvp per element)
    v_fwd, g_fwd = jax.jit(jax.value_and_grad(longrun.forward_mode(_long_loss)))(x)
    np.testing.assert_allclose(float(v_fwd), float(value), rtol=1e-13)
    np.testing.assert_allclose(np.asarray(g_fwd), np.asarray(grad), rtol=1e-9)


@pytest.mark.slow
def test_two_level_memory_grows_like_sqrt_of_steps():
    # the layout matters, not what a step computes: gravity gradient only keeps compiles short
    params, config, initial = _nwl(10.0, 10, magnetic=False)

    def loss_for(plan):
        def loss(rates):
            s = simulator.initial_state(params, config, **{**initial, "rates_orbital": rates})
            _, env = longrun.envelope(params, config, s, plan, "rates")
            return jnp.sum(env**2)
        return jax.grad(loss)

    temp = {}
    for n in (10_000, 1_000_000):
        for ck in ("block", "two-level"):
            plan = longrun.plan_for(n, config, checkpoint=ck)
            assert plan.num_steps(config) >= n
            temp[n, ck] = longrun.compiled_memory(loss_for(plan), jnp.zeros(3))["temp_bytes"]
    print("\n" + ", ".join(f"N={n} {ck}: {b / 2**20:.2f} MiB" for (n, ck), b in temp.items()))
    block_ratio = temp[1_000_000, "block"] / temp[10_000, "block"]
    two_ratio = temp[1_000_000, "two-level"] / temp[10_000, "two-level"]
    # 100 x the steps: one state per block grows ~100x; two levels grow ~sqrt(100) = 10x
    assert block_ratio > 50.0
    assert two_ratio < 15.0
    assert temp[1_000_000, "two-level"] < 0.05 * temp[1_000_000, "block"]


@pytest.mark.slow
def test_plan_and_driver_reject_bad_settings():
    with pytest.raises(ValueError, match="num_segments"):
        longrun.Plan(0, 3)
    with pytest.raises(ValueError, match="checkpoint"):
        longrun.Plan(2, 3, checkpoint="three-level")
    params, config, initial = _nwl(20.0, 3)
    state = simulator.initial_state(params, config, **initial)
    with pytest.raises(ValueError, match="reduce"):
        longrun.reduce_segments(params, config, state, longrun.Plan(1, 1), reduce="median")
    with pytest.raises(ValueError, match="quantity"):
        longrun.envelope(params, config, state, longrun.Plan(1, 1), "pitch")
    plan = longrun.plan_for(1_000, config)
    assert plan.num_steps(config) >= 1_000 and plan.num_segments * plan.blocks_per_segment < 400
