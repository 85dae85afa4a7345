"""The environment along the orbit (position, velocity, geomagnetic field, Earth rotation) with
what does not change in a run computed once.

:func:`plan` takes the orbit's elements and the field model and computes, once per run, every
quantity of :func:`hystjax.orbit.state_eci`, :func:`hystjax.orbit.eci_to_ecef_matrix` and the
field models that does not depend on time: the perifocal axes in the node frame, the Greenwich
sidereal angle at the epoch, and, for the dipole, the IGRF degree-1 coefficients at the epoch
with their rate and the epochs where the rate changes. :func:`at` then evaluates the
environment at any time with only the time-dependent arithmetic. Both are pure JAX and
differentiable with respect to every orbital element, the epoch included, because the plan is
computed inside the caller's traced function (outside its integration loop).

The numbers are those of the orbit and field modules (the same formulas, rearranged); an orbit
given as an SGP4 element set (:mod:`hystjax.sgp4`) has its constants initialised in the plan and
its positions from SGP4, its TEME frame taken as ECI:

* orbit: Kepler's equation by the same fixed number of Newton iterations as
  :func:`hystjax.orbit.state_eci`; the rotation R3(-raan) R1(-i) R3(-argp) is split into the
  constant R1(-i) R3(-argp), applied to the perifocal axes once, and R3(-raan(t));
* Earth rotation: the sidereal angle of :func:`hystjax.orbit.gmst_rad` is linear in time, so it
  is its value at the epoch plus 360.98564736629 deg/day times t. This is also more exact: the
  1982 expression evaluated at each time loses one ulp of a number of order 1e6 degrees at old
  epochs (1.6e-11 rad at 1964);
* "dipole": IGRF's Gauss coefficients are piecewise linear in time
  (:func:`hystjax.geomag.igrf_coefficients`), so the dipole moment is its value at the epoch,
  plus its rate there times t, plus, at each later IGRF epoch, the change of rate times the
  time since that epoch (zero before it). The field is then
  :func:`hystjax.geomag.dipole_field_ecef` with the moment turned into ECI, which is the same
  field turned afterwards;
* "axial-dipole": the same with IGRF's g10 term alone (g11 = h11 = 0): the untilted dipole
  along the rotation axis, with g10's secular variation;
* a user's dipole (``dipole_gauss_nT`` = (g10, g11, h11), nT, as Basilisk's centred dipole
  takes it): that moment, constant in time;
* "igrf": :func:`hystjax.geomag.igrf_field_ecef` to degree ``degree`` (1 to 13) at the
  Earth-fixed position, turned to ECI; with ``field_file``, of the user's Gauss coefficients
  (:mod:`hystjax.shc`) instead of the packaged IGRF-14.

A plan made with ``sun`` also gives the Sun's position (:func:`hystjax.sun.sun_position_eci`)
and the fraction of its disc in view past the Earth (:func:`hystjax.sun.shadow_fraction`), for
the radiation pressure. A plan made with ``solar_flux_sfu`` also gives the air's density
(:mod:`hystjax.atmosphere`, at the geodetic altitude) and the velocity relative to the air,
which turns with the Earth, for the aerodynamic torque; the density nodes at that activity are
computed once, in the plan.

``earth_rotation`` False holds the Earth-fixed frame at its orientation at the epoch (the
sidereal angle stays at its epoch value), as tools that keep the planet frame inertial do; the
field then turns with the orbit only.

Units: SI (s, m, m/s, rad, T), epochs in days since J2000.0 as in :mod:`hystjax.orbit`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _pytree, aerodynamics, atmosphere, geomag, shc, vec3
from . import orbit as orbit_mod
from . import sgp4 as sgp4_mod
from . import sun as sun_mod
from .orbit import Orbit

SECONDS_PER_DAY = 86400.0
#: Greenwich sidereal angle rate of :func:`hystjax.orbit.gmst_rad`, rad/s.
GMST_RATE = float(np.deg2rad(360.98564736629)) / SECONDS_PER_DAY
#: Seconds per Julian year, the time unit of the IGRF coefficients' rates.
SECONDS_PER_YEAR = orbit_mod.DAYS_PER_JULIAN_YEAR * SECONDS_PER_DAY
FIELDS = ("dipole", "axial-dipole", "igrf")
#: Highest degree of the packaged IGRF coefficients.
MAX_DEGREE = 13


class Environment(NamedTuple):
    """Orbit and field at one time: position (m) and velocity (m/s) in ECI, the geomagnetic
    flux density in ECI (T), and the ECI->ECEF rotation matrix; with a plan made with ``sun``,
    also the Sun's geocentric position in ECI (m, :func:`hystjax.sun.sun_position_eci`) and
    the fraction of its disc in view (:func:`hystjax.sun.shadow_fraction`), and with a plan
    made with ``solar_flux_sfu``, the air's density (kg/m^3) and the velocity relative to the
    air (m/s, ECI), else None."""

    r_eci: jax.Array
    v_eci: jax.Array
    b_eci: jax.Array
    c_ei: jax.Array
    sun_eci: jax.Array | None = None
    sun_visible: jax.Array | None = None
    density: jax.Array | None = None
    v_air_eci: jax.Array | None = None


@_pytree.dataclass
class EnvironmentPlan:
    """What :func:`at` needs, computed once by :func:`plan`; all array fields follow the orbit's
    leading axes.

    Attributes:
        semi_major_axis: m.
        eccentricity: dimensionless.
        mean_motion: rad/s.
        root: sqrt(1 - e^2), dimensionless.
        mean_anomaly: at the epoch, rad.
        raan: right ascension of the ascending node at the epoch, rad.
        raan_rate: rad/s.
        p_node, q_node: (3,) the perifocal x (to perigee) and y axes in the node frame
            (R1(-i) R3(-argp) applied to them), dimensionless.
        gmst: Greenwich sidereal angle at the epoch, rad.
        epoch: the epoch, days since J2000.0.
        year: decimal year of the epoch, years.
        moment: (3,) dipole moment at the epoch, Earth-fixed, A m^2 (dipole field).
        moment_rate: (3,) its rate at the epoch, A m^2/s.
        knot_times: (E,) time of each IGRF epoch after this one, s after the epoch (a large
            number for the epochs before it, whose changes of rate are zero).
        knot_rate_changes: (E, 3) the change of the moment's rate there, A m^2/s.
        field: "dipole", "axial-dipole" or "igrf" (static).
        degree: the IGRF expansion's degree for "igrf" (static).
        earth_rotation: whether the Earth turns (static; see the module docstring).
        sun: whether :func:`at` gives the Sun and the shadow too (static).
        density_nodes: (altitudes (N,) m, ln density (N,) kg/m^3) of
            :func:`hystjax.atmosphere.log_density_nodes` at the plan's activity, or None (no
            atmosphere).
        sgp4: the SGP4 constants (:func:`hystjax.sgp4.initialize`) of an orbit given as an
            element set, whose positions then come from SGP4; None for a Keplerian orbit.
        coefficients: a user's Gauss coefficients (:func:`hystjax.shc.read_gauss_file`, nT)
            for "igrf", or None (the packaged IGRF-14).
    """

    semi_major_axis: jax.Array
    eccentricity: jax.Array
    mean_motion: jax.Array
    root: jax.Array
    mean_anomaly: jax.Array
    raan: jax.Array
    raan_rate: jax.Array
    p_node: jax.Array
    q_node: jax.Array
    gmst: jax.Array
    epoch: jax.Array
    year: jax.Array
    moment: jax.Array
    moment_rate: jax.Array
    knot_times: jax.Array
    knot_rate_changes: jax.Array
    field: str = _pytree.static_field(default="dipole")
    degree: int = _pytree.static_field(default=MAX_DEGREE)
    earth_rotation: bool = _pytree.static_field(default=True)
    sun: bool = _pytree.static_field(default=False)
    density_nodes: tuple | None = None
    sgp4: sgp4_mod.Constants | None = None
    coefficients: geomag.IGRFCoefficients | None = None


def _dipole_coefficients():
    """IGRF epochs (E,) in years, the degree-1 coefficients (g11, h11, g10) at each (E, 3), nT,
    and their rate after each (E, 3), nT/yr (the last: the secular variation)."""
    c = geomag.load_igrf()
    pick = lambda g, h: jnp.stack([g[..., 1, 1], h[..., 1, 1], g[..., 1, 0]], axis=-1)
    values = pick(c.g, c.h)
    rates = jnp.concatenate([jnp.diff(values, axis=0) / jnp.diff(c.epochs)[:, None],
                             pick(c.g_sv, c.h_sv)[None]])
    return c.epochs, values, rates


def check_field(field: str, degree: int | None = None, dipole_gauss_nT=None,
                field_file: str | None = None) -> None:
    """Raise ValueError, naming the setting, for a field model this module does not have (a
    ``field_file`` is read here, so a bad file is named before a run)."""
    if field not in FIELDS:
        raise ValueError(f"field must be one of {', '.join(FIELDS)}, got {field!r}")
    if degree is not None:
        if field != "igrf":
            raise ValueError(f"field_degree applies to the 'igrf' field only, not {field!r}")
        if isinstance(degree, bool) or not isinstance(degree, int) or not 1 <= degree <= MAX_DEGREE:
            raise ValueError(f"field_degree must be an integer from 1 to {MAX_DEGREE}, got {degree!r}")
    if dipole_gauss_nT is not None:
        if field != "dipole":
            raise ValueError(f"dipole_gauss_nT applies to the 'dipole' field only, not {field!r}")
        ok = (isinstance(dipole_gauss_nT, tuple) and len(dipole_gauss_nT) == 3
              and all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
                      for v in dipole_gauss_nT))
        if not ok or not any(dipole_gauss_nT):
            raise ValueError("dipole_gauss_nT must be a tuple of three finite numbers (g10, g11, "
                             f"h11) in nT, not all zero, got {dipole_gauss_nT!r}")
    if field_file is not None:
        if field != "igrf":
            raise ValueError(f"field_file applies to the 'igrf' field only, not {field!r}")
        n = shc.read_gauss_file(field_file).degree
        if degree is not None and degree > n:
            raise ValueError(f"field_degree {degree}: {field_file} goes to degree {n}")
        if degree is None and n > MAX_DEGREE:
            raise ValueError(f"field_file {field_file} goes to degree {n}; hystjax evaluates to "
                             f"degree {MAX_DEGREE}: give field_degree {MAX_DEGREE} or less")


def plan(orbit: Orbit, field: str = "dipole", *, degree: int | None = None,
         dipole_gauss_nT: tuple[float, float, float] | None = None,
         earth_rotation: bool = True, sun: bool = False,
         solar_flux_sfu=None, field_file: str | None = None) -> EnvironmentPlan:
    """The time-independent part of the environment of ``orbit`` (see the module docstring).

    Args:
        orbit: the orbital elements (SI, epoch in days since J2000.0): a Keplerian
            :class:`hystjax.orbit.Orbit`, or an SGP4 element set
            (:class:`hystjax.sgp4.Elements`, from a TLE or OMM), flown by SGP4.
        field: "dipole" (IGRF's tilted centred dipole), "axial-dipole" (its g10 term alone) or
            "igrf" (IGRF-14).
        degree: the IGRF expansion's degree, 1 to 13 (default 13); "igrf" only.
        dipole_gauss_nT: (g10, g11, h11), nT: a centred dipole of these Gauss coefficients,
            constant in time, instead of IGRF's; "dipole" only.
        earth_rotation: False holds the Earth-fixed frame at its epoch orientation.
        sun: :func:`at` gives the Sun's position and the shadow fraction as well.
        solar_flux_sfu: the solar activity F10.7, sfu (65 to 250; may be traced): :func:`at`
            gives the air's density and the velocity relative to it as well (None: not).
        field_file: a Gauss-coefficient file (:mod:`hystjax.shc`: IAGA SHC or hystjax-igrf/1)
            flown instead of the packaged IGRF-14, to its own degree unless ``degree`` says
            less; "igrf" only.
    """
    check_field(field, degree, dipole_gauss_nT, field_file)
    coefficients = None if field_file is None else shc.read_gauss_file(field_file)
    trajectory = None
    if isinstance(orbit, sgp4_mod.Elements):
        trajectory = sgp4_mod.initialize(orbit)
        orbit = orbit.kepler()
    e = orbit.eccentricity
    rot = orbit_mod._rot1(-orbit.inclination) @ orbit_mod._rot3(-orbit.arg_perigee)
    year = orbit_mod.decimal_year(orbit.epoch)
    # the dipole moment, piecewise linear in time
    epochs, values, rates = _dipole_coefficients()
    if field == "axial-dipole":  # g10 alone
        values, rates = (jnp.zeros_like(a).at[..., 2].set(a[..., 2]) for a in (values, rates))
    if dipole_gauss_nT is not None:  # the user's (g10, g11, h11), constant
        g10, g11, h11 = dipole_gauss_nT
        values = jnp.broadcast_to(jnp.asarray([g11, h11, g10], values.dtype), values.shape)
        rates = jnp.zeros_like(rates)
    scale = 4 * jnp.pi * (geomag.REFERENCE_RADIUS_KM * 1e3) ** 3 / geomag.MU0 * 1e-9  # A m^2 / nT
    k = jnp.clip(jnp.searchsorted(epochs, year, side="right") - 1, 0, epochs.shape[0] - 1)
    moment = (values[k] + rates[k] * (year - epochs[k])) * scale
    later = (epochs > year)[:, None]
    changes = jnp.concatenate([jnp.zeros_like(rates[:1]), jnp.diff(rates, axis=0)])
    return EnvironmentPlan(
        semi_major_axis=orbit.semi_major_axis,
        eccentricity=e,
        mean_motion=orbit.mean_motion,
        root=jnp.sqrt(1.0 - e**2),
        mean_anomaly=orbit.mean_anomaly,
        raan=orbit.raan,
        raan_rate=orbit.raan_rate,
        p_node=rot[..., :, 0],
        q_node=rot[..., :, 1],
        gmst=orbit_mod.gmst_rad(orbit.epoch),
        epoch=orbit.epoch,
        year=year,
        moment=moment,
        moment_rate=rates[k] * scale / SECONDS_PER_YEAR,
        knot_times=jnp.where(later[:, 0], (epochs - year) * SECONDS_PER_YEAR, jnp.inf),
        knot_rate_changes=jnp.where(later, changes * scale / SECONDS_PER_YEAR, 0.0),
        field=field,
        degree=(degree if degree is not None
                else MAX_DEGREE if coefficients is None else coefficients.degree),
        earth_rotation=bool(earth_rotation),
        sun=bool(sun),
        density_nodes=(None if solar_flux_sfu is None
                       else atmosphere.log_density_nodes(solar_flux_sfu)),
        sgp4=trajectory,
        coefficients=coefficients,
    )


def _turn_z(angle, v):
    """R3(-angle) v: v turned by +angle about z (a frame turned by -angle)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]], -1)


def state_eci(p: EnvironmentPlan, t):
    """Position (m) and velocity (m/s) in ECI at time t (s after the epoch), as
    :func:`hystjax.orbit.state_eci`, or from SGP4 (:func:`hystjax.sgp4.position_velocity`) for
    a plan of an element set."""
    if p.sgp4 is not None:
        return sgp4_mod.position_velocity(p.sgp4, t)
    e, a, n = p.eccentricity, p.semi_major_axis, p.mean_motion
    mean = p.mean_anomaly + n * t
    ecc = mean + e * jnp.sin(mean)
    for _ in range(orbit_mod._KEPLER_ITERATIONS):  # Newton on E - e sin E = M
        ecc = ecc - (ecc - e * jnp.sin(ecc) - mean) / (1.0 - e * jnp.cos(ecc))
    cos_e, sin_e = jnp.cos(ecc), jnp.sin(ecc)
    edot = n / (1.0 - e * cos_e)
    x, y = a * (cos_e - e), a * p.root * sin_e
    vx, vy = -a * sin_e * edot, a * p.root * cos_e * edot
    raan = p.raan + p.raan_rate * t
    r = _turn_z(raan, x[..., None] * p.p_node + y[..., None] * p.q_node)
    v = _turn_z(raan, vx[..., None] * p.p_node + vy[..., None] * p.q_node)
    # the node's precession adds raan_rate * z x r to the inertial velocity
    zero = jnp.zeros_like(r[..., 0])
    v = v + p.raan_rate[..., None] * jnp.stack([-r[..., 1], r[..., 0], zero], -1)
    return r, v


def dipole_moment(p: EnvironmentPlan, t):
    """IGRF's centred-dipole moment, Earth-fixed, A m^2, at t (s after the epoch, t >= 0), as
    :func:`hystjax.geomag.dipole_moment_ecef`."""
    t = jnp.asarray(t)
    hinge = jnp.maximum(t[..., None] - p.knot_times, 0.0)  # (..., E)
    later = jnp.sum(hinge[..., None] * p.knot_rate_changes, axis=-2)
    return p.moment + p.moment_rate * t[..., None] + later


def at(p: EnvironmentPlan, t) -> Environment:
    """The environment at time t (s after the epoch, t >= 0): ECI position (m), velocity (m/s),
    geomagnetic flux density (T) and the ECI->ECEF rotation. ``t`` may have leading axes (many
    times at once, e.g. every stage of a block of steps); the outputs then have them too."""
    r, v = state_eci(p, t)
    angle = p.gmst + (GMST_RATE if p.earth_rotation else 0.0) * t
    c_ei = orbit_mod._rot3(angle)
    if p.field != "igrf":
        m = _turn_z(angle, dipole_moment(p, t))  # ECI
        rr = vec3.dot(r, r)
        dist = jnp.sqrt(rr)
        b = geomag.MU0 / (4 * jnp.pi) * (3 * vec3.dot(m, r)[..., None] * r / rr[..., None] - m)
        b = b / (rr * dist)[..., None]
    else:
        r_ecef_km = vec3.matvec(c_ei, r) * 1e-3
        year = p.year + t / SECONDS_PER_YEAR
        b_ecef = geomag.igrf_field_ecef(r_ecef_km, year, max_degree=p.degree,
                                        coeffs=p.coefficients) * 1e-9
        b = _turn_z(angle, b_ecef)
    sun_eci = visible = density = v_air = None
    if p.sun:
        sun_eci = sun_mod.sun_position_eci(p.epoch + t / SECONDS_PER_DAY)
        visible = sun_mod.shadow_fraction(r, sun_eci)
    if p.density_nodes is not None:
        density = atmosphere.density(atmosphere.geodetic_altitude(r), p.density_nodes)
        v_air = aerodynamics.air_relative_velocity(
            r, v, GMST_RATE if p.earth_rotation else 0.0)
    return Environment(r, v, b, c_ei, sun_eci, visible, density, v_air)
