"""hystjax.integrate: the one driver behind simulate, the long-run losses and the sweep members.
Each keeping policy against the same run done another way: every sample against numpy's view of
simulate's observations, a run split in two and continued from its accumulator against one
run, a run stopped by num_valid against the same number of plain steps."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hystjax import integrate, simulator


class Problem(NamedTuple):
    params: simulator.SimParams
    config: simulator.SimConfig
    state: simulator.SimState


@pytest.fixture(scope="module")
def p(nwl):
    """nwl at dt 20 s, 3 steps per sample, from its initial state."""
    config = dataclasses.replace(nwl.config, dt=20.0, steps_per_save=3)
    return Problem(nwl.params, config, simulator.initial_state(nwl.params, config, **nwl.initial))


def _sample(params, config, state):
    return {"omega": state.omega, "t": state.t, "b": state.rods.b}


@pytest.mark.slow
def test_stack_keeps_every_sample_of_every_block(p):
    plan = integrate.Plan(3, 4, "block")
    final, out, _ = jax.jit(lambda s: integrate.run(p.params, p.config, s, plan, _sample,
                                                    integrate.Stack(4)))(p.state)
    ref_final, obs = jax.jit(lambda s: simulator.simulate(p.params, p.config, s, 12))(p.state)
    assert out["omega"].shape == (3, 4, 3) and out["b"].shape == (3, 4, 4)
    # observe reports the rates in deg/s
    np.testing.assert_allclose(np.rad2deg(out["omega"]).reshape(12, 3), obs["omega"], rtol=1e-12,
                               atol=1e-16)
    np.testing.assert_allclose(out["t"].ravel(), obs["t"], rtol=1e-15)
    np.testing.assert_allclose(out["t"].ravel(), p.config.dt * 3 * np.arange(1, 13), rtol=1e-15)
    np.testing.assert_allclose(final.omega, ref_final.omega, rtol=1e-12, atol=1e-18)


@pytest.mark.slow
@pytest.mark.parametrize("checkpoint", ["none", "two-level"])
def test_a_run_continued_from_its_accumulator_equals_one_run(checkpoint, p):
    """Two runs of 2 segments, the second starting from the first's state, accumulator and
    block index, give the 4 segments of one run."""
    red = integrate.SegmentReduction("max", 5)
    whole = integrate.Plan(4, 5, checkpoint)
    half = integrate.Plan(2, 5, checkpoint)
    final, out, _ = jax.jit(lambda s: integrate.run(p.params, p.config, s, whole, _sample, red))(p.state)

    def two(s):
        mid, first, acc = integrate.run(p.params, p.config, s, half, _sample, red)
        end, second, _ = integrate.run(p.params, p.config, mid, half, _sample, red, acc=acc,
                                       first_block=10)
        return end, jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), first, second)

    final2, out2 = jax.jit(two)(p.state)
    for key in out:
        np.testing.assert_allclose(out2[key], out[key], rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(final2.omega, final.omega, rtol=1e-13, atol=1e-18)


@pytest.mark.slow
def test_segment_reductions_are_numpys_of_the_stacked_samples(p):
    whole = integrate.Plan(4, 5, "block")

    def runs(s):
        return [integrate.run(p.params, p.config, s, whole, _sample, r)[1]
                for r in (integrate.Stack(5), integrate.SegmentReduction("max", 5),
                          integrate.SegmentReduction("mean", 5))]

    every, top, mean = jax.jit(runs)(p.state)
    np.testing.assert_allclose(top["omega"], np.max(np.asarray(every["omega"]), axis=1), rtol=1e-13)
    np.testing.assert_allclose(mean["b"], np.mean(np.asarray(every["b"]), axis=1), rtol=1e-12)


@pytest.mark.slow
def test_num_valid_stops_the_run_after_that_many_steps(p):
    plan = integrate.Plan(2, 5, "block")  # 30 steps
    final, out, _ = jax.jit(lambda s: integrate.run(p.params, p.config, s, plan, _sample,
                                                    integrate.Stack(5), num_valid=16))(p.state)
    ref = jax.jit(lambda s: simulator.advance(p.params, p.config, s, 16))(p.state)
    np.testing.assert_allclose(final.omega, ref.omega, rtol=1e-12, atol=1e-18)
    assert float(final.t) == pytest.approx(16 * p.config.dt)
    t = np.asarray(out["t"]).ravel()  # samples after the last valid step repeat its state
    np.testing.assert_allclose(t, np.minimum(p.config.dt * 3 * np.arange(1, 11), 16 * p.config.dt))


def test_bad_settings_are_refused_with_their_name():
    with pytest.raises(ValueError, match="reduce must be one of"):
        integrate.SegmentReduction("median", 3)
    with pytest.raises(ValueError, match="blocks_per_segment must be a positive integer"):
        integrate.Plan(2, 0)
    with pytest.raises(ValueError, match="checkpoint must be one of"):
        integrate.Plan(2, 3, "segment")
