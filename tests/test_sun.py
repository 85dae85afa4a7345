"""The Sun's ephemeris against ERFA (the IAU SOFA library's VSOP87-based ``epv00``), and the
Earth's conical shadow against the geometry of the two discs."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hystjax import sun

C_AU_PER_DAY = 173.1446326846693  # the speed of light, AU/day


def _erfa_apparent_sun(days):
    """The Sun's geocentric direction, with the annual aberration, in the mean equator and
    equinox of date, and its distance (AU), by ERFA."""
    import erfa  # the IAU SOFA library (pyerfa, [test] extra)

    heliocentric, barycentric = erfa.epv00(2451545.0, days)
    u = -heliocentric[0] / np.linalg.norm(heliocentric[0])
    v = barycentric[1] / C_AU_PER_DAY
    apparent = u + v - np.dot(u, v) * u
    return erfa.pmat06(2451545.0, days) @ (apparent / np.linalg.norm(apparent)), np.linalg.norm(
        heliocentric[0])


def test_the_sun_is_within_a_hundredth_of_a_degree_of_erfa_1950_to_2050():
    days = np.random.default_rng(3).uniform(-50 * 365.25, 50 * 365.25, 400)
    ours = np.asarray(jax.jit(sun.sun_position_eci)(days))
    angles, ratios = [], []
    for d, p in zip(days, ours):
        direction, distance = _erfa_apparent_sun(d)
        angles.append(np.degrees(np.arccos(np.clip(direction @ p / np.linalg.norm(p), -1, 1))))
        ratios.append(np.linalg.norm(p) / (distance * sun.AU_M))
    print(f"largest angle from ERFA {max(angles):.4f} deg; distance ratio "
          f"{min(ratios):.6f}..{max(ratios):.6f}")
    assert max(angles) < 0.01
    assert max(abs(np.asarray(ratios) - 1)) < 1e-4


def _satellite_behind(angle_rad, radius_m=7.0e6):
    """A satellite in the plane of the Sun's direction (+x), at ``angle_rad`` from the
    anti-Sun point; the Sun at 1 AU along +x."""
    angle_rad = jnp.asarray(angle_rad)
    pos = radius_m * jnp.stack([-jnp.cos(angle_rad), jnp.sin(angle_rad), jnp.zeros_like(angle_rad)], -1)
    return pos, jnp.broadcast_to(jnp.asarray([sun.AU_M, 0.0, 0.0]), pos.shape)


def test_the_shadow_is_full_sun_umbra_and_a_penumbra_between():
    radius = 7.0e6
    b = np.arcsin(sun.EARTH_RADIUS_M / radius)  # the Earth's apparent radius
    a = np.arcsin(sun.SUN_RADIUS_M / (sun.AU_M + radius))  # about the Sun's
    angles = np.concatenate([np.linspace(0, b - a - 1e-4, 20), np.linspace(b - a, b + a, 400),
                             np.linspace(b + a + 1e-4, np.pi, 50)])
    nu = np.asarray(sun.shadow_fraction(*_satellite_behind(angles, radius)))
    assert np.all(nu[:20] == 0) and np.all(nu[-50:] == 1)  # the umbra and the sunlit side
    penumbra = nu[20:420]
    assert np.all(np.diff(penumbra) >= -1e-15) and penumbra[0] < 1e-3 and penumbra[-1] > 1 - 1e-3
    # the Sun's centre on the Earth's limb: about half the disc (the limb is nearly straight
    # across the small solar disc)
    half = float(sun.shadow_fraction(*_satellite_behind(np.array(b), radius)))
    assert 0.45 < half < 0.55
    # the penumbra's width is the Sun's apparent diameter
    inside = angles[20:420][(penumbra > 1e-6) & (penumbra < 1 - 1e-6)]
    assert inside.max() - inside.min() == pytest.approx(2 * a, rel=0.02)


def test_the_shadow_fraction_has_finite_gradients_that_match_differences():
    radius = 7.0e6
    b = np.arcsin(sun.EARTH_RADIUS_M / radius)
    def f(angle):
        return sun.shadow_fraction(*_satellite_behind(angle, radius))

    grad = jax.grad(f)
    for angle in (b - 0.002, b, b + 0.003, 1.0, 0.1):  # penumbra, limb, penumbra, sunlit, umbra
        g = float(grad(jnp.asarray(angle)))
        h = 1e-7
        fd = (float(f(angle + h)) - float(f(angle - h))) / (2 * h)
        assert np.isfinite(g) and g == pytest.approx(fd, rel=1e-4, abs=1e-6), angle


@pytest.mark.slow
def test_the_outputs_carry_the_sun_and_the_shadow(nwl):
    """Along an orbit the satellite passes through the Earth's shadow: the shadow fraction
    is 0 exactly where the Sun's direction points into the Earth, and the Sun's body-axes
    direction is a unit vector that the attitude turns."""
    import dataclasses

    from hystjax import attitude, simulator

    # the polar orbit turned so that its plane holds the Sun: the longest night there is
    s_ra = np.arctan2(*np.asarray(sun.sun_position_eci(nwl.params.orbit.epoch))[[1, 0]])
    params = dataclasses.replace(nwl.params, orbit=dataclasses.replace(
        nwl.params.orbit, raan=jnp.asarray(s_ra)))
    config = dataclasses.replace(nwl.config, dt=30.0, steps_per_save=2)
    s0 = simulator.initial_state(params, config, **nwl.initial)
    _, obs = jax.jit(lambda s: simulator.simulate(params, config, s, 100))(s0)
    nu, s_body = np.asarray(obs["shadow_fraction"]), np.asarray(obs["sun_body"])
    np.testing.assert_allclose(np.linalg.norm(s_body, axis=-1), 1.0, atol=1e-14)
    assert nu.min() == 0 and nu.max() == 1  # an orbit of 5895 s in 6000 s: day and night
    # where it is dark, the line to the Sun passes within the Earth's radius of its centre
    r = np.asarray(obs["position_eci"])
    s_eci = np.einsum("tji,tj->ti", np.asarray(jax.vmap(attitude.dcm)(obs["quaternion"])), s_body)
    closest = np.linalg.norm(r - np.sum(r * s_eci, -1, keepdims=True) * s_eci, axis=-1)
    behind = np.sum(r * s_eci, -1) < 0
    dark, lit = nu == 0, nu == 1
    assert np.all(behind[dark] & (closest[dark] < sun.EARTH_RADIUS_M))
    assert np.all(~behind[lit] | (closest[lit] > sun.EARTH_RADIUS_M))


def test_a_circular_orbits_eclipse_begins_and_ends_at_the_cone_and_cylinder_times():
    """A 600 km polar orbit whose plane holds the Sun (RAAN = the Sun's right ascension at the
    epoch; no J2 node drift at 90 deg): the satellite starts under the Sun and passes behind the
    Earth half an orbit later. The umbra lasts 2 (b - a) / n and the whole shadow, penumbra
    included, 2 (b + a) / n, with b = asin(R_E / r) and a the Sun's apparent radius (cones from
    the Earth's limb); the shadow is half deep where the satellite crosses the cylinder of the
    Earth's radius along the Sun line."""
    from hystjax import environment, orbit

    epoch = "2021-03-20T09:37:00"  # the March equinox: the Sun on the equator
    o = orbit.Orbit.from_altitudes(600.0, 600.0, 90.0, epoch=epoch, raan_deg=float(np.degrees(
        np.arctan2(*np.asarray(sun.sun_position_eci(orbit.j2000_days(epoch)))[[1, 0]]))))
    period = float(o.period)
    t = np.arange(0.0, period, 0.25)
    env = environment.at(environment.plan(o, "dipole", sun=True), jnp.asarray(t))
    nu = np.asarray(env.sun_visible)
    r = np.asarray(env.r_eci)
    radius = float(np.linalg.norm(r[0]))
    b = np.arcsin(sun.EARTH_RADIUS_M / radius)
    a = np.arcsin(sun.SUN_RADIUS_M / np.linalg.norm(np.asarray(env.sun_eci[0])))
    n = 2 * np.pi / period

    def duration(mask):
        k = np.flatnonzero(mask)
        assert k.size and np.all(np.diff(k) == 1)  # one stretch
        return (k[-1] - k[0] + 1) * 0.25

    assert duration(nu == 0.0) == pytest.approx(2 * (b - a) / n, abs=0.6)  # 0.25 s samples
    assert duration(nu < 1.0) == pytest.approx(2 * (b + a) / n, abs=0.6)
    assert 2 * (b + a) / n - 2 * (b - a) / n > 15.0  # the penumbra's two crossings, each ~9 s
    # the cylinder: distance from the Sun line below R_E on the night side
    s_hat = np.asarray(env.sun_eci) / np.linalg.norm(np.asarray(env.sun_eci), axis=1, keepdims=True)
    along = np.sum(r * s_hat, axis=1)
    across = np.linalg.norm(r - along[:, None] * s_hat, axis=1)
    inside = np.flatnonzero((along < 0) & (across < sun.EARTH_RADIUS_M))
    for k in (inside[0], inside[-1]):
        assert 0.45 < nu[k] < 0.55
