"""Solar radiation pressure on facets against the textbook plates (an absorber, a mirror, a
Lambertian diffuser), the symmetry of a box, and the spacecraft's angular-momentum balance in
the simulator."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hystjax import attitude, presets, simulator, solar_pressure, surface

P_1AU = 1361.0 / 299792458.0  # N/m^2: the irradiance over the speed of light


def _plate(normal, specular=0.0, diffuse=0.0, centre=(0.0, 0.0, 0.0), area=2.0):
    return surface.facets([area], [normal], [centre], specular, diffuse)


def test_the_pressure_at_one_astronomical_unit():
    assert float(solar_pressure.pressure(1.495978707e11)) == pytest.approx(4.5398e-6, rel=1e-4)
    assert float(solar_pressure.pressure(2 * 1.495978707e11, 0.5)) == pytest.approx(P_1AU / 8, rel=1e-12)


@pytest.mark.parametrize("specular, diffuse, factor", [
    (0.0, 0.0, 1.0),        # an absorber takes the photons' momentum: P A
    (1.0, 0.0, 2.0),        # a mirror sends it back: 2 P A
    (0.0, 1.0, 1 + 2 / 3),  # a Lambertian diffuser: (1 + 2/3) P A
])
def test_a_plate_facing_the_sun(specular, diffuse, factor):
    e = np.array([0.0, 0.6, 0.8])
    force, torque = solar_pressure.force_and_torque(_plate(e, specular, diffuse), e, P_1AU)
    np.testing.assert_allclose(force, -factor * P_1AU * 2.0 * e, rtol=1e-12)
    np.testing.assert_allclose(torque, 0.0, atol=1e-25)  # centred at the centre of mass


def test_a_mirror_at_an_angle_pushes_along_its_normal_with_cos_squared():
    theta = np.radians(50.0)
    n = np.array([0.0, 0.0, 1.0])
    e = np.array([np.sin(theta), 0.0, np.cos(theta)])
    force, _ = solar_pressure.force_and_torque(_plate(n, specular=1.0), e, P_1AU)
    np.testing.assert_allclose(force, -2 * P_1AU * 2.0 * np.cos(theta) ** 2 * n, atol=1e-22)
    # from behind, the plate is dark
    back, _ = solar_pressure.force_and_torque(_plate(n, specular=1.0), -e, P_1AU)
    np.testing.assert_array_equal(back, 0.0)


def test_a_box_about_its_centre_has_no_torque_and_an_offset_box_the_offset_cross_force():
    rng = np.random.default_rng(4)
    centred = surface.box((0.1, 0.2, 0.3), specular=0.3, diffuse=0.4)
    offset = np.array([0.01, -0.02, 0.005])
    moved = surface.box((0.1, 0.2, 0.3), specular=0.3, diffuse=0.4, offset_m=offset)
    for _ in range(5):
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        f0, t0 = solar_pressure.force_and_torque(centred, e, P_1AU)
        f1, t1 = solar_pressure.force_and_torque(moved, e, P_1AU)
        np.testing.assert_allclose(t0, 0.0, atol=1e-22)
        np.testing.assert_allclose(f1, f0, rtol=1e-14)
        np.testing.assert_allclose(t1, np.cross(offset, np.asarray(f0)), rtol=1e-10, atol=1e-24)
        # the lit faces are those facing the Sun; their projected area is the box's shadow
        lit = np.asarray(centred.normal) @ e > 0
        projected = np.sum(np.asarray(centred.area)[lit] * (np.asarray(centred.normal)[lit] @ e))
        absorbed = solar_pressure.force_and_torque(surface.box((0.1, 0.2, 0.3), specular=0, diffuse=0), e, 1.0)[0]
        np.testing.assert_allclose(absorbed, -projected * e, rtol=1e-12)


def test_bad_facets_are_named():
    for kwargs, words in (({"area": [-1.0]}, "area of facet 0 is -1"),
                          ({"specular": [0.7], "diffuse": [0.5]}, r"specular \+ diffuse of facet 0 is 1.2"),
                          ({"normal": [[0.0, 0.0, 0.0]]}, "normal of facet 0")):
        args = {"area": [1.0], "normal": [[1.0, 0.0, 0.0]], "centre": [[0.0, 0.0, 0.0]],
                "specular": [0.1], "diffuse": [0.1]}
        args.update(kwargs)
        with pytest.raises(ValueError, match=words):
            surface.facets(**args)
    with pytest.raises(ValueError, match="size_m"):
        surface.box((0.1, 0.0, 0.1))


@pytest.fixture(scope="module")
def sunlit_box():
    """nwl's orbit and inertia, no gravity gradient or magnetism, a 1 x 1 x 2 m box offset by
    0.1 m along y from the centre of mass, under radiation pressure."""
    params, config, initial, _ = presets.build(presets.get("nwl"))
    sc = dataclasses.replace(params.spacecraft, facets=surface.box((1.0, 1.0, 2.0), specular=0.2,
                                                                   diffuse=0.3, offset_m=(0.0, 0.1, 0.0)))
    config = dataclasses.replace(config, dt=10.0, steps_per_save=1, gravity_gradient=False,
                                 magnetic=False, solar_pressure=True)
    return dataclasses.replace(params, spacecraft=sc), config, initial


def test_the_spacecraft_turns_by_the_radiation_torque(sunlit_box):
    """With only radiation pressure, the change of the inertial angular momentum is the
    integral of the torque (turned to ECI)."""
    params, config, initial = sunlit_box
    s0 = simulator.initial_state(params, config, **initial)
    _, obs = jax.jit(lambda s: simulator.simulate(params, config, s, 200))(s0)
    inertia = np.asarray(params.spacecraft.inertia)
    c_ib = np.asarray(jax.vmap(lambda q: attitude.dcm(q).T)(obs["quaternion"]))
    h = np.einsum("tij,jk,tk->ti", c_ib, inertia, np.radians(np.asarray(obs["omega"])))
    tau = np.einsum("tij,tj->ti", c_ib, np.asarray(obs["torque_srp"]))
    nu = np.asarray(obs["shadow_fraction"])
    assert np.abs(tau).max() > 1e-8  # about 4.5e-6 N/m^2 x 2 m^2 x 0.1 m
    lit = nu == 1
    assert lit.sum() > 50
    # trapezoidal integral of the torque over the sunlit stretch from the first sample
    k = np.flatnonzero(lit)
    k = k[: np.argmax(np.diff(k) > 1) + 1] if np.any(np.diff(k) > 1) else k
    dt = config.dt
    integral = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (tau[k][1:] + tau[k][:-1]) * dt, 0)])
    change = h[k] - h[k[0]]
    scale = np.abs(change).max()
    assert scale > 1e-7
    assert np.abs(change - integral).max() < 1e-3 * scale


def test_radiation_pressure_without_facets_is_refused(sunlit_box):
    params, config, initial = sunlit_box
    bare = dataclasses.replace(params, spacecraft=dataclasses.replace(params.spacecraft, facets=None))
    s0 = simulator.initial_state(bare, config, **initial)
    with pytest.raises(ValueError, match="facets"):
        simulator.simulate(bare, config, s0, 1)


@pytest.mark.slow
def test_simulate_flies_quetzal1_with_solar_pressure(tmp_path, capsys):
    from hystjax.cli import main

    out = tmp_path / "q1"
    rc = main(["simulate", "--preset", "quetzal1", "--orbits", "0.02", "--solar-pressure",
               "--no-progress", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 0, err
    header = next(line for line in (out / "trajectory.csv").read_text().splitlines()
                  if not line.startswith("#")).split(",")
    assert "torque_srp_x [N m]" in header
    rc = main(["simulate", "--preset", "nwl", "--solar-pressure", "--out", str(tmp_path / "n")])
    err = capsys.readouterr().err
    assert rc == 2 and "--solar-pressure: the nwl preset has no facets" in err and err.count("\n") == 1


def test_the_derivative_through_eclipse_entry_and_exit_is_finite_and_matches_differences(sunlit_box):
    """A whole orbit under radiation pressure alone enters and leaves the Earth's shadow once.
    Moving the satellite along its orbit (the mean anomaly at the epoch) moves both crossings,
    so the final body rate depends on the anomaly through the shadow's edges: its forward-mode
    derivative must be finite and equal central differences of the same run (a hard shadow's
    derivative would miss the edges' contribution)."""
    params, config, initial = sunlit_box
    low, _, _, _ = presets.build(presets.get("low3u"))  # 200 km at 51.6 deg, with eclipses
    params = dataclasses.replace(params, orbit=low.orbit)
    s0 = simulator.initial_state(params, config, **initial)
    saves = int(round(float(params.orbit.period) / config.dt))

    def final_rate(anomaly):
        orbit = dataclasses.replace(params.orbit, mean_anomaly=anomaly)
        p = dataclasses.replace(params, orbit=orbit)
        final, obs = simulator.simulate(p, config, s0, saves)
        return final.omega, obs["shadow_fraction"]

    m0 = params.orbit.mean_anomaly
    run = jax.jit(lambda m: jax.jvp(lambda a: final_rate(a)[0], (m,), (jnp.ones_like(m),)))
    _, tangent = run(m0)
    nu = np.asarray(jax.jit(lambda m: final_rate(m)[1])(m0))
    assert nu.min() == 0.0 and nu.max() == 1.0  # in and out of the umbra
    assert np.any(np.diff(nu) < 0) and np.any(np.diff(nu) > 0)
    h = 1e-6  # rad: 7 m along the orbit, far inside one step's motion
    plus, minus = (np.asarray(run(m0 + d)[0]) for d in (h, -h))
    central = (plus - minus) / (2 * h)
    assert np.all(np.isfinite(np.asarray(tangent)))
    scale = np.abs(central).max()
    assert scale > 0
    np.testing.assert_allclose(np.asarray(tangent), central, rtol=0, atol=1e-5 * scale)
