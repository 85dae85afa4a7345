"""The aerodynamic torque and the air's density: free-molecular flow on textbook plates and
against Basilisk's facet-drag formula, the symmetry of a box, the air turning with the Earth, the
geodetic altitude against ERFA, the density against NRLMSIS 2.1 (pymsis), and the spacecraft's
angular-momentum balance in the simulator."""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hystjax import aerodynamics, atmosphere, attitude, presets, simulator, surface

RHO, V = 3.0e-12, 7600.0  # kg/m^3 and m/s: about 400 km


def _plate(normal, centre=(0.0, 0.0, 0.0), area=2.0, st=1.0, sn=1.0, vb=0.0):
    return surface.facets([area], [normal], [centre], 0.0, 0.0, st, sn, vb)


def _basilisk_plate_drag(normals, areas, centres, coeffs, v_body, density):
    """Basilisk's FacetDragDynamicEffector::plateDrag (src/simulation/dynamics/facetDragEffector/
    facetDragDynamicEffector.cpp), written out: each facet with n . v_hat > 0 feels
    0.5 v^2 Cd A (n . v_hat) rho (-v_hat), and the torque is r x F."""
    speed = np.linalg.norm(v_body)
    v_hat = v_body / speed
    force, torque = np.zeros(3), np.zeros(3)
    for n, a, r, cd in zip(normals, areas, centres, coeffs):
        projected = a * (n @ v_hat)
        if projected > 0.0:
            f = 0.5 * speed**2 * cd * projected * density * -v_hat
            force += f
            torque += -np.cross(f, r)
    return force, torque


def test_a_plate_square_to_the_flow():
    """Full accommodation: the air's momentum rho v^2 A is taken, and the re-emitted molecules
    push back by v_b/v of it: drag coefficient 2 (1 + v_b/v)."""
    n = np.array([0.0, 0.6, 0.8])
    for vb in (0.0, 0.1):
        force, torque = aerodynamics.force_and_torque(_plate(n, vb=vb), V * n, RHO)
        np.testing.assert_allclose(force, -(1 + vb) * RHO * V**2 * 2.0 * n, rtol=1e-12)
        np.testing.assert_allclose(torque, 0.0, atol=1e-25)


def test_a_specular_plate_at_an_angle_pushes_along_its_normal_with_cos_squared():
    theta = np.radians(35.0)
    n = np.array([0.0, 0.0, 1.0])
    u = np.array([np.sin(theta), 0.0, np.cos(theta)])
    force, _ = aerodynamics.force_and_torque(_plate(n, st=0.0, sn=0.0), V * u, RHO)
    np.testing.assert_allclose(force, -2 * RHO * V**2 * 2.0 * np.cos(theta) ** 2 * n, atol=1e-20)
    back, _ = aerodynamics.force_and_torque(_plate(n), -V * u, RHO)  # in the plate's wake
    np.testing.assert_array_equal(back, 0.0)


def test_a_plate_at_an_angle_with_partial_accommodation_splits_as_schaaf_and_chambre():
    """Normal pressure rho v^2 cos^2 (2 - sigma_n) + sigma_n rho v v_b cos, shear
    sigma_t rho v^2 cos sin (Hughes 1986, section 8.4), each from its own term."""
    theta, st, sn, vb = np.radians(60.0), 0.7, 0.8, 0.08
    n = np.array([1.0, 0.0, 0.0])
    t = np.array([0.0, 1.0, 0.0])
    u = np.cos(theta) * n + np.sin(theta) * t
    force, torque = aerodynamics.force_and_torque(
        _plate(n, centre=(0.0, 0.0, 0.3), area=0.5, st=st, sn=sn, vb=vb), V * u, RHO)
    c, s = np.cos(theta), np.sin(theta)
    pressure = RHO * V**2 * c * c * (2 - sn) + sn * RHO * V * (vb * V) * c
    shear = st * RHO * V**2 * c * s
    expected = -0.5 * (pressure * n + shear * t)
    np.testing.assert_allclose(force, expected, rtol=1e-12)
    np.testing.assert_allclose(torque, np.cross([0.0, 0.0, 0.3], expected), rtol=1e-12)


def test_full_accommodation_without_re_emission_is_basilisk_facet_drag_with_cd_2():
    rng = np.random.default_rng(7)
    normals = rng.normal(size=(9, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    areas = rng.uniform(0.01, 0.2, 9)
    centres = rng.normal(scale=0.2, size=(9, 3))
    facets = surface.facets(areas, normals, centres, 0.0, 0.0, 1.0, 1.0, 0.0)
    for _ in range(5):
        v = rng.normal(size=3) * 4000.0
        force, torque = aerodynamics.force_and_torque(facets, v, RHO)
        f_ref, t_ref = _basilisk_plate_drag(normals, areas, centres, [2.0] * 9, v, RHO)
        np.testing.assert_allclose(force, f_ref, rtol=1e-12, atol=1e-12 * np.abs(f_ref).max())
        np.testing.assert_allclose(torque, t_ref, rtol=1e-12, atol=1e-12 * np.abs(t_ref).max())


def test_a_box_about_its_centre_has_no_torque_and_an_offset_box_the_offset_cross_force():
    rng = np.random.default_rng(5)
    kw = dict(accommodation_tangential=0.8, accommodation_normal=0.9, reemission_speed_ratio=0.07)
    centred = surface.box((0.1, 0.2, 0.34), **kw)
    offset = np.array([0.0, 0.01, -0.03])
    moved = surface.box((0.1, 0.2, 0.34), offset_m=offset, **kw)
    for _ in range(6):
        v = rng.normal(size=3)
        v *= V / np.linalg.norm(v)
        f0, t0 = aerodynamics.force_and_torque(centred, v, RHO)
        f1, t1 = aerodynamics.force_and_torque(moved, v, RHO)
        # each lit face alone gives a torque of order |F| x 0.17 m
        assert float(np.linalg.norm(f0)) * 0.1 > 1e-7
        np.testing.assert_allclose(t0, 0.0, atol=1e-12 * float(np.linalg.norm(f0)))
        np.testing.assert_allclose(f1, f0, rtol=1e-12)
        np.testing.assert_allclose(t1, np.cross(offset, f0), rtol=1e-9, atol=1e-20)


def test_the_air_turns_with_the_earth():
    """Over the equator at radius r, moving east at v, the air meets the satellite at
    v - omega_E r."""
    r = np.array([7.0e6, 0.0, 0.0])
    v = np.array([0.0, 7546.0, 0.0])
    rel = aerodynamics.air_relative_velocity(r, v, 7.2921158553e-5)
    np.testing.assert_allclose(rel, [0.0, 7546.0 - 7.2921158553e-5 * 7.0e6, 0.0], rtol=1e-14)
    np.testing.assert_allclose(aerodynamics.air_relative_velocity(r, v, 0.0), v)
    # over the pole the air stands still
    np.testing.assert_allclose(aerodynamics.air_relative_velocity([0, 0, 7e6], v, 7.29e-5), v)


def test_the_torque_has_the_gradient_of_its_finite_differences():
    kw = dict(accommodation_tangential=0.8, accommodation_normal=0.9, reemission_speed_ratio=0.07)
    box = surface.box((0.1, 0.1, 0.3), offset_m=(0.01, 0.0, 0.02), **kw)

    def torque_z(x):
        facets = dataclasses.replace(box, accommodation_tangential=box.accommodation_tangential * x[0])
        v = jnp.array([x[1], 3000.0, 6000.0])
        return aerodynamics.force_and_torque(facets, v, RHO)[1][1]

    x0 = jnp.array([0.9, 2000.0])
    g = jax.grad(torque_z)(x0)
    for i, h in enumerate((1e-6, 1e-2)):
        e = np.zeros(2)
        e[i] = h
        fd = (torque_z(x0 + e) - torque_z(x0 - e)) / (2 * h)
        assert float(g[i]) == pytest.approx(float(fd), rel=1e-6)


def test_bad_gas_surface_coefficients_are_named():
    for kw, name in ((dict(accommodation_tangential=1.2), "accommodation_tangential of facet 0"),
                     (dict(accommodation_normal=-0.1), "accommodation_normal of facet 0"),
                     (dict(reemission_speed_ratio=2.0), "reemission_speed_ratio of facet 0")):
        with pytest.raises(ValueError, match=name):
            surface.box((0.1, 0.1, 0.1), **kw)
    with pytest.raises(ValueError, match="F10.7 300"):
        simulator.SimConfig(solar_flux_sfu=300.0)


def test_the_geodetic_altitude_agrees_with_erfa():
    erfa = pytest.importorskip("erfa")
    rng = np.random.default_rng(0)
    lat = rng.uniform(-np.pi / 2, np.pi / 2, 500)
    lon = rng.uniform(-np.pi, np.pi, 500)
    h = rng.uniform(0.0, 2.0e6, 500)
    xyz = erfa.gd2gc(1, lon, lat, h)  # WGS-84
    np.testing.assert_allclose(atmosphere.geodetic_altitude(xyz), h, atol=0.01)


def _table_tool():
    path = os.path.join(os.path.dirname(__file__), "..", "tools", "make_atmosphere_table.py")
    spec = importlib.util.spec_from_file_location("make_atmosphere_table", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("make_atmosphere_table", module)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("f107", [65.0, 130.0, 170.0, 250.0])
def test_the_density_is_nrlmsis_global_mean_within_one_percent(f107):
    """Altitudes between the table's nodes, activities between its levels, and a grid of
    places and days offset from the one the table was made on."""
    pytest.importorskip("pymsis")
    tool = _table_tool()
    ap = float(np.interp(f107, *zip(*tool.ECSS)))
    altitudes_km = np.array([210.0, 330.0, 450.0, 570.0, 690.0, 810.0, 930.0])
    reference = tool.global_mean(f107, ap, altitudes_km, lon0=7.5, lat0=2.5, day0=5)
    ours = np.asarray(atmosphere.density(altitudes_km * 1e3, atmosphere.log_density_nodes(f107)))
    np.testing.assert_allclose(ours, reference, rtol=0.012)


@pytest.mark.parametrize("f107, ap", [(65.0, 0.0), (250.0, 45.0)])
def test_nrlmsis_at_single_places_and_times_is_within_the_stated_band(f107, ap):
    """hystjax.atmosphere states the band: NRLMSIS within 0.17 to 3.4 times the model at single
    places and times of 2010-2019, 200 to 1000 km."""
    pymsis = pytest.importorskip("pymsis")
    rng = np.random.default_rng(1)
    n = 2000
    dates = (np.datetime64("2010-01-01T00:00")
             + rng.integers(0, 3650 * 1440, n).astype("timedelta64[m]"))
    lat, lon, alt = rng.uniform(-89, 89, n), rng.uniform(0, 360, n), rng.uniform(200, 1000, n)
    out = pymsis.calculate(dates, lon, lat, alt, f107s=np.full(n, f107), f107as=np.full(n, f107),
                           aps=np.full((n, 7), ap), version=2.1)
    ratio = out[:, pymsis.Variable.MASS_DENSITY] / np.asarray(
        atmosphere.density(alt * 1e3, atmosphere.log_density_nodes(f107)))
    assert 0.17 <= ratio.min() and ratio.max() <= 3.4
    assert 0.8 < np.exp(np.mean(np.log(ratio))) < 1.1  # centred on the mean


@pytest.fixture(scope="module")
def flying_box():
    """quetzal1's orbit (400 km) and inertia, no gravity gradient or magnetism, a 10 x 10 x 30 cm
    box offset by 2 cm along z from the centre of mass, in the air at low activity, released
    turning at 1 deg/s about each axis."""
    params, config, initial, _ = presets.build(presets.get("quetzal1"))
    initial = {**initial, "rates_orbital": jnp.radians(jnp.array([1.0, -1.0, 1.0]))}
    sc = dataclasses.replace(params.spacecraft,
                             facets=surface.box((0.1, 0.1, 0.3), offset_m=(0.0, 0.0, 0.02)))
    config = dataclasses.replace(config, dt=1.0, steps_per_save=2, gravity_gradient=False,
                                 magnetic=False, aerodynamic=True, solar_flux_sfu=65.0)
    return dataclasses.replace(params, spacecraft=sc), config, initial


def test_the_spacecraft_turns_by_the_aerodynamic_torque(flying_box):
    """With only the aerodynamic torque, the change of the inertial angular momentum is the
    integral of the torque (turned to ECI), and the density output is the model's at the
    geodetic altitude."""
    params, config, initial = flying_box
    s0 = simulator.initial_state(params, config, **initial)
    _, obs = jax.jit(lambda s: simulator.simulate(params, config, s, 300))(s0)
    inertia = np.asarray(params.spacecraft.inertia)
    c_ib = np.asarray(jax.vmap(lambda q: attitude.dcm(q).T)(obs["quaternion"]))
    h = np.einsum("tij,jk,tk->ti", c_ib, inertia, np.radians(np.asarray(obs["omega"])))
    tau = np.einsum("tij,tj->ti", c_ib, np.asarray(obs["torque_aero"]))
    assert np.abs(tau).max() > 1e-9  # 4.8e-13 kg/m^3 x (7.7 km/s)^2 x 0.03 m^2 x 0.02 m
    dt = config.dt * config.steps_per_save
    integral = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (tau[1:] + tau[:-1]) * dt, 0)])
    change = h - h[0]
    scale = np.abs(change).max()
    assert scale > 1e-7
    assert np.abs(change - integral).max() < 1e-3 * scale
    np.testing.assert_array_equal(obs["torque_srp"], 0.0)
    rho = atmosphere.density(np.asarray(obs["altitude"]) * 1e3, atmosphere.log_density_nodes(65.0))
    np.testing.assert_allclose(obs["density"], rho, rtol=1e-6)  # observe's altitude is its own


def test_the_aerodynamic_torque_without_facets_is_refused(flying_box):
    params, config, initial = flying_box
    bare = dataclasses.replace(params, spacecraft=dataclasses.replace(params.spacecraft, facets=None))
    s0 = simulator.initial_state(bare, config, **initial)
    with pytest.raises(ValueError, match="aerodynamic needs the spacecraft's facets"):
        simulator.simulate(bare, config, s0, 1)


@pytest.mark.slow
def test_simulate_flies_quetzal1_with_the_aerodynamic_torque(tmp_path, capsys):
    from hystjax.cli import main

    out = tmp_path / "q1"
    rc = main(["simulate", "--preset", "quetzal1", "--orbits", "0.01", "--aero", "--solar-flux",
               "high", "--no-progress", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 0, err
    lines = [line for line in (out / "trajectory.csv").read_text().splitlines()
             if not line.startswith("#")]
    header = lines[0].split(",")
    assert "torque_aero_x [N m]" in header and "density [kg/m^3]" in header
    density = float(lines[1].split(",")[header.index("density [kg/m^3]")])
    assert density == pytest.approx(1.14e-11, rel=0.05)  # NRLMSIS mean at 400 km, F10.7 250
    for argv, message in (
            (["--preset", "nwl", "--aero"], "--aero: the nwl preset has no facets"),
            (["--preset", "quetzal1", "--solar-flux", "300"], "--solar-flux 300: must be"),
            (["--preset", "quetzal1", "--solar-flux", "hi"], "--solar-flux hi: choose low")):
        rc = main(["simulate", *argv, "--out", str(tmp_path / "n")])
        err = capsys.readouterr().err
        assert rc == 2 and message in err and err.count("\n") == 1, err


def test_a_boom_and_a_panel_present_the_areas_of_a_cylinder_and_a_plate():
    """Full accommodation without re-emission: the force is rho v^2 times the area the flow
    sees. A boom of length L and diameter d across the flow shows L d on average over its roll
    (to -5.2 % and +2.6 % for the 8-sided prism); a panel shows its area times cos(theta) from
    either side."""
    gas = dict(accommodation_tangential=1.0, accommodation_normal=1.0, reemission_speed_ratio=0.0)
    length, diameter = 2.0, 0.05
    boom = surface.boom(length, diameter, (1.0, 0.0, 0.0), start_m=(0.05, 0.0, 0.0), **gas)
    areas, torques = [], []
    for roll in np.linspace(0.0, np.pi, 91):
        u = np.array([0.0, np.cos(roll), np.sin(roll)])
        force, torque = aerodynamics.force_and_torque(boom, V * u, RHO)
        areas.append(-float(force @ u) / (RHO * V**2))
        torques.append(torque)
    areas = np.asarray(areas) / (length * diameter)
    assert np.mean(areas) == pytest.approx(1.0, abs=0.003)
    assert areas.min() == pytest.approx(0.948, abs=0.002) and areas.max() == pytest.approx(1.026, abs=0.002)
    # the lever arm: the force acts at the boom's middle, 1.05 m out along x
    force, torque = aerodynamics.force_and_torque(boom, V * np.array([0.0, 1.0, 0.0]), RHO)
    np.testing.assert_allclose(torque, np.cross([1.05, 0.0, 0.0], force), rtol=1e-9, atol=1e-22)
    plate = surface.panel((0.3, 0.2), (0.0, 0.0, 1.0), centre_m=(0.0, 0.2, 0.0), **gas)
    for theta in (0.3, 2.5):  # from the front, then from the back
        u = np.array([np.sin(theta), 0.0, np.cos(theta)])
        force, _ = aerodynamics.force_and_torque(plate, V * u, RHO)
        np.testing.assert_allclose(force, -RHO * V**2 * 0.06 * abs(np.cos(theta)) * u, rtol=1e-12)
