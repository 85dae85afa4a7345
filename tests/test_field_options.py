"""The field options (axial dipole, a user's dipole, IGRF to degree N, the Earth held still) and
the state in and out (an inertial initial attitude, the quaternion, position and velocity among
the outputs).

Expected values come from outside the code under test: the dipole's field written from its
potential with ppigrf's Gauss coefficients, IGRF's degree-1 expansion against the dipole
formula, the symmetry of an axial dipole about the rotation axis, the orbital frame built from
position and velocity with numpy, and the velocity as the time derivative of the position.
"""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hystjax import attitude, geomag, orbit, presets, simulator
from hystjax import environment as env_mod
from hystjax.cli import main

A_M = geomag.REFERENCE_RADIUS_KM * 1e3
EPOCH_2020 = 20 * orbit.DAYS_PER_JULIAN_YEAR - 0.5  # days after J2000.0 (noon): decimal year 2020.0


def _orbit(epoch=EPOCH_2020):
    return orbit.Orbit.from_apsides(7.2e6, 6.9e6, 51.6, raan_deg=30.0, arg_perigee_deg=10.0,
                                    true_anomaly_deg=5.0, epoch=epoch)


def _times(o, n=40):
    return jnp.linspace(0.0, 1.3 * float(o.period), n)


def _ppigrf_dipole_nT(year):
    """(g10, g11, h11) in nT at a decimal year of 2020-2025, linear between ppigrf's IGRF-14
    epochs."""
    import ppigrf  # the IGRF reference ([test] extra)

    g, h = ppigrf.ppigrf.read_shc()
    rows = [g.index.year == y for y in (2020, 2025)]
    pick = lambda tab, n, m: np.array([float(tab.loc[r, (n, m)].iloc[0]) for r in rows])
    g10, g11, h11 = pick(g, 1, 0), pick(g, 1, 1), pick(h, 1, 1)
    w = (year - 2020.0) / 5.0
    return tuple(c[0] + w * (c[1] - c[0]) for c in (g10, g11, h11))


def _dipole_from_potential(r_ecef_m, g10, g11, h11):
    """B (T), Earth-fixed, of the degree-1 potential V = a (a/r)^2 [g10 cos th + (g11 cos ph +
    h11 sin ph) sin th] (Schmidt semi-normalised), B = -grad V, differentiated by JAX."""
    def potential(x):
        r = jnp.linalg.norm(x)
        cos_th, sin_th = x[2] / r, jnp.hypot(x[0], x[1]) / r
        ph = jnp.arctan2(x[1], x[0])
        return A_M * (A_M / r) ** 2 * (g10 * cos_th + (g11 * jnp.cos(ph) + h11 * jnp.sin(ph)) * sin_th)

    return -jax.vmap(jax.grad(potential))(r_ecef_m) * 1e-9  # nT -> T


def _plan(field="dipole", **kwargs):
    o = _orbit()
    return o, env_mod.plan(o, field, **kwargs)


def _error_against_the_potential(env, t, coefficients) -> float:
    """Largest |B - B_want| / |B_want| along the times t (s), the field compared in Earth-fixed
    axes with the dipole of ``coefficients(decimal year) -> (g10, g11, h11)`` (nT)."""
    c_ei = np.asarray(env.c_ei)
    r_ecef = np.einsum("tij,tj->ti", c_ei, np.asarray(env.r_eci))
    got = np.einsum("tij,tj->ti", c_ei, np.asarray(env.b_eci))
    years = 2020.0 + np.asarray(t) / env_mod.SECONDS_PER_YEAR
    want = np.concatenate([np.asarray(_dipole_from_potential(r_ecef[i:i + 1], *coefficients(y)))
                           for i, y in enumerate(years)])
    return float(np.max(np.linalg.norm(got - want, axis=-1) / np.linalg.norm(want, axis=-1)))


def test_the_axial_dipole_is_igrfs_g10_term_alone():
    o, p = _plan("axial-dipole")
    t = _times(o)
    env = env_mod.at(p, t)
    assert _error_against_the_potential(env, t, lambda y: (_ppigrf_dipole_nT(y)[0], 0.0, 0.0)) < 1e-9
    # an axial dipole's field does not depend on longitude: the same in ECI with the Earth held
    held = env_mod.at(env_mod.plan(o, "axial-dipole", earth_rotation=False), t)
    scale = float(np.abs(np.asarray(env.b_eci)).max())
    np.testing.assert_allclose(held.b_eci, env.b_eci, rtol=1e-12, atol=1e-12 * scale)


def test_a_users_dipole_is_its_coefficients_constant_in_time():
    gauss = (-30000.0, -2000.0, 5000.0)  # g10, g11, h11, nT
    o, p = _plan("dipole", dipole_gauss_nT=gauss)
    t = jnp.concatenate([_times(o, 10), jnp.array([10 * env_mod.SECONDS_PER_YEAR])])
    assert _error_against_the_potential(env_mod.at(p, t), t, lambda y: gauss) < 1e-9


def test_the_tilted_dipole_is_igrfs_degree_one_terms():
    o, p = _plan("dipole")
    t = _times(o)
    assert _error_against_the_potential(env_mod.at(p, t), t, _ppigrf_dipole_nT) < 1e-9


def test_igrf_to_degree_n():
    o = _orbit()
    t = _times(o, 25)
    b = {n: np.asarray(env_mod.at(env_mod.plan(o, "igrf", degree=n), t).b_eci) for n in (1, 5, 13)}
    dipole = np.asarray(env_mod.at(env_mod.plan(o, "dipole"), t).b_eci)
    size = np.linalg.norm(dipole, axis=-1)
    # degree 1 by the spherical-harmonic recursion is the dipole formula
    assert np.max(np.linalg.norm(b[1] - dipole, axis=-1) / size) < 1e-9
    # the terms of degree 6 to 13 are small at 300-800 km but not zero
    rel = np.linalg.norm(b[5] - b[13], axis=-1) / np.linalg.norm(b[13], axis=-1)
    assert 1e-5 < rel.max() < 0.03, rel.max()
    assert np.linalg.norm(b[1] - b[13], axis=-1).max() / size.max() > 0.03
    # the default is the whole expansion
    np.testing.assert_array_equal(np.asarray(env_mod.at(env_mod.plan(o, "igrf"), t).b_eci), b[13])


def test_the_earth_held_still_keeps_the_epoch_orientation():
    o = _orbit()
    t = _times(o)
    held = env_mod.at(env_mod.plan(o, "dipole", earth_rotation=False), t)
    turning = env_mod.at(env_mod.plan(o, "dipole"), t)
    c0 = np.asarray(orbit.eci_to_ecef_matrix(o, 0.0))
    np.testing.assert_allclose(held.c_ei, np.broadcast_to(c0, held.c_ei.shape), atol=1e-15)
    np.testing.assert_allclose(held.r_eci, turning.r_eci, rtol=0, atol=0)
    # the held field is the dipole at the Earth-fixed position of the epoch's orientation
    years = 2020.0 + np.asarray(t) / env_mod.SECONDS_PER_YEAR
    r_ecef = np.asarray(turning.r_eci) @ c0.T
    want = np.stack([c0.T @ np.asarray(_dipole_from_potential(r_ecef[i:i + 1], *_ppigrf_dipole_nT(y)))[0]
                     for i, y in enumerate(years)])
    size = np.linalg.norm(want, axis=-1)
    assert np.max(np.linalg.norm(np.asarray(held.b_eci) - want, axis=-1) / size) < 1e-9
    # while the turning Earth's field differs by the 20 deg it turns in 1.3 orbits
    assert np.max(np.linalg.norm(np.asarray(turning.b_eci) - want, axis=-1) / size) > 0.05


def test_field_settings_are_checked_by_name():
    o = _orbit()
    for kwargs, words in (({"field": "quadrupole"}, "field must be one of"),
                          ({"field": "dipole", "degree": 5}, "field_degree applies"),
                          ({"field": "igrf", "degree": 14}, "1 to 13"),
                          ({"field": "igrf", "degree": 0}, "1 to 13"),
                          ({"field": "axial-dipole", "dipole_gauss_nT": (1.0, 2.0, 3.0)},
                           "dipole_gauss_nT applies"),
                          ({"field": "dipole", "dipole_gauss_nT": (1.0, 2.0)}, "three finite"),
                          ({"field": "dipole", "dipole_gauss_nT": (0.0, 0.0, 0.0)}, "not all zero"),
                          ({"field": "dipole", "dipole_gauss_nT": (np.nan, 0.0, 1.0)}, "finite")):
        field = kwargs.pop("field")
        with pytest.raises(ValueError, match=words):
            env_mod.plan(o, field, **kwargs)
    with pytest.raises(ValueError, match="field_degree"):
        simulator.SimConfig(field="dipole", field_degree=3)
    with pytest.raises(ValueError, match="earth_rotation"):
        simulator.SimConfig(earth_rotation="no")


@pytest.fixture(scope="module")
def nwl_short():
    params, config, initial, _ = presets.build(presets.get("nwl"))
    return params, dataclasses.replace(config, dt=20.0, steps_per_save=5), initial


@pytest.mark.slow
def test_an_axial_dipole_flies_the_same_with_the_earth_held(nwl_short):
    """The axial dipole is symmetric about the rotation axis, so the Earth's turning changes
    nothing the satellite feels: the same trajectory to rounding, rods included."""
    params, config, initial = nwl_short
    runs = []
    for rotation in (True, False):
        cfg = dataclasses.replace(config, field="axial-dipole", earth_rotation=rotation)
        s0 = simulator.initial_state(params, cfg, **initial)
        runs.append(jax.jit(lambda s, cfg=cfg: simulator.simulate(params, cfg, s, 30))(s0))
    (_, o1), (_, o2) = runs
    for name in ("quaternion", "omega", "rod_B", "rod_H", "magnetic_work"):
        np.testing.assert_allclose(o1[name], o2[name], rtol=1e-10, atol=1e-12, err_msg=name)
    assert np.abs(np.asarray(o1["rod_B"])).max() > 1.0  # the rods did work
    assert not np.allclose(o1["longitude"], o2["longitude"])  # but the Earth turned under one


def _orbital_frame_numpy(r, v):
    """Rows: x zenith (r), z orbit normal (r x v), y = z x x."""
    x = r / np.linalg.norm(r)
    z = np.cross(r, v)
    z /= np.linalg.norm(z)
    return np.stack([x, np.cross(z, x), z])


def test_an_inertial_initial_state(nwl_short):
    from scipy.spatial.transform import Rotation

    params, config, _ = nwl_short
    rng = np.random.default_rng(5)
    q = rng.normal(size=4)
    w = rng.normal(size=3) * 1e-3
    s = simulator.initial_state(params, config, q_inertial=2.5 * q, rates_inertial=w)
    q_unit = q / np.linalg.norm(q)
    np.testing.assert_allclose(s.q, q_unit, rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.omega, w, rtol=0, atol=0)
    # the same attitude given relative to the orbital frame (built here from r and v) agrees
    env = simulator.environment(params, config, 0.0)
    c_oi = _orbital_frame_numpy(np.asarray(env.r_eci), np.asarray(env.v_eci))
    c_bi = Rotation.from_quat(q_unit[[1, 2, 3, 0]]).as_matrix().T  # ECI -> body components
    np.testing.assert_allclose(np.asarray(attitude.dcm(s.q)), c_bi, atol=1e-14)
    c_bo = c_bi @ c_oi.T
    q_bo = Rotation.from_matrix(c_bo.T).as_quat()[[3, 0, 1, 2]]
    omega_orbit = np.cross(np.asarray(env.r_eci), np.asarray(env.v_eci)) / np.sum(np.asarray(env.r_eci) ** 2)
    rates_orbital = w - c_bi @ omega_orbit
    s2 = simulator.initial_state(params, config, q_orbital=q_bo, rates_orbital=rates_orbital)
    np.testing.assert_allclose(np.asarray(attitude.dcm(s2.q)), c_bi, atol=1e-12)
    np.testing.assert_allclose(s2.omega, w, rtol=0, atol=1e-15)
    np.testing.assert_allclose(s2.rods.b, s.rods.b, rtol=1e-12)
    with pytest.raises(ValueError, match="one way"):
        simulator.initial_state(params, config, q_inertial=q, roll=0.1)
    with pytest.raises(ValueError, match="one way"):
        simulator.initial_state(params, config, q_inertial=q, q_orbital=q)
    with pytest.raises(ValueError, match="rates_orbital or as rates_inertial"):
        simulator.initial_state(params, config, rates_orbital=w, rates_inertial=w)


@pytest.mark.slow
def test_the_outputs_carry_the_quaternion_position_and_velocity(nwl_short):
    params, config, initial = nwl_short
    cfg = dataclasses.replace(config, steps_per_save=1)
    s0 = simulator.initial_state(params, cfg, **initial)
    final, obs = jax.jit(lambda s: simulator.simulate(params, cfg, s, 60))(s0)
    np.testing.assert_array_equal(obs["quaternion"][-1], final.q)
    r, v, t = (np.asarray(obs[k]) for k in ("position_eci", "velocity_eci", "t"))
    # the velocity is the derivative of the position (fourth-order central differences over
    # 20 s steps: error about (w h)^4 / 30 = 1e-8 at w = 1.1e-3 rad/s)
    h = t[1] - t[0]
    dr = (r[:-4] - 8 * r[1:-3] + 8 * r[3:-1] - r[4:]) / (12 * h)
    assert np.max(np.linalg.norm(dr - v[2:-2], axis=-1) / np.linalg.norm(v[2:-2], axis=-1)) < 1e-7
    # and the position is where the geodetic altitude says
    radius = np.linalg.norm(r, axis=-1)
    assert np.all((radius > 6.3e6 + obs["altitude"] * 1e3) & (radius < 6.4e6 + obs["altitude"] * 1e3))
    np.testing.assert_allclose(np.linalg.norm(np.asarray(obs["quaternion"]), axis=-1), 1.0, atol=1e-14)


@pytest.mark.slow
def test_simulate_takes_the_field_options(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["simulate", "--out", str(out), "--dt", "60", "--steps-per-save", "5", "--orbits",
               "0.3", "--no-progress", "--field", "igrf", "--field-degree", "2",
               "--no-earth-rotation"])
    err = capsys.readouterr().err
    assert rc == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["field_degree"] == 2 and summary["config"]["earth_rotation"] is False
    header = next(line for line in (out / "trajectory.csv").read_text().splitlines()
                  if not line.startswith("#"))
    for col in ("quaternion_s [1]", "quaternion_z [1]", "position_eci_x [m]", "velocity_eci_z [m/s]"):
        assert col in header.split(","), col


@pytest.mark.parametrize("argv, words", [
    (["--field", "igrf", "--field-degree", "14"], "--field-degree 14: must be from 1 to 13"),
    (["--field-degree", "3"], "--field-degree 3: applies to --field igrf only"),
    (["--field", "igrf", "--dipole-gauss", "1,2,3"], "--dipole-gauss 1,2,3: applies to --field dipole only"),
    (["--dipole-gauss", "1,2"], "give three finite numbers G10,G11,H11"),
    (["--dipole-gauss", "a,b,c"], "give three finite numbers G10,G11,H11"),
])
def test_simulate_names_a_bad_field_option(tmp_path, capsys, argv, words):
    rc = main(["simulate", "--out", str(tmp_path / "run"), "--no-progress", *argv])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert words in err and err.count("\n") == 1 and "Traceback" not in err


def _calibrate_argv(tmp_path):
    obs = tmp_path / "obs.csv"
    obs.write_text("t_start [s],t_end [s],off_vertical_max [deg]\n0,600,30\n600,1200,29\n")
    return ["calibrate", str(obs), "--fit", "rod_moment_scale", "--out", str(tmp_path / "c")]


@pytest.mark.parametrize("command", ["sweep", "calibrate"])
@pytest.mark.parametrize("argv, words", [
    (["--field", "igrf", "--field-degree", "20"], "--field-degree 20: must be from 1 to 13"),
    (["--field", "axial-dipole", "--field-degree", "3"], "--field-degree 3: applies to --field igrf only"),
    (["--field", "dipole", "--dipole-gauss", "0,0,0"], "give three finite numbers G10,G11,H11"),
])
def test_sweep_and_calibrate_name_a_bad_field_option(tmp_path, capsys, command, argv, words):
    base = (["sweep", "--preset", "nwl", "--n", "2", "--orbits", "1", "--out", str(tmp_path / "s")]
            if command == "sweep" else _calibrate_argv(tmp_path))
    rc = main([*base, "--no-progress", *argv] if command == "sweep" else [*base, *argv])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert words in err and err.count("\n") == 1 and "Traceback" not in err


def test_a_sweep_flies_its_presets_field_settings():
    from hystjax import sweep
    from hystjax.sweep.spec import prepare

    preset = presets.get("nwl")
    preset["run"].update(field="igrf", field_degree=2, earth_rotation=False)
    config = prepare(sweep.SweepSpec(preset, n=2, orbits=1)).config
    assert (config.field, config.field_degree, config.earth_rotation) == ("igrf", 2, False)
    assert not config.rod_branching  # and the sweep's own settings on top
