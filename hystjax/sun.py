"""The Sun seen from the Earth (a low-precision ephemeris) and the Earth's shadow on a satellite
(a conical umbra and penumbra).

* :func:`sun_position_eci`: the Sun's geocentric position in ECI (the mean equator and equinox of
  date, the frame of :mod:`hystjax.orbit`), from J. Meeus, *Astronomical Algorithms* (2nd ed.,
  1998), chapter 25, "low accuracy": the geometric mean longitude, mean anomaly and equation of
  the centre of the Sun to second order in time, the aberration (-20.49552 arcsec), and, added
  here, the Earth's monthly displacement about the Earth-Moon barycentre (6.40 arcsec sin D,
  D the Moon's mean elongation). Nutation is left out (the frame is the mean equinox). Against
  ERFA's VSOP87-based ``epv00`` with the annual aberration, rotated to the mean equator and
  equinox of date by ``pmat06``, the direction is within 0.008 deg over 1950-2050
  (``tests/test_sun.py``).
* :func:`shadow_fraction`: the fraction of the Sun's disc seen from the satellite past the Earth,
  treated as a sphere of equatorial radius: the overlap of the two discs of apparent radii
  asin(R_sun / d_sun) and asin(R_earth / r) at their angular separation (O. Montenbruck and E.
  Gill, *Satellite Orbits*, 2000, section 3.4.2). It is 1 in sunlight, 0 in the umbra and in
  between in the penumbra, continuous with a continuous first derivative across each contact,
  so gradients through it are defined; computed with ``where``s whose unused sides are kept
  finite.

Units: SI (m, s), epochs in days since J2000.0 (UT; the 69 s to TT move the Sun by 0.003 arcsec).
"""

from __future__ import annotations

import jax.numpy as jnp

#: Astronomical unit, m (IAU 2012).
AU_M = 1.495978707e11
#: Solar radius, m (IAU 2015 nominal).
SUN_RADIUS_M = 6.957e8
#: Earth's equatorial radius, m (WGS-84), the shadow's sphere.
EARTH_RADIUS_M = 6.378137e6

_DEG = jnp.pi / 180.0
_ARCSEC = _DEG / 3600.0


def sun_position_eci(days_j2000):
    """The Sun's geocentric position, m, in ECI (mean equator and equinox of date), at
    ``days_j2000`` (days since J2000.0; any shape, the result gains a last axis of 3)."""
    t = jnp.asarray(days_j2000) / 36525.0  # Julian centuries
    mean_longitude = (280.46646 + 36000.76983 * t + 0.0003032 * t**2) * _DEG
    anomaly = (357.52911 + 35999.05029 * t - 0.0001537 * t**2) * _DEG
    centre = ((1.914602 - 0.004817 * t - 0.000014 * t**2) * jnp.sin(anomaly)
              + (0.019993 - 0.000101 * t) * jnp.sin(2 * anomaly)
              + 0.000289 * jnp.sin(3 * anomaly)) * _DEG
    elongation = (297.8502 + 445267.1115 * t) * _DEG  # the Moon's, for the barycentre term
    longitude = (mean_longitude + centre - 20.49552 * _ARCSEC
                 + 6.40 * _ARCSEC * jnp.sin(elongation))
    e = 0.016708634 - 0.000042037 * t - 0.0000001267 * t**2
    distance = AU_M * 1.000001018 * (1 - e**2) / (1 + e * jnp.cos(anomaly + centre))
    obliquity = (23.0 + 26.0 / 60.0 + 21.448 / 3600.0
                 - (46.8150 * t + 0.00059 * t**2 - 0.001813 * t**3) / 3600.0) * _DEG
    c, s = jnp.cos(longitude), jnp.sin(longitude)
    return distance[..., None] * jnp.stack(
        [c, jnp.cos(obliquity) * s, jnp.sin(obliquity) * s], axis=-1)


def _safe_sqrt(x):
    ok = x > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, 1.0)), 0.0)


def _safe_acos(x):
    return jnp.arccos(jnp.clip(x, -1.0, 1.0))


def shadow_fraction(r_eci, sun_eci):
    """The fraction of the Sun's disc visible from a satellite at ``r_eci`` (m) with the Sun at
    ``sun_eci`` (m), both geocentric in the same axes (shapes (..., 3)): 1 in sunlight, 0 in the
    umbra (see the module docstring)."""
    to_sun = sun_eci - r_eci
    d_sun = jnp.linalg.norm(to_sun, axis=-1)
    r = jnp.linalg.norm(r_eci, axis=-1)
    a = jnp.arcsin(jnp.minimum(SUN_RADIUS_M / d_sun, 1.0))  # the Sun's apparent radius
    b = jnp.arcsin(jnp.minimum(EARTH_RADIUS_M / r, 1.0))  # the Earth's
    cos_c = -jnp.sum(r_eci * to_sun, axis=-1) / (r * d_sun)
    c = _safe_acos(cos_c)  # separation of the two discs' centres
    # overlap of discs of radii a and b at separation c (the lens area), for |a - b| < c < a + b
    c_ok = jnp.where((c > jnp.abs(a - b)) & (c < a + b), c, 0.5 * (a + b + jnp.abs(a - b)))
    x = (c_ok**2 + a**2 - b**2) / (2 * c_ok)
    y = _safe_sqrt(a**2 - x**2)
    lens = (a**2 * _safe_acos(x / a) + b**2 * _safe_acos((c_ok - x) / b) - c_ok * y)
    partial = 1.0 - lens / (jnp.pi * a**2)
    covered = jnp.where(b >= a, 0.0, 1.0 - (b / a) ** 2)  # c <= |a - b|: inside
    return jnp.where(c >= a + b, 1.0, jnp.where(c <= jnp.abs(a - b), covered, partial))
