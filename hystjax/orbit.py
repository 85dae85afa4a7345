"""Keplerian orbit with a precessing node, Earth rotation and geodetic coordinates.

Section 4.1.3 of the GE report: the centre of mass traces a circular or elliptical path about the
geocentre, the orbit plane keeps its inclination, and the line of nodes precesses at a constant
rate. Here the ellipse is solved analytically at any time (Kepler's equation by a fixed number of
Newton iterations, so it is differentiable and vmappable), the node precesses at a constant rate
(default: the J2 secular rate), and the Earth turns at the sidereal rate from the Greenwich mean
sidereal angle of the epoch, so that geographic latitude, longitude and altitude are known along
the orbit.

Frames: ECI is the mean equator and equinox frame (x to the vernal equinox, z to the north
pole); ECEF is Earth-fixed (x to the Greenwich meridian). Units are SI: metres, seconds,
radians; epochs are days since J2000.0 (2000-01-01 12:00 UT).
"""

from __future__ import annotations

import datetime as _dt

import jax
import jax.numpy as jnp
import numpy as np

from . import _pytree

MU_EARTH = 3.986004418e14  # m^3/s^2
R_EARTH_EQ = 6378137.0  # m, WGS-84 equatorial radius
F_WGS84 = 1.0 / 298.257223563
J2 = 1.08262668e-3
EARTH_ROTATION_RATE = 7.2921158553e-5  # rad/s (sidereal)
DAYS_PER_JULIAN_YEAR = 365.25
_J2000 = _dt.datetime(2000, 1, 1, 12, 0, 0)
_KEPLER_ITERATIONS = 12


def j2000_days(when: _dt.datetime | str) -> float:
    """Days since J2000.0 (2000-01-01 12:00 UT) of a UTC datetime or ISO-8601 string."""
    if isinstance(when, str):
        when = _dt.datetime.fromisoformat(when.replace("Z", "+00:00"))
    if when.tzinfo is not None:
        when = when.astimezone(_dt.timezone.utc).replace(tzinfo=None)
    return (when - _J2000).total_seconds() / 86400.0


def days_to_datetime(days_j2000: float) -> _dt.datetime:
    """The UTC datetime (naive) of an epoch in days since J2000.0; the inverse of
    :func:`j2000_days` to a microsecond."""
    return _J2000 + _dt.timedelta(days=float(days_j2000))


def decimal_year(days_j2000):
    """Decimal year (as used by IGRF) of an epoch in days since J2000.0, Julian years."""
    return 2000.0 + (days_j2000 + 0.5) / DAYS_PER_JULIAN_YEAR


def gmst_rad(days_j2000):
    """Greenwich mean sidereal angle, rad (IAU 1982 expression to first order in time; good to
    a fraction of a second of time over decades)."""
    deg = 280.46061837 + 360.98564736629 * days_j2000
    return jnp.deg2rad(jnp.mod(deg, 360.0))


@_pytree.dataclass
class Orbit:
    """Orbital elements at the epoch; all fields are arrays (trainable, vmappable).

    Attributes:
        semi_major_axis: m.
        eccentricity: dimensionless, 0 <= e < 1.
        inclination: rad.
        raan: right ascension of the ascending node at the epoch, rad.
        raan_rate: node precession rate, rad/s.
        arg_perigee: argument of perigee, rad (held constant).
        mean_anomaly: mean anomaly at the epoch, rad.
        epoch: days since J2000.0 (UT) at t = 0.
    """

    semi_major_axis: jax.Array
    eccentricity: jax.Array
    inclination: jax.Array
    raan: jax.Array
    raan_rate: jax.Array
    arg_perigee: jax.Array
    mean_anomaly: jax.Array
    epoch: jax.Array

    @classmethod
    def from_apsides(
        cls,
        apogee_radius_m,
        perigee_radius_m,
        inclination_deg,
        *,
        raan_deg=0.0,
        arg_perigee_deg=0.0,
        true_anomaly_deg=0.0,
        epoch="2025-01-01T00:00:00",
        raan_rate_rad_s=None,
    ) -> "Orbit":
        """An orbit from its geocentric apogee and perigee radii (m), as in the report's Set 2.

        Args:
            apogee_radius_m, perigee_radius_m: geocentric distances, m.
            inclination_deg: degrees.
            raan_deg: right ascension of the ascending node at the epoch, degrees.
            arg_perigee_deg: argument of perigee, degrees.
            true_anomaly_deg: true anomaly at the epoch (injection), degrees.
            epoch: UTC datetime or ISO string, or days since J2000.0 (float).
            raan_rate_rad_s: node precession rate, rad/s; default the J2 secular rate.
        """
        ra, rp = float(apogee_radius_m), float(perigee_radius_m)
        if not (ra >= rp > 0):
            raise ValueError(f"need apogee radius >= perigee radius > 0 m, got {ra!r}, {rp!r}")
        if rp < R_EARTH_EQ:
            raise ValueError(f"perigee radius {rp:.0f} m is inside the Earth (radius {R_EARTH_EQ:.0f} m)")
        a = 0.5 * (ra + rp)
        e = (ra - rp) / (ra + rp)
        inc = np.deg2rad(float(inclination_deg))
        nu = np.deg2rad(float(true_anomaly_deg))
        ecc_anom = 2.0 * np.arctan2(np.sqrt(1 - e) * np.sin(nu / 2), np.sqrt(1 + e) * np.cos(nu / 2))
        mean = ecc_anom - e * np.sin(ecc_anom)
        if raan_rate_rad_s is None:
            raan_rate_rad_s = j2_raan_rate(a, e, inc)
        epoch_days = epoch if isinstance(epoch, (int, float)) else j2000_days(epoch)
        f = lambda x: jnp.asarray(np.float64(x))  # noqa: E731  (strong dtype: no recompiles)
        return cls(f(a), f(e), f(inc), f(np.deg2rad(float(raan_deg))), f(raan_rate_rad_s),
                   f(np.deg2rad(float(arg_perigee_deg))), f(mean), f(epoch_days))

    @classmethod
    def from_elements(cls, semi_major_axis_m, eccentricity, inclination_deg, **kwargs) -> "Orbit":
        """An orbit from its semi-major axis (m) and eccentricity; other keywords as
        :meth:`from_apsides`."""
        a, e = float(semi_major_axis_m), float(eccentricity)
        if not 0.0 <= e < 1.0:
            raise ValueError(f"eccentricity must be in [0, 1), got {e!r}")
        return cls.from_apsides(a * (1 + e), a * (1 - e), inclination_deg, **kwargs)

    @classmethod
    def from_altitudes(cls, apogee_km, perigee_km, inclination_deg, **kwargs) -> "Orbit":
        """An orbit from apogee and perigee altitudes above the equatorial radius, km."""
        return cls.from_apsides(R_EARTH_EQ + 1e3 * float(apogee_km), R_EARTH_EQ + 1e3 * float(perigee_km),
                                inclination_deg, **kwargs)

    @property
    def mean_motion(self):
        """Mean motion n, rad/s."""
        return jnp.sqrt(MU_EARTH / self.semi_major_axis**3)

    @property
    def period(self):
        """Keplerian period, s."""
        return 2.0 * jnp.pi / self.mean_motion


def j2_raan_rate(a_m, e, inclination_rad):
    """Secular node precession rate due to J2, rad/s: -3/2 n J2 (R/p)^2 cos i."""
    n = np.sqrt(MU_EARTH / a_m**3)
    p = a_m * (1 - e**2)
    return float(-1.5 * n * J2 * (R_EARTH_EQ / p) ** 2 * np.cos(inclination_rad))


def _rot1(angle):
    """R1(angle) (..., 3, 3): the frame turned by +angle about x (leading axes of ``angle``)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    one, zero = jnp.ones_like(c), jnp.zeros_like(c)
    rows = [jnp.stack([one, zero, zero], -1), jnp.stack([zero, c, s], -1), jnp.stack([zero, -s, c], -1)]
    return jnp.stack(rows, -2)


def _rot3(angle):
    """R3(angle) (..., 3, 3): the frame turned by +angle about z (leading axes of ``angle``)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    one, zero = jnp.ones_like(c), jnp.zeros_like(c)
    rows = [jnp.stack([c, s, zero], -1), jnp.stack([-s, c, zero], -1), jnp.stack([zero, zero, one], -1)]
    return jnp.stack(rows, -2)


def state_eci(orbit: Orbit, t):
    """Position (m) and velocity (m/s) in ECI at time t (s after the epoch)."""
    e = orbit.eccentricity
    a = orbit.semi_major_axis
    n = orbit.mean_motion
    mean = orbit.mean_anomaly + n * t
    ecc = mean + e * jnp.sin(mean)
    for _ in range(_KEPLER_ITERATIONS):  # Newton on E - e sin E = M (fixed count: differentiable)
        ecc = ecc - (ecc - e * jnp.sin(ecc) - mean) / (1.0 - e * jnp.cos(ecc))
    cos_e, sin_e = jnp.cos(ecc), jnp.sin(ecc)
    root = jnp.sqrt(1.0 - e**2)
    r_pf = jnp.stack([a * (cos_e - e), a * root * sin_e, jnp.zeros_like(a)])
    edot = n / (1.0 - e * cos_e)
    v_pf = jnp.stack([-a * sin_e * edot, a * root * cos_e * edot, jnp.zeros_like(a)])
    raan = orbit.raan + orbit.raan_rate * t
    # perifocal -> ECI: R3(-raan) R1(-i) R3(-argp)
    rot = _rot3(-raan) @ _rot1(-orbit.inclination) @ _rot3(-orbit.arg_perigee)
    # the node's precession adds raan_rate * z x r to the inertial velocity
    r = rot @ r_pf
    v = rot @ v_pf + jnp.cross(jnp.stack([0.0 * raan, 0.0 * raan, orbit.raan_rate + 0.0 * raan]), r)
    return r, v


def eci_to_ecef_matrix(orbit: Orbit, t):
    """Rotation matrix taking ECI components to ECEF at time t (s after the epoch)."""
    return _rot3(gmst_rad(orbit.epoch + t / 86400.0))


def geodetic(position_ecef_m):
    """Geodetic latitude (rad), longitude (rad) and altitude (m) above the WGS-84 ellipsoid of an
    Earth-fixed position (m), by Bowring's method with two refinements."""
    x, y, z = position_ecef_m[..., 0], position_ecef_m[..., 1], position_ecef_m[..., 2]
    a = R_EARTH_EQ
    b = a * (1 - F_WGS84)
    e2 = 1 - (b / a) ** 2
    ep2 = (a / b) ** 2 - 1
    p = jnp.sqrt(x**2 + y**2)
    lon = jnp.arctan2(y, x)
    beta = jnp.arctan2(z * a, p * b)
    for _ in range(3):
        lat = jnp.arctan2(z + ep2 * b * jnp.sin(beta) ** 3, p - e2 * a * jnp.cos(beta) ** 3)
        beta = jnp.arctan2((1 - F_WGS84) * jnp.sin(lat), jnp.cos(lat))
    sin_lat = jnp.sin(lat)
    n_rad = a / jnp.sqrt(1 - e2 * sin_lat**2)
    alt = p * jnp.cos(lat) + (z + e2 * n_rad * sin_lat) * sin_lat - n_rad
    return lat, lon, alt


def orbital_frame(r_eci, v_eci):
    """Rows: the orbital (local-vertical) frame's axes in ECI: R (radial, outward: zenith),
    P (in the orbit plane, perpendicular to R, in the direction of motion), Q (orbit normal,
    R x P). Returns the 3x3 matrix taking ECI components to orbital components."""
    r_hat = r_eci / jnp.linalg.norm(r_eci)
    h = jnp.cross(r_eci, v_eci)
    q_hat = h / jnp.linalg.norm(h)
    p_hat = jnp.cross(q_hat, r_hat)
    return jnp.stack([r_hat, p_hat, q_hat])


def orbital_rate(r_eci, v_eci):
    """Angular velocity of the orbital frame relative to ECI, in ECI components, rad/s: the
    orbit rate h / r^2 about the orbit normal (exact for the frame of orbital_frame, ignoring
    the much smaller rotation due to node precession)."""
    h = jnp.cross(r_eci, v_eci)
    return h / jnp.sum(r_eci**2)
