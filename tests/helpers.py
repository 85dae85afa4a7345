"""Test helpers shared across the suite: the presets built once, pytree comparison, a circular
orbit and its gravity-gradient Jacobi integral, a count of XLA compilations, random field
histories inside a major loop."""

from __future__ import annotations

import dataclasses
import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np

from hystjax import attitude, presets, simulator
from hystjax import orbit as orbit_mod


@functools.cache
def scenario(name: str) -> presets.Scenario:
    """The preset ``name`` as :func:`hystjax.presets.build` makes it, built on first use and then
    shared by every test of the session (its arrays are immutable). The conftest fixtures
    ``nwl`` and ``quetzal1`` return these. Built eagerly even when first called inside a traced
    function (a loss that builds its preset), so the cache never holds a tracer, whichever test
    of the session comes first."""
    with jax.ensure_compile_time_eval():
        return presets.build(presets.get(name))


def assert_tree_allclose(actual, desired, *, rtol: float = 0.0, atol: float = 0.0,
                         atol_of_max: float = 0.0, exact: bool = False) -> None:
    """Two pytrees have the same structure and every pair of leaves agrees: bit for bit with
    ``exact``, else within ``rtol`` relative plus an absolute tolerance of ``atol`` and
    ``atol_of_max`` times the largest magnitude of the desired leaf (for leaves whose small
    entries are rounding noise on a large scale). The message names the leaf's path."""
    a_leaves, a_def = jax.tree_util.tree_flatten_with_path(actual)
    d_leaves, d_def = jax.tree_util.tree_flatten_with_path(desired)
    assert a_def == d_def, f"tree structures differ: {a_def} vs {d_def}"
    for (path, a), (_, d) in zip(a_leaves, d_leaves, strict=True):
        a, d = np.asarray(a), np.asarray(d)
        where = jax.tree_util.keystr(path) or "leaf"
        if exact:
            np.testing.assert_array_equal(a, d, err_msg=where)
            continue
        scale = float(np.max(np.abs(d))) if d.size else 0.0
        np.testing.assert_allclose(a, d, rtol=rtol, atol=atol + atol_of_max * scale, err_msg=where)


def circular_orbit(altitude_km=700.0, inclination_deg=60.0, **kwargs):
    """A circular Keplerian orbit with a fixed node (e = 0 exactly, no precession)."""
    orbit = orbit_mod.Orbit.from_altitudes(altitude_km, altitude_km, inclination_deg, **kwargs)
    return dataclasses.replace(orbit, eccentricity=jnp.asarray(0.0), raan_rate=jnp.asarray(0.0))


def jacobi_of_state(params, config, state):
    """Gravity-gradient Jacobi integral (J) of a state in a circular orbit:
    1/2 wr.I.wr + 3/2 n^2 r.I.r - 1/2 n^2 nh.I.nh, wr = omega - orbit rate (body axes)."""
    inertia = params.spacecraft.inertia
    n = params.orbit.mean_motion
    env = simulator.environment(params, config, state.t)
    c_bi = attitude.dcm(state.q)
    r_hat = c_bi @ (env.r_eci / jnp.linalg.norm(env.r_eci))
    h = jnp.cross(env.r_eci, env.v_eci)
    n_hat = c_bi @ (h / jnp.linalg.norm(h))
    w_rel = state.omega - n * n_hat
    return (0.5 * w_rel @ inertia @ w_rel + 1.5 * n**2 * r_hat @ inertia @ r_hat
            - 0.5 * n**2 * n_hat @ inertia @ n_hat)


def energy_balance(scenario: presets.Scenario, rod_model, orbits: float = 3.0):
    """The scenario's satellite with ``rod_model`` on its rods, in a circular orbit, run for
    ``orbits`` at dt 20 s: (magnetic work, change of the Jacobi integral), J. The two are equal
    for any rod model (the simulator's energy balance)."""
    sc = dataclasses.replace(scenario.params.spacecraft, rod_model=rod_model)
    params = dataclasses.replace(scenario.params, spacecraft=sc, orbit=circular_orbit())
    config = dataclasses.replace(scenario.config, dt=20.0, steps_per_save=10)
    state = simulator.initial_state(params, config, **scenario.initial)
    saves = round(orbits * float(params.orbit.period) / (config.dt * config.steps_per_save))
    final, _ = jax.jit(simulator.simulate, static_argnums=(1, 3))(params, config, state, saves)
    delta_j = jacobi_of_state(params, config, final) - jacobi_of_state(params, config, state)
    return float(final.work), float(delta_j)


def preisach_at_scale(h_tip: float, b_tip: float, nodes: int = 21):
    """A Preisach rod model (no demagnetisation) with the surrogate's Everett function
    (fitting.surrogate, its 8 kG loop) on a grid of half-width ``h_tip`` (Oe), its J scaled so
    the tip's B is ``b_tip`` (G): a Preisach rod at the scale of a given table."""
    from fitting.surrogate import PreisachModel
    from hystjax.preisach import Preisach, everett_table

    sm, h_m = PreisachModel(), 0.285

    def everett(alpha, beta):
        a, b = alpha * h_m / h_tip, beta * h_m / h_tip
        return sm.everett(a, b) + 0.5 * (sm.reversible(a) - a - sm.reversible(b) + b)

    e = everett_table(everett, h_tip, nodes)
    return Preisach.create(e * (b_tip - h_tip) / e[-1, 0], h_tip)


class CompileCounter:
    """Counts XLA compilations while it is active (``with CompileCounter() as c: ...``, then
    ``c.count``), from JAX's monitoring event for each backend compile; a program found in
    JAX's caches is not counted."""

    EVENT = "/jax/core/compile/backend_compile_duration"

    def __init__(self):
        self.count = 0

    def _listener(self, event, duration, **kwargs):
        if event == self.EVENT:
            self.count += 1

    def __enter__(self):
        jax.monitoring.register_event_duration_secs_listener(self._listener)
        return self

    def __exit__(self, *exc):
        jax.monitoring.unregister_event_duration_listener(self._listener)
        return False


def random_histories(h_tip: float, count: int, *, seed: int = 7, turns: int = 12, samples: int = 40):
    """``count`` applied-field histories (Oe), each from the negative tip ``-h_tip`` through
    ``turns`` random turning points within 0.95 of the tip, ``samples`` evenly spaced fields per
    leg: an array (count, turns * samples)."""
    rng = np.random.default_rng(seed)
    paths = []
    for _ in range(count):
        pts = np.concatenate([[-h_tip], rng.uniform(-0.95, 0.95, turns) * h_tip])
        paths.append(np.concatenate([np.linspace(a, b, samples, endpoint=False)
                                     for a, b in itertools.pairwise(pts)]))
    return np.stack(paths)
