"""The low-orbit preset (low3u): a 3U CubeSat at 200 km whose aerodynamic torque outweighs its
magnet's, so that it flies its long axis into the air stream, while at 400 km the same satellite
follows the field; the ram angle against a rotation written with scipy; the command's plots and
summary for the preset, with the surface torques switched off again by flag."""

from __future__ import annotations

import argparse
import json
import math

import jax
import numpy as np
import pytest

from hystjax import presets, run, simulator, sweep
from hystjax.cli import main

MU = 3.986004418e14  # m^3/s^2
R_EARTH = 6378137.0  # m
EARTH_RATE = 7.2921158553e-5  # rad/s


def test_the_preset_is_the_3u_box_it_describes():
    p = presets.get("low3u")
    params, config, _, _ = presets.build(p)
    m, (a, b, c) = 4.0, (0.1, 0.1, 0.3405)  # kg and m: the CubeSat standard's 3U
    np.testing.assert_allclose(np.diag(np.asarray(params.spacecraft.inertia)),
                               [m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12],
                               rtol=1e-14)
    f = params.spacecraft.facets
    np.testing.assert_allclose(sorted(np.asarray(f.area)), sorted([a * b] * 2 + [a * c] * 4), rtol=1e-14)
    # the box's centre, the area-weighted mean of its face centres, 5 cm behind the centre of mass
    centre = np.asarray(f.area) @ np.asarray(f.centre) / float(np.sum(f.area))
    np.testing.assert_allclose(centre, [0.0, 0.0, -0.05], atol=1e-15)
    assert config.aerodynamic and config.solar_pressure and config.dt == 1.0
    assert presets.metric(p) == "ram" and presets.ram_axis(p) == [0.0, 0.0, 1.0]
    assert sweep.default_metric(p) == "rate"  # the sweep's reduction does not follow the ram angle
    for key in ("orbit", "spacecraft.facets", "spacecraft.residual_moment_A_m2", "initial"):
        assert key in p["assumed"], key


@pytest.mark.parametrize("change, word", [
    ({"metric": "wind"}, "run.metric: expected one of off_vertical, rate, ram, got 'wind'"),
    ({"metric": "ram", "ram_axis_body": [0, 0, 0]}, "run.ram_axis_body: expected three numbers"),
    ({"metric": "ram", "ram_axis_body": "z"}, "run.ram_axis_body: expected three numbers"),
])
def test_a_bad_metric_or_ram_axis_is_named(change, word):
    p = presets.get("low3u")
    p["run"].update(change)
    with pytest.raises(ValueError, match=word.replace("(", r"\(").replace("[", r"\[")):
        presets.metric(p)


def test_ram_angle_against_a_rotation_written_with_scipy():
    Rotation = pytest.importorskip("scipy.spatial.transform").Rotation
    rng = np.random.default_rng(4)
    n = 64
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    r = rng.normal(size=(n, 3)) * 7e6
    v = rng.normal(size=(n, 3)) * 7.6e3
    axis = np.array([0.3, -0.5, 0.8])
    obs = {"quaternion": q, "position_eci": r, "velocity_eci": v}
    for rotating, rate in ((True, EARTH_RATE), (False, 0.0)):
        v_air = v - np.cross([0.0, 0.0, rate], r)
        # the quaternion takes ECI components to body components: the passive rotation
        v_body = Rotation.from_quat(q[:, [1, 2, 3, 0]]).inv().apply(v_air)
        expected = np.degrees(np.arccos(v_body @ axis / np.linalg.norm(v_body, axis=1)
                                        / np.linalg.norm(axis)))
        np.testing.assert_allclose(run.ram_angle_deg(obs, axis, earth_rotation=rotating), expected,
                                   atol=1e-9)


def _nrlmsis_density(altitude_km, f107=140.0, ap=15.0):
    """NRLMSIS 2.1's mass density (kg/m^3), the mean of 240 places and times of 2024 at one
    altitude, at ECSS's moderate activity."""
    pymsis = pytest.importorskip("pymsis")
    rng = np.random.default_rng(0)
    n = 240
    dates = np.datetime64("2024-01-01T00:00") + rng.integers(0, 365 * 1440, n).astype("timedelta64[m]")
    out = pymsis.calculate(dates, rng.uniform(0, 360, n), rng.uniform(-51.6, 51.6, n),
                           np.full(n, altitude_km), f107s=np.full(n, f107), f107as=np.full(n, f107),
                           aps=np.full((n, 7), ap), version=2.1)
    return float(np.mean(out[:, pymsis.Variable.MASS_DENSITY]))


@pytest.mark.slow
def test_the_air_holds_the_long_axis_at_200_km_and_the_magnet_wins_at_400_km():
    """The regime the preset shows. From outside the simulator: the largest aerodynamic torque,
    flow broadside onto the 3U's long face (drag coefficient 2.2, NRLMSIS 2.1's density) with the
    centre of pressure 5 cm behind the centre of mass, against the magnet's largest torque,
    0.1 A m^2 in a 30 uT field: 8.6 times the magnet's at 200 km and 0.12 of it at 400 km. The
    simulation must show the same: at 200 km the +Z axis stays within 60 deg of the air stream
    for two orbits and the aerodynamic torque's rms exceeds the magnetic one's; released the same
    way at 400 km, +Z is carried more than 90 deg from the air stream and the magnetic torque's
    rms is the larger."""
    p = presets.get("low3u")
    scale = {}
    for alt in (200.0, 400.0):
        r = R_EARTH + alt * 1e3
        v_air = math.sqrt(MU / r) - EARTH_RATE * r * math.cos(math.radians(51.6))  # roughly
        aero = 0.5 * _nrlmsis_density(alt) * v_air**2 * 2.2 * (0.1 * 0.3405) * 0.05
        scale[alt] = aero / (0.1 * 30e-6)
    assert scale[200.0] > 3.0 and scale[400.0] < 0.3, scale

    params, config, initial, _ = presets.build(p)
    simulate = jax.jit(simulator.simulate, static_argnums=(1, 3))
    judged, rms = {}, {}
    for alt in (200.0, 400.0):
        p["orbit"].update(perigee_km=alt, apogee_km=alt + 5.0)
        params, _, _, _ = presets.build(p)
        _, obs = simulate(params, config, simulator.initial_state(params, config, **initial),
                          1062)  # two orbits of 10 steps of 1 s per save
        obs = {k: np.asarray(v) for k, v in obs.items()}
        judged[alt] = run.ram_angle_deg(obs, [0, 0, 1])
        rms[alt] = run.torque_rms(obs)
    assert np.max(judged[200.0]) < 60.0, np.max(judged[200.0])
    assert np.max(judged[400.0]) > 90.0, np.max(judged[400.0])
    assert rms[200.0]["aerodynamic"] > rms[200.0]["magnetic"], rms[200.0]
    assert rms[400.0]["aerodynamic"] < rms[400.0]["magnetic"], rms[400.0]


@pytest.mark.slow
def test_the_command_judges_low3u_by_its_ram_angle_and_plots_its_torques(tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["simulate", "--preset", "low3u", "--orbits", "0.05", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 0, err
    for name in ("ram.png", "envelope.png", "torques.png", "rods_bh.png", "trajectory.csv"):
        assert (out / name).stat().st_size > 0, name
    assert not (out / "rates.png").exists() and not (out / "angles.png").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["judged_by"] == "ram" and summary["ram_axis_body"] == [0.0, 0.0, 1.0]
    assert summary["torque_rms_N_m"]["aerodynamic"] > 0 and summary["torque_rms_N_m"]["solar_pressure"] > 0
    assert "max angle between +Z and the air-relative velocity over it" in err
    assert "torque rms (N m): gravity gradient" in err



def test_the_surface_torque_flags_turn_a_presets_torques_off_as_well_as_on():
    from hystjax.cli._torques import apply_torque_options

    p = presets.get("low3u")
    assert apply_torque_options(argparse.Namespace(solar_pressure=False, aero=False, solar_flux=None), p) is None
    _, config, _, _ = presets.build(p)
    assert not config.aerodynamic and not config.solar_pressure
    q = presets.get("quetzal1")
    assert apply_torque_options(argparse.Namespace(solar_pressure=None, aero=True, solar_flux="high"), q) is None
    _, config, _, _ = presets.build(q)
    assert config.aerodynamic and not config.solar_pressure and config.solar_flux_sfu == 250.0
    message = apply_torque_options(argparse.Namespace(solar_pressure=True, aero=None, solar_flux=None),
                                   presets.get("nwl"))
    assert message.startswith("--solar-pressure: the nwl preset has no facets")
    # --no-aero needs no facets: it only leaves the torque out
    assert apply_torque_options(argparse.Namespace(solar_pressure=None, aero=False, solar_flux=None),
                                presets.get("nwl")) is None
