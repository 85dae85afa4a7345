"""Tests of hystjax.geomag: IGRF-14 against ppigrf, the centred dipole, derivatives, batching."""

import jax

jax.config.update("jax_enable_x64", True)

import importlib.util  # noqa: E402
import json  # noqa: E402
from pathlib import Path  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from hystjax import geomag  # noqa: E402

A = geomag.REFERENCE_RADIUS_KM
DATA = Path(geomag.__file__).parent / "data" / "igrf14.json"

field_sph = jax.jit(geomag.igrf_field_spherical, static_argnames="max_degree")
field_ecef = jax.jit(geomag.igrf_field_ecef, static_argnames="max_degree")
dipole = jax.jit(geomag.dipole_field_ecef)


def sph_to_ecef(b_r, b_theta, b_phi, theta, phi):
    """Geocentric (up, south, east) components to Earth-fixed Cartesian ones (numpy)."""
    st, ct, sp, cp = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
    b_s = b_r * st + b_theta * ct  # in the equatorial plane, away from the axis
    return np.stack([b_s * cp - b_phi * sp, b_s * sp + b_phi * cp, b_r * ct - b_theta * st], -1)


def ecef(r, theta, phi):
    return np.stack([r * np.sin(theta) * np.cos(phi), r * np.sin(theta) * np.sin(phi),
                     r * np.cos(theta)], -1)


def ppigrf_decimal_years(ppigrf, years):
    """ppigrf's datetimes for decimal ``years`` and the decimal years hystjax must use for them.

    ppigrf turns a decimal year into a datetime as year start + frac * (365 or 366) days
    (``yearfrac_to_datetime``, a python datetime, so microseconds) and interpolates its
    coefficient table, indexed by 1 January of each epoch year (2030 included: its SHC file
    holds the 2030 prediction), linearly in *elapsed time* (pandas ``interpolate(method='time')``).
    Intervals are 1826 or 1827 days, so that is not linear in decimal years (up to 0.6 day off;
    passing the decimal years straight to hystjax differs by up to ~0.2 nT, more than the
    tolerance).  To compare the same model we hand hystjax the epoch-relative
    time of ppigrf's datetime: t = t_k + 5 * (date - epoch_k) / (epoch_{k+1} - epoch_k).
    """
    dates = ppigrf.ppigrf.yearfrac_to_datetime(np.asarray(years))
    ns = np.array(dates, dtype="datetime64[ns]").astype(np.int64)
    epochs = np.arange(1900.0, 2030.1, 5.0)
    epoch_ns = np.array([np.datetime64(f"{int(e)}-01-01", "ns") for e in epochs]).astype(np.int64)
    k = np.clip(np.searchsorted(epoch_ns, ns, side="right") - 1, 0, len(epochs) - 2)
    frac = (ns - epoch_ns[k]) / (epoch_ns[k + 1] - epoch_ns[k])
    return list(dates), epochs[k] + 5.0 * frac


N_POINTS = 1000  # one batch shape for the reference comparison and the vmap check


def random_points(rng, n=N_POINTS, r_max=8500.0):
    """r (km), colatitude, longitude (rad) uniform on spheres, decimal years 1900-2030."""
    r, theta = rng.uniform(A, r_max, n), np.arccos(rng.uniform(-1.0, 1.0, n))
    phi, years = rng.uniform(-np.pi, np.pi, n), rng.uniform(1900.0, 2030.0, n)
    return r, theta, phi, years


def test_matches_ppigrf():
    import ppigrf  # the IGRF reference: a required test dependency ([test] extra), never skipped
    rng = np.random.default_rng(2025)
    r, _, _, _ = random_points(rng)
    theta = np.degrees(np.arccos(rng.uniform(-1.0, 1.0, N_POINTS)))  # uniform on the sphere
    theta[:40] = rng.uniform(1e-9, 1e-6, 40)  # ppigrf divides by sin(theta): not exactly 0
    theta[40:80] = 180.0 - rng.uniform(1e-9, 1e-6, 40)
    theta[80:90] = [1e-3, 0.1, 1.0, 89.0, 90.0, 91.0, 179.0, 179.9, 179.999, 45.0]
    phi = rng.uniform(-180.0, 360.0, N_POINTS)
    years = rng.uniform(1965.0, 2030.0, N_POINTS)
    years[:14] = np.arange(1965.0, 2030.1, 5.0)  # on the epochs, 2025.0 and 2030.0 included
    years[14:200] = rng.uniform(2025.0, 2030.0, 186)  # secular-variation interval
    dates, t = ppigrf_decimal_years(ppigrf, years)
    assert np.all(t[:14] == years[:14]) and np.max(np.abs(t - years)) < 3 / 365

    ref = ppigrf.igrf_gc(r, theta, phi, dates)  # each (dates, points): take the diagonal
    ref = np.stack([np.diagonal(c) for c in ref], -1)
    th, ph = np.radians(theta), np.radians(phi)
    ours = np.stack(field_sph(r, th, ph, t), -1)
    assert np.all(np.isfinite(ours))
    err = np.abs(ours - ref)
    print(f"max |hystjax - ppigrf| = {err.max():.2e} nT")
    assert err.max() < 0.1, f"max |dB| {err.max():.3g} nT at point {np.argmax(err.max(-1))}"
    # The Earth-fixed evaluator agrees with the same reference rotated to Earth-fixed axes.
    b = field_ecef(ecef(r, th, ph), t)
    assert np.abs(b - sph_to_ecef(*ref.T, th, ph)).max() < 0.1


def test_vmap_equals_loop():
    r, theta, phi, years = random_points(np.random.default_rng(7))
    positions = ecef(r, theta, phi)
    batched = np.asarray(jax.jit(jax.vmap(geomag.igrf_field_ecef))(positions, years))
    np.testing.assert_allclose(batched, field_ecef(positions, years), rtol=1e-12, atol=1e-9)
    for i in (0, 1, 499, 999):
        np.testing.assert_allclose(batched[i], field_ecef(positions[i], years[i]),
                                   rtol=1e-12, atol=1e-9)
    sph = np.stack(jax.jit(jax.vmap(geomag.igrf_field_spherical))(r, theta, phi, years), -1)
    np.testing.assert_allclose(sph, np.stack(field_sph(r, theta, phi, years), -1),
                               rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(sph, np.stack([np.sum(batched * e, -1) for e in
                                              geomag.spherical_basis(theta, phi)], -1),
                               rtol=1e-12, atol=1e-9)


def test_degree_one_is_the_centred_dipole():
    r, theta, phi, years = random_points(np.random.default_rng(1), r_max=50000.0)
    want = np.asarray(dipole(ecef(r, theta, phi), years))
    got = sph_to_ecef(*(np.asarray(c) for c in field_sph(r, theta, phi, years, max_degree=1)),
                      theta, phi)
    assert np.all(np.abs(got - want) < 1e-9 * np.linalg.norm(want, axis=-1, keepdims=True))


def test_dipole_geometry_and_moment():
    c = geomag.load_igrf()
    b0 = np.sqrt(c.g[-1, 1, 0] ** 2 + c.g[-1, 1, 1] ** 2 + c.h[-1, 1, 1] ** 2)  # 2025, nT
    m = np.asarray(geomag.dipole_moment_ecef(2025.0))
    assert 7.6e22 < np.linalg.norm(m) < 7.8e22  # A m^2
    m_hat = m / np.linalg.norm(m)
    # The boreal geomagnetic pole is at -m_hat: about 80.8 N, 72.8 W in 2025.
    lat, lon = np.degrees(np.arcsin(-m_hat[2])), np.degrees(np.arctan2(-m_hat[1], -m_hat[0]))
    assert 80.5 < lat < 81.0 and -73.5 < lon < -72.0
    equator = np.cross(m_hat, [0.0, 0.0, 1.0])
    equator /= np.linalg.norm(equator)
    radii = np.array([A, 7000.0, 42164.0])[:, None, None]
    b = np.asarray(jax.jit(geomag.dipole_field_ecef)(radii * np.stack([m_hat, -m_hat, equator]),
                                                     2025.0))
    b_pole, b_south, b_eq = b[:, 0], b[:, 1], b[:, 2]
    f_eq = np.linalg.norm(b_eq, axis=-1, keepdims=True)
    np.testing.assert_allclose(f_eq, b0 * (A / radii[:, 0]) ** 3, rtol=1e-12)
    for b_axis in (b_pole, b_south):  # the textbook factor 2 between pole and equator
        np.testing.assert_allclose(np.linalg.norm(b_axis, axis=-1, keepdims=True), 2 * f_eq,
                                   rtol=1e-12)
    np.testing.assert_allclose(b_eq, -f_eq * m_hat, atol=1e-9 * f_eq.max())  # antiparallel to m
    np.testing.assert_allclose(b_pole, 2 * f_eq * m_hat, atol=1e-9 * f_eq.max())


def test_surface_intensity_range_2025():
    theta, phi = np.meshgrid(np.radians(np.arange(0.0, 180.01, 1.0)),
                             np.radians(np.arange(0.0, 360.0, 1.0)), indexing="ij")
    f = np.linalg.norm(field_ecef(ecef(A, theta, phi), 2025.0), axis=-1)
    assert 21_500 < f.min() < 22_500  # South Atlantic Anomaly, ~22,100 nT
    assert 66_000 < f.max() < 67_500  # south of Australia, ~66,600 nT


def intensity_sq(position):
    """|B|^2 (nT^2) in 2025 at an Earth-fixed position (km)."""
    return jnp.sum(geomag.igrf_field_ecef(position, 2025.0) ** 2)


def test_gradient_of_intensity():
    value_and_grad = jax.jit(jax.value_and_grad(intensity_sq))
    # Both poles (exactly on the axis) and a random point; the steps are km.
    for x in np.array([[0.0, 0.0, 7000.0], [0.0, 0.0, -A], [3012.5, -4400.1, 4567.8]]):
        got = np.asarray(value_and_grad(x)[1])
        assert np.all(np.isfinite(got))
        steps = x + 1e-2 * np.concatenate([np.eye(3), -np.eye(3)])
        f = np.array([float(value_and_grad(s)[0]) for s in steps])
        want = (f[:3] - f[3:]) / 2e-2
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6 * np.abs(want).max())


def test_spherical_derivatives_at_the_poles():
    def components(theta, phi):
        return jnp.stack(geomag.igrf_field_spherical(6800.0, theta, phi, 2020.0))

    evaluate = jax.jit(components)
    jac = jax.jit(jax.jacrev(components, argnums=(0, 1)))  # jax.grad of each component
    h = 1e-5  # the model is analytic in theta, so theta +- h is fine at the poles too
    for theta in (0.0, np.pi):
        for phi in (0.0, 1.0):
            d_theta, d_phi = (np.asarray(d) for d in jac(theta, phi))
            assert np.all(np.isfinite(d_theta)) and np.all(np.isfinite(d_phi))
            fd = (evaluate(theta + h, phi) - evaluate(theta - h, phi)) / (2 * h)
            np.testing.assert_allclose(d_theta, fd, rtol=1e-6, atol=1e-4)
    # On the axis the field is one vector: B_r = B_z is the same for every longitude.
    b_r = [evaluate(0.0, phi)[0] for phi in (0.0, 1.0, 2.0)]
    np.testing.assert_allclose(b_r, b_r[0], rtol=1e-13)


def test_coefficients_interpolation():
    c = geomag.load_igrf()
    assert c is geomag.load_igrf() and c.g.dtype == jnp.float64
    assert c.degree == 13 and c.g.shape == (26, 14, 14) and c.h_sv.shape == (14, 14)
    np.testing.assert_array_equal(c.epochs, np.arange(1900.0, 2025.1, 5.0))
    extra = np.array([2002.5, 2026.3, 2029.99, 2030.0, 2032.0])
    g, h = (np.asarray(a) for a in jax.jit(geomag.igrf_coefficients)(
        np.concatenate([c.epochs, extra])))
    np.testing.assert_array_equal(g[:26], c.g)  # exactly the table on the epochs
    np.testing.assert_array_equal(h[:26], c.h)
    np.testing.assert_allclose(g[26], (c.g[20] + c.g[21]) / 2, rtol=1e-15, atol=1e-12)
    # After 2025.0: the last epoch plus the secular variation, also beyond 2030 (no clamping).
    dt = (extra[1:] - 2025.0)[:, None, None]
    np.testing.assert_allclose(g[27:], c.g[-1] + c.g_sv * dt, rtol=1e-14, atol=1e-11)
    np.testing.assert_allclose(h[27:], c.h[-1] + c.h_sv * dt, rtol=1e-14, atol=1e-11)
    # IGRF-14 in 2025.0: g10, g11, h11 and their secular variation (nT, nT/yr).
    assert (g[25, 1, 0], g[25, 1, 1], h[25, 1, 1]) == (-29350.0, -1410.3, 4545.5)
    assert (c.g_sv[1, 0], c.g_sv[1, 1], c.h_sv[1, 1]) == (12.6, 10.0, -21.5)
    assert geomag.IGRF_VALID_YEARS == (1900.0, 2030.0)
    rate = jax.jit(jax.vmap(jax.grad(lambda y: geomag.igrf_coefficients(y)[0][1, 0])))
    np.testing.assert_allclose(rate(np.array([1890.0, 1901.0, 2027.0, 2040.0])),
                               [(c.g[1, 1, 0] - c.g[0, 1, 0]) / 5] * 2 + [12.6] * 2, rtol=1e-12)


def test_packaged_json():
    doc = json.loads(DATA.read_text())
    assert doc["format"] == "hystjax-igrf/1" and doc["model"] == "IGRF-14"
    assert "10.5281/zenodo.14012302" in doc["source"] and doc["licence"]
    assert doc["sv_epoch_end"] == 2030.0 and doc["degree"] == 13
    g, h = np.array(doc["g"]), np.array(doc["h"])
    upper = np.triu(np.ones((14, 14), bool), 1)
    assert np.all(g[:, upper] == 0) and np.all(h[:, upper] == 0)
    assert np.all(h[:, :, 0] == 0) and np.all(g[:, 0, 0] == 0)
    # Reproducible from the IAGA file shipped with ppigrf (which we do not store).
    import ppigrf  # a required test dependency ([test] extra), never skipped
    shc = Path(ppigrf.__file__).parent / "IGRF14.shc"
    spec = importlib.util.spec_from_file_location(
        "make_igrf_data", Path(__file__).parents[1] / "tools" / "make_igrf_data.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.to_json(*tool.read_shc(shc), shc.name) == DATA.read_text()


def test_closed_form_field_is_minus_the_gradient_of_the_potential():
    """The closed-form sums (Cunningham's recursion, Montenbruck & Gill eq. 3.33) against the
    automatic gradient of the potential, an independent recursion (Schmidt, in R_n^m), at every
    truncation degree, on the polar axis and with one date per point."""
    rng = np.random.default_rng(11)
    r, theta, phi, years = random_points(rng, n=200, r_max=40000.0)
    positions = ecef(r, theta, phi)
    positions[:2] = [[0.0, 0.0, 7000.0], [0.0, 0.0, -A]]
    for degree in (1, 2, 5, 13):
        got = np.asarray(field_ecef(positions, years, max_degree=degree))
        def potential(p, t, degree=degree):
            return geomag.igrf_potential_ecef(p, t, max_degree=degree)

        want = -np.asarray(jax.jit(jax.vmap(jax.grad(potential)))(positions, years))
        scale = np.linalg.norm(want, axis=-1, keepdims=True)
        assert np.all(np.abs(got - want) < 1e-12 * scale), (degree, np.abs(got - want).max())
