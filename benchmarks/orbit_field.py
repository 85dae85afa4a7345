"""A realistic-looking field history along a satellite's rods, for benchmarks and examples.

A stand-in for the simulator's field, cheap and independent of it: a tilted centred dipole
(0.30 G equatorial surface field, 11 deg tilt, turning with the Earth) seen from a circular
orbit, projected on rods along the body Y and Z axes of a gravity-gradient satellite that
librates in pitch and roll about the local vertical with slowly decaying amplitude. In free
space the field in oersted equals the flux density in gauss, so the values are H in Oe.
"""

from __future__ import annotations

import numpy as np

R_EARTH_KM = 6371.2
B0_GAUSS = 0.30  # equatorial surface field of the centred dipole
TILT_DEG = 11.0
EARTH_RATE = 2 * np.pi / 86164.1  # rad/s


def orbit_field(
    n_orbits: float,
    steps_per_orbit: int,
    *,
    altitude_km: float = 600.0,
    inclination_deg: float = 60.0,
    libration_deg: tuple[float, float] = (40.0, 3.0),
    seed: int = 0,
) -> np.ndarray:
    """Field along a Y rod and a Z rod, Oe, shape (steps, 2).

    Args:
        n_orbits: length of the history, orbits.
        steps_per_orbit: accepted steps per orbit.
        altitude_km: circular-orbit altitude, km.
        inclination_deg: orbit inclination, degrees.
        libration_deg: (initial, final) libration amplitude, degrees; the amplitude decays
            exponentially between them over the run.
        seed: picks the libration phases and the node/Earth angles.
    """
    rng = np.random.default_rng(seed)
    r_km = R_EARTH_KM + altitude_km
    mu = 398600.4418  # km^3/s^2
    n = np.sqrt(mu / r_km**3)  # rad/s
    steps = int(round(n_orbits * steps_per_orbit))
    t = np.arange(steps) * (2 * np.pi / n) / steps_per_orbit
    u = n * t + rng.uniform(0, 2 * np.pi)  # argument of latitude
    node = rng.uniform(0, 2 * np.pi)
    inc = np.radians(inclination_deg)
    # orbit frame in inertial axes: radial R, along-track P, orbit normal Q
    cn, sn, ci, si = np.cos(node), np.sin(node), np.cos(inc), np.sin(inc)
    p_hat = np.array([cn, sn, 0.0])
    q_hat = np.array([-sn * ci, cn * ci, si])
    normal = np.cross(p_hat, q_hat)
    radial = np.cos(u)[:, None] * p_hat + np.sin(u)[:, None] * q_hat
    along = np.cross(normal, radial)
    # dipole axis (south geomagnetic pole up), turning with the Earth
    lon = EARTH_RATE * t + rng.uniform(0, 2 * np.pi)
    tilt = np.radians(TILT_DEG)
    m = np.stack([np.sin(tilt) * np.cos(lon), np.sin(tilt) * np.sin(lon), -np.cos(tilt) * np.ones_like(lon)], 1)
    scale = B0_GAUSS * (R_EARTH_KM / r_km) ** 3
    m_dot_r = np.sum(m * radial, axis=1, keepdims=True)
    field = scale * (3 * m_dot_r * radial - m)  # gauss == oersted in free space
    f_r = np.sum(field * radial, 1)
    f_p = np.sum(field * along, 1)
    f_q = np.broadcast_to(np.sum(field * normal, 1), f_r.shape)
    # libration: pitch about the orbit normal, roll about the along-track axis
    a0, a1 = np.radians(libration_deg)
    amp = a0 * (a1 / a0) ** (t / t[-1]) if steps > 1 else np.full_like(t, a0)
    pitch = amp * np.sin(np.sqrt(3.0) * n * t + rng.uniform(0, 2 * np.pi))
    roll = 0.6 * amp * np.sin(2.0 * n * t + rng.uniform(0, 2 * np.pi))
    # body Y rod ~ along-track turned by pitch and roll; body Z rod ~ orbit normal turned by roll
    h_y = np.cos(pitch) * f_p - np.sin(pitch) * f_r
    h_y = np.cos(roll) * h_y + np.sin(roll) * f_q
    h_z = np.cos(roll) * f_q - np.sin(roll) * (np.cos(pitch) * f_p - np.sin(pitch) * f_r)
    return np.stack([h_y, h_z], axis=1)
