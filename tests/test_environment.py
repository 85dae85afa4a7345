"""The planned environment (hystjax.environment) against the orbit and field modules it
rearranges, and the block integrator (simulator.advance) against repeated steps.

The expected values come from the modules each formula was taken from, evaluated the long way:
:func:`hystjax.orbit.state_eci` (the full perifocal-to-ECI rotation at every time),
:func:`hystjax.orbit.eci_to_ecef_matrix` (the 1982 sidereal-time expression at every time) and
:func:`hystjax.geomag.dipole_field_ecef` (the IGRF coefficients interpolated at every time).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hystjax import environment as env_mod
from hystjax import geomag, orbit, presets, simulator, vec3


def _long_way(o: orbit.Orbit, t):
    """Position (m), velocity (m/s) and dipole field (T), ECI, from the orbit and geomag modules."""
    r, v = orbit.state_eci(o, t)
    c_ei = orbit.eci_to_ecef_matrix(o, t)
    year = orbit.decimal_year(o.epoch + t / 86400.0)
    b = c_ei.T @ geomag.dipole_field_ecef((c_ei @ r) * 1e-3, year) * 1e-9
    return r, v, b, c_ei


def _eccentric_orbit(epoch):
    return orbit.Orbit.from_apsides(7.9e6, 6.9e6, 63.4, raan_deg=40.0, arg_perigee_deg=-70.0,
                                    true_anomaly_deg=25.0, epoch=epoch)


@pytest.mark.parametrize("epoch", ["2019-09-01T00:00:00", "1964-06-01T00:00:00",
                                   "2026-03-01T00:00:00"])
def test_planned_environment_is_the_orbit_and_dipole_field_evaluated_the_long_way(epoch):
    """Times over 9 months: the 2019 run crosses the IGRF epoch 2020.0, where the dipole
    moment's rate changes; the 2026 one is on the secular variation. Agreement to rounding:
    1e-12 relative in position and velocity. The long way's sidereal angle,
    280.46 + 360.99 x days, is itself rounded to one ulp of a number of order 1e6 degrees at
    these epochs (1.3e-11 rad at 2026, 1.8e-11 at 1964), which turns the Earth-fixed field by
    that much: twice that is the field's tolerance."""
    o = _eccentric_orbit(epoch)
    plan = env_mod.plan(o, "dipole")
    t = jnp.linspace(0.0, 270 * 86400.0, 997)
    got = jax.jit(env_mod.at)(plan, t)
    want = jax.jit(jax.vmap(lambda s: _long_way(o, s)))(t)
    days = abs(float(o.epoch)) + 270.0
    tol_b = 1e-12 + 2 * np.finfo(np.float64).eps * 360.98564736629 * days * np.pi / 180
    for name, g, w, tol in [("r", got.r_eci, want[0], 1e-12), ("v", got.v_eci, want[1], 1e-12),
                            ("b", got.b_eci, want[2], tol_b), ("c_ei", got.c_ei, want[3], tol_b)]:
        scale = np.max(np.abs(np.asarray(w)), axis=-1, keepdims=True)
        err = np.max(np.abs(np.asarray(g) - np.asarray(w)) / scale)
        assert err < tol, (name, err)


def test_the_dipole_moment_changes_rate_at_the_igrf_epoch_it_crosses():
    """Piecewise linear: the moment's rate over one day before 2020.0 is the 2015-2020 slope and
    after it the 2020-2025 slope, each from the coefficient table (geomag.igrf_coefficients)."""
    o = _eccentric_orbit("2019-12-01T00:00:00")
    plan = env_mod.plan(o, "dipole")
    t_knot = float((2020.0 - orbit.decimal_year(o.epoch)) * env_mod.SECONDS_PER_YEAR)
    day = 86400.0
    m = lambda t: env_mod.dipole_moment(plan, jnp.asarray(t))  # noqa: E731
    before = (m(t_knot - day) - m(t_knot - 2 * day)) / day
    after = (m(t_knot + 2 * day) - m(t_knot + day)) / day
    for lo, hi, rate in [(2015.0, 2020.0, before), (2020.0, 2025.0, after)]:
        d = jnp.stack([geomag.dipole_moment_ecef(jnp.asarray(hi)), geomag.dipole_moment_ecef(jnp.asarray(lo))])
        want = (d[0] - d[1]) / ((hi - lo) * env_mod.SECONDS_PER_YEAR)
        np.testing.assert_allclose(rate, want, rtol=1e-9)
    assert float(jnp.max(jnp.abs(before - after))) > 1e-3 * float(jnp.max(jnp.abs(before)))


@pytest.mark.slow
def test_planned_environment_gradients_match_the_long_way():
    """d(field, position)/d(epoch, inclination, mean anomaly) through the plan equals the
    long way's, so calibration through the plan sees the same sensitivities."""
    o = _eccentric_orbit("2019-09-01T00:00:00")
    t = 3.3e4

    def f(x, long_way):
        oo = dataclasses.replace(o, epoch=o.epoch + x[0], inclination=o.inclination + x[1],
                                 mean_anomaly=o.mean_anomaly + x[2])
        if long_way:
            r, _, b, _ = _long_way(oo, t)
        else:
            e = env_mod.at(env_mod.plan(oo, "dipole"), t)
            r, b = e.r_eci, e.b_eci
        return jnp.concatenate([r * 1e-6, b * 1e5])

    x0 = jnp.zeros(3)
    got = jax.jacfwd(lambda x: f(x, False))(x0)
    want = jax.jacfwd(lambda x: f(x, True))(x0)
    np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-12 * float(jnp.max(jnp.abs(want))))
    np.testing.assert_allclose(jax.jacrev(lambda x: f(x, False))(x0), got, rtol=1e-12, atol=1e-20)


def test_igrf_field_plan_is_igrf_field_ecef_turned_to_eci():
    o = _eccentric_orbit("2024-05-01T00:00:00")
    plan = env_mod.plan(o, "igrf")
    t = jnp.linspace(0.0, 6 * 3600.0, 11)
    got = env_mod.at(plan, t).b_eci

    def want(s):
        r, _ = orbit.state_eci(o, s)
        c_ei = orbit.eci_to_ecef_matrix(o, s)
        year = orbit.decimal_year(o.epoch + s / 86400.0)
        return c_ei.T @ geomag.igrf_field_ecef((c_ei @ r) * 1e-3, year) * 1e-9

    np.testing.assert_allclose(got, jax.vmap(want)(t), rtol=0, atol=1e-12 * 6e-5)


def test_plan_refuses_an_unknown_field():
    with pytest.raises(ValueError, match="field must be one of dipole, axial-dipole, igrf, got 'wmm'"):
        env_mod.plan(_eccentric_orbit("2024-05-01T00:00:00"), "wmm")


def test_vec3_is_numpy_algebra():
    rng = np.random.default_rng(3)
    a, b = rng.standard_normal((2, 5, 3))
    m = rng.standard_normal((5, 4, 3))
    w = rng.standard_normal((5, 4))
    np.testing.assert_allclose(vec3.dot(a, b), np.einsum("ij,ij->i", a, b), rtol=1e-14)
    np.testing.assert_allclose(vec3.norm(a), np.linalg.norm(a, axis=-1), rtol=1e-14)
    np.testing.assert_allclose(vec3.cross(a, b), np.cross(a, b), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(vec3.matvec(m, a), np.einsum("ikj,ij->ik", m, a), rtol=1e-13)
    np.testing.assert_allclose(vec3.vecmat(w, m), np.einsum("ik,ikj->ij", w, m), rtol=1e-13)


def _nwl(**over):
    params, config, initial, _ = presets.build(presets.get("nwl"))
    config = dataclasses.replace(config, capacity=16, **over)
    return params, config, simulator.initial_state(params, config, **initial)


@pytest.mark.slow
@pytest.mark.parametrize("rod_update", ["stage", "report"])
def test_advance_is_repeated_steps(rod_update):
    """A block of 40 steps computed as one vectorised environment and a scan is the same run as
    40 calls of step (dt = 10 s: the times are exact, so only the fused arithmetic differs)."""
    params, config, s0 = _nwl(rod_update=rod_update)
    block = jax.jit(lambda s: simulator.advance(params, config, s, 40))(s0)
    s = s0
    one = jax.jit(lambda s: simulator.step(params, config, s))
    for _ in range(40):
        s = one(s)
    assert float(block.t) == float(s.t) == 400.0
    for name in ("q", "omega", "work"):
        np.testing.assert_allclose(getattr(block, name), getattr(s, name), rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(block.rods.b, s.rods.b, rtol=1e-11)
    np.testing.assert_array_equal(block.rods.depth, s.rods.depth)


@pytest.mark.slow
def test_a_shared_start_time_gives_each_member_its_own_run():
    """vmapped simulate with the members' common start time passed outside the state (one
    environment for all) equals the run that reads each member's own time."""
    params, config, _ = _nwl(steps_per_save=10)
    pitches = jnp.linspace(-0.4, 0.4, 3)
    states = jax.vmap(lambda p: simulator.initial_state(params, config, pitch=p))(pitches)
    run = lambda st: jax.jit(jax.vmap(  # noqa: E731
        lambda s: simulator.simulate(params, config, s, 4, start_time=st)))(states)
    (own, obs_own), (shared, obs_shared) = run(None), run(0.0)
    np.testing.assert_array_equal(own.t, shared.t)
    np.testing.assert_allclose(shared.omega, own.omega, rtol=1e-13, atol=1e-20)
    np.testing.assert_allclose(obs_shared["off_vertical"], obs_own["off_vertical"], rtol=1e-12)
