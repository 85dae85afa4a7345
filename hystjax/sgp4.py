"""SGP4: the orbit of a two-line element set (TLE) or an orbit mean-elements message (OMM), in
JAX (jit, vmap and grad with respect to the elements).

The near-Earth SGP4 model of F. R. Hoots and R. L. Roehrich, *Spacetrack Report No. 3* (1980),
as revised by D. A. Vallado, P. Crawford, R. Hujsak and T. S. Kelso, "Revisiting Spacetrack
Report #3", AIAA 2006-6753 (the "improved" operation mode, WGS-72 constants, as the reference
``sgp4`` package runs a TLE by default):

* :func:`initialize` turns the mean elements into the run's constants once (Kozai's mean motion
  to Brouwer's, the drag coefficients C1-C5 and D2-D4 with the density parameter s moved for
  perigees below 156 km, the secular rates of the mean anomaly, perigee and node from J2 and
  J4), outside any time loop;
* :func:`position_velocity` adds at a time the secular gravity and drag terms, the long-period
  J3 terms, solves Kepler's equation for the eccentric longitude (ten Newton steps, each held
  to 0.95 rad as the report's loop does; the reference stops at 1e-12, after which further
  steps change nothing), and the short-period J2 terms.

Where the report branches on a value (perigee below 220 km: the simplified drag; eccentricity
below 1e-4: no J3 drag terms), the branch is a ``where``, so the functions trace once and
differentiate. Element sets whose period is 225 minutes or more need the deep-space terms
(SDP4: lunar-solar and resonance), which are not implemented: :func:`read` refuses them with a
message, since the satellites that carry hysteresis rods fly in low orbits.

The positions and velocities are in TEME, the true-equator, mean-equinox frame of the element
set's epoch, which the simulator takes as its ECI frame: its Earth-fixed frame is TEME turned by
the Greenwich mean sidereal angle, as for TEME to the pseudo-Earth-fixed frame. Checked
against the ``sgp4`` package (``tests/test_sgp4.py``) on the near-Earth element sets of its
verification file.

Units: SI at the interface (m, m/s, s since the element set's epoch); the model works in Earth
radii and minutes, as the report does.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import math
from pathlib import Path
from xml.etree import ElementTree

import jax
import jax.numpy as jnp

from . import _pytree
from .orbit import J2 as J2_EARTH
from .orbit import MU_EARTH, R_EARTH_EQ, Orbit, j2000_days

#: WGS-72 constants of the report: mu (km^3/s^2), the Earth's radius (km), J2, J3, J4.
MU_KM3_S2 = 398600.8
RADIUS_KM = 6378.135
J2, J3, J4 = 0.001082616, -0.00000253881, -0.00000165597
#: sqrt(mu) in Earth radii^1.5 per minute.
XKE = 60.0 / math.sqrt(RADIUS_KM**3 / MU_KM3_S2)
#: Periods at or above this need the deep-space model (SDP4), minutes.
DEEP_SPACE_PERIOD_MIN = 225.0
_MINUTES_PER_DAY = 1440.0
_TWO_PI = 2.0 * math.pi


@_pytree.dataclass
class Elements:
    """SGP4 mean elements at their epoch (all arrays: trainable, vmappable).

    Attributes:
        epoch: days since J2000.0 (UT) of the element set.
        mean_motion: Kozai mean motion, rad/min (the TLE's revolutions per day times 2 pi/1440).
        eccentricity: dimensionless.
        inclination: rad.
        raan: right ascension of the ascending node, rad.
        arg_perigee: argument of perigee, rad.
        mean_anomaly: rad.
        bstar: the drag term B*, 1 / Earth radii.
    """

    epoch: jax.Array
    mean_motion: jax.Array
    eccentricity: jax.Array
    inclination: jax.Array
    raan: jax.Array
    arg_perigee: jax.Array
    mean_anomaly: jax.Array
    bstar: jax.Array

    @property
    def period(self):
        """The Keplerian period of the Kozai mean motion, s."""
        return _TWO_PI / self.mean_motion * 60.0

    def kepler(self) -> Orbit:
        """The Keplerian orbit of these mean elements (semi-major axis from the mean motion,
        the node drifting at the J2 rate): the time-independent numbers an environment plan
        keeps beside the SGP4 constants (:func:`hystjax.environment.plan`), not SGP4's
        trajectory."""
        n = self.mean_motion / 60.0  # rad/s
        a = (MU_EARTH / (n * n)) ** (1.0 / 3.0)
        p = a * (1.0 - self.eccentricity**2)
        raan_rate = -1.5 * n * J2_EARTH * (R_EARTH_EQ / p) ** 2 * jnp.cos(self.inclination)
        return Orbit(semi_major_axis=a, eccentricity=self.eccentricity,
                     inclination=self.inclination, raan=self.raan, raan_rate=raan_rate,
                     arg_perigee=self.arg_perigee, mean_anomaly=self.mean_anomaly,
                     epoch=self.epoch)


@_pytree.dataclass
class Constants:
    """What :func:`position_velocity` needs, from :func:`initialize` (model units: Earth radii,
    minutes, rad)."""

    elements: Elements
    no: jax.Array  # Brouwer mean motion, rad/min
    con41: jax.Array
    x1mth2: jax.Array
    x7thm1: jax.Array
    cc1: jax.Array
    cc4: jax.Array
    cc5: jax.Array
    d2: jax.Array
    d3: jax.Array
    d4: jax.Array
    eta: jax.Array
    delmo: jax.Array
    sinmao: jax.Array
    mdot: jax.Array
    argpdot: jax.Array
    nodedot: jax.Array
    nodecf: jax.Array
    omgcof: jax.Array
    xmcof: jax.Array
    t2cof: jax.Array
    t3cof: jax.Array
    t4cof: jax.Array
    t5cof: jax.Array
    xlcof: jax.Array
    aycof: jax.Array
    simple: jax.Array  # 1.0 where the perigee is below 220 km (the report's isimp)


def initialize(el: Elements) -> Constants:
    """The run's constants of the element set ``el`` (Spacetrack Report #3's initialisation,
    near-Earth; see the module docstring)."""
    x2o3 = 2.0 / 3.0
    e0, i0, n0 = el.eccentricity, el.inclination, el.mean_motion
    # initl: Kozai to Brouwer mean motion
    eccsq = e0 * e0
    omeosq = 1.0 - eccsq
    rteosq = jnp.sqrt(omeosq)
    cosio, sinio = jnp.cos(i0), jnp.sin(i0)
    cosio2 = cosio * cosio
    ak = (XKE / n0) ** x2o3
    d1 = 0.75 * J2 * (3.0 * cosio2 - 1.0) / (rteosq * omeosq)
    delta = d1 / (ak * ak)
    adel = ak * (1.0 - delta * delta - delta * (1.0 / 3.0 + 134.0 * delta * delta / 81.0))
    delta = d1 / (adel * adel)
    no = n0 / (1.0 + delta)
    ao = (XKE / no) ** x2o3
    po = ao * omeosq
    con42 = 1.0 - 5.0 * cosio2
    con41 = -con42 - cosio2 - cosio2
    posq = po * po
    rp = ao * (1.0 - e0)
    # the atmosphere's s and q0 - s, moved for low perigees
    ss = 78.0 / RADIUS_KM + 1.0
    qzms2t = ((120.0 - 78.0) / RADIUS_KM) ** 4
    simple = jnp.where(rp < 220.0 / RADIUS_KM + 1.0, 1.0, 0.0)
    perige = (rp - 1.0) * RADIUS_KM
    sfour_km = jnp.where(perige < 98.0, 20.0, perige - 78.0)
    low = perige < 156.0
    qzms24 = jnp.where(low, ((120.0 - sfour_km) / RADIUS_KM) ** 4, qzms2t)
    sfour = jnp.where(low, sfour_km / RADIUS_KM + 1.0, ss)
    pinvsq = 1.0 / posq
    tsi = 1.0 / (ao - sfour)
    eta = ao * e0 * tsi
    etasq = eta * eta
    eeta = e0 * eta
    psisq = jnp.abs(1.0 - etasq)
    coef = qzms24 * tsi**4
    coef1 = coef / psisq**3.5
    cc2 = coef1 * no * (ao * (1.0 + 1.5 * etasq + eeta * (4.0 + etasq))
                        + 0.375 * J2 * tsi / psisq * con41 * (8.0 + 3.0 * etasq * (8.0 + etasq)))
    cc1 = el.bstar * cc2
    eccentric = e0 > 1.0e-4
    safe_e = jnp.where(eccentric, e0, 1.0)
    cc3 = jnp.where(eccentric, -2.0 * coef * tsi * (J3 / J2) * no * sinio / safe_e, 0.0)
    x1mth2 = 1.0 - cosio2
    cc4 = 2.0 * no * coef1 * ao * omeosq * (
        eta * (2.0 + 0.5 * etasq) + e0 * (0.5 + 2.0 * etasq)
        - J2 * tsi / (ao * psisq) * (-3.0 * con41 * (1.0 - 2.0 * eeta + etasq * (1.5 - 0.5 * eeta))
                                     + 0.75 * x1mth2 * (2.0 * etasq - eeta * (1.0 + etasq))
                                     * jnp.cos(2.0 * el.arg_perigee)))
    cc5 = 2.0 * coef1 * ao * omeosq * (1.0 + 2.75 * (etasq + eeta) + eeta * etasq)
    cosio4 = cosio2 * cosio2
    temp1 = 1.5 * J2 * pinvsq * no
    temp2 = 0.5 * temp1 * J2 * pinvsq
    temp3 = -0.46875 * J4 * pinvsq * pinvsq * no
    mdot = (no + 0.5 * temp1 * rteosq * con41
            + 0.0625 * temp2 * rteosq * (13.0 - 78.0 * cosio2 + 137.0 * cosio4))
    argpdot = (-0.5 * temp1 * con42 + 0.0625 * temp2 * (7.0 - 114.0 * cosio2 + 395.0 * cosio4)
               + temp3 * (3.0 - 36.0 * cosio2 + 49.0 * cosio4))
    xhdot1 = -temp1 * cosio
    nodedot = xhdot1 + (0.5 * temp2 * (4.0 - 19.0 * cosio2) + 2.0 * temp3 * (3.0 - 7.0 * cosio2)) * cosio
    omgcof = el.bstar * cc3 * jnp.cos(el.arg_perigee)
    xmcof = jnp.where(eccentric, -x2o3 * coef * el.bstar / jnp.where(eccentric, eeta, 1.0), 0.0)
    nodecf = 3.5 * omeosq * xhdot1 * cc1
    t2cof = 1.5 * cc1
    denominator = jnp.where(jnp.abs(cosio + 1.0) > 1.5e-12, 1.0 + cosio, 1.5e-12)
    xlcof = -0.25 * (J3 / J2) * sinio * (3.0 + 5.0 * cosio) / denominator
    aycof = -0.5 * (J3 / J2) * sinio
    delmo = (1.0 + eta * jnp.cos(el.mean_anomaly)) ** 3
    # the higher drag terms, zero for the simplified model
    full = 1.0 - simple
    cc1sq = cc1 * cc1
    d2 = 4.0 * ao * tsi * cc1sq
    temp = d2 * tsi * cc1 / 3.0
    d3 = (17.0 * ao + sfour) * temp
    d4 = 0.5 * temp * ao * tsi * (221.0 * ao + 31.0 * sfour) * cc1
    t3cof = d2 + 2.0 * cc1sq
    t4cof = 0.25 * (3.0 * d3 + cc1 * (12.0 * d2 + 10.0 * cc1sq))
    t5cof = 0.2 * (3.0 * d4 + 12.0 * cc1 * d3 + 6.0 * d2 * d2 + 15.0 * cc1sq * (2.0 * d2 + cc1sq))
    return Constants(
        elements=el, no=no, con41=con41, x1mth2=x1mth2, x7thm1=7.0 * cosio2 - 1.0, cc1=cc1,
        cc4=cc4, cc5=cc5, d2=full * d2, d3=full * d3, d4=full * d4, eta=eta, delmo=delmo,
        sinmao=jnp.sin(el.mean_anomaly), mdot=mdot, argpdot=argpdot, nodedot=nodedot,
        nodecf=nodecf, omgcof=omgcof, xmcof=xmcof, t2cof=t2cof, t3cof=full * t3cof,
        t4cof=full * t4cof, t5cof=full * t5cof, xlcof=xlcof, aycof=aycof, simple=simple)


def position_velocity(c: Constants, t_s):
    """TEME position (m) and velocity (m/s) at ``t_s`` seconds after the element set's epoch
    (any shape; the outputs gain a last axis of 3). Beyond the model's range (an eccentricity
    driven out of [0, 1) by drag, or a decayed orbit) the values are NaN."""
    el = c.elements
    t = jnp.asarray(t_s) / 60.0  # minutes
    xmdf = el.mean_anomaly + c.mdot * t
    argpdf = el.arg_perigee + c.argpdot * t
    nodedf = el.raan + c.nodedot * t
    t2 = t * t
    nodem = nodedf + c.nodecf * t2
    full = 1.0 - c.simple
    delomg = c.omgcof * t
    delm = c.xmcof * ((1.0 + c.eta * jnp.cos(xmdf)) ** 3 - c.delmo)
    temp = full * (delomg + delm)
    mm = xmdf + temp
    argpm = argpdf - temp
    t3, t4 = t2 * t, t2 * t2
    tempa = 1.0 - c.cc1 * t - c.d2 * t2 - c.d3 * t3 - c.d4 * t4
    tempe = el.bstar * c.cc4 * t + full * el.bstar * c.cc5 * (jnp.sin(mm) - c.sinmao)
    templ = c.t2cof * t2 + c.t3cof * t3 + t4 * (c.t4cof + t * c.t5cof)
    am = (XKE / c.no) ** (2.0 / 3.0) * tempa * tempa
    nm = XKE / am**1.5
    em = el.eccentricity - tempe
    valid = (em < 1.0) & (em >= -0.001)
    em = jnp.clip(em, 1.0e-6, 1.0 - 1e-9)
    mm = mm + c.no * templ
    xlm = mm + argpm + nodem
    nodem = jnp.fmod(nodem, _TWO_PI)
    argpm = jnp.fmod(argpm, _TWO_PI)
    xlm = jnp.fmod(xlm, _TWO_PI)
    mm = jnp.fmod(xlm - argpm - nodem, _TWO_PI)
    sinip, cosip = jnp.sin(el.inclination), jnp.cos(el.inclination)
    # long-period periodics
    axnl = em * jnp.cos(argpm)
    temp = 1.0 / (am * (1.0 - em * em))
    aynl = em * jnp.sin(argpm) + temp * c.aycof
    xl = mm + argpm + nodem + temp * c.xlcof * axnl
    # Kepler's equation for the eccentric longitude
    u = jnp.fmod(xl - nodem, _TWO_PI)
    eo1 = u
    for _ in range(10):
        sineo1, coseo1 = jnp.sin(eo1), jnp.cos(eo1)
        step = (u - aynl * coseo1 + axnl * sineo1 - eo1) / (1.0 - coseo1 * axnl - sineo1 * aynl)
        eo1 = eo1 + jnp.clip(step, -0.95, 0.95)
    sineo1, coseo1 = jnp.sin(eo1), jnp.cos(eo1)
    # short-period periodics
    ecose = axnl * coseo1 + aynl * sineo1
    esine = axnl * sineo1 - aynl * coseo1
    el2 = axnl * axnl + aynl * aynl
    pl = am * (1.0 - el2)
    valid = valid & (pl > 0.0)
    rl = am * (1.0 - ecose)
    rdotl = jnp.sqrt(am) * esine / rl
    rvdotl = jnp.sqrt(jnp.abs(pl)) / rl
    betal = jnp.sqrt(1.0 - el2)
    temp = esine / (1.0 + betal)
    sinu = am / rl * (sineo1 - aynl - axnl * temp)
    cosu = am / rl * (coseo1 - axnl + aynl * temp)
    su = jnp.arctan2(sinu, cosu)
    sin2u = (cosu + cosu) * sinu
    cos2u = 1.0 - 2.0 * sinu * sinu
    temp = 1.0 / pl
    temp1 = 0.5 * J2 * temp
    temp2 = temp1 * temp
    mrt = rl * (1.0 - 1.5 * temp2 * betal * c.con41) + 0.5 * temp1 * c.x1mth2 * cos2u
    su = su - 0.25 * temp2 * c.x7thm1 * sin2u
    xnode = nodem + 1.5 * temp2 * cosip * sin2u
    xinc = el.inclination + 1.5 * temp2 * cosip * sinip * cos2u
    mvt = rdotl - nm * temp1 * c.x1mth2 * sin2u / XKE
    rvdot = rvdotl + nm * temp1 * (c.x1mth2 * cos2u + 1.5 * c.con41) / XKE
    sinsu, cossu = jnp.sin(su), jnp.cos(su)
    snod, cnod = jnp.sin(xnode), jnp.cos(xnode)
    sini, cosi = jnp.sin(xinc), jnp.cos(xinc)
    xmx, xmy = -snod * cosi, cnod * cosi
    uvec = jnp.stack([xmx * sinsu + cnod * cossu, xmy * sinsu + snod * cossu, sini * sinsu], -1)
    vvec = jnp.stack([xmx * cossu - cnod * sinsu, xmy * cossu - snod * sinsu, sini * cossu], -1)
    valid = valid & (mrt >= 1.0)
    r = jnp.where(valid[..., None], (mrt * RADIUS_KM * 1e3)[..., None] * uvec, jnp.nan)
    v_scale = RADIUS_KM * 1e3 * XKE / 60.0  # the model's velocity unit, m/s
    v = (mvt[..., None] * uvec + rvdot[..., None] * vvec) * v_scale
    return r, jnp.where(valid[..., None], v, jnp.nan)


#: The plain-data form of :class:`Elements` (:func:`to_dict`, :func:`from_dict`): key -> unit.
DICT_UNITS = {"epoch_days_j2000": "days since J2000.0 (UT)", "mean_motion_rev_day": "rev/day",
              "eccentricity": "1", "inclination_deg": "deg", "raan_deg": "deg",
              "arg_perigee_deg": "deg", "mean_anomaly_deg": "deg",
              "bstar_per_earth_radius": "1/Earth radii"}


def to_dict(el: Elements) -> dict:
    """The elements as plain numbers with their units in the keys (:data:`DICT_UNITS`), for a
    preset's ``"orbit"`` (``{"sgp4": to_dict(el), ...}``) and ``summary.json``."""
    deg = math.degrees
    return {"epoch_days_j2000": float(el.epoch),
            "mean_motion_rev_day": float(el.mean_motion) * _MINUTES_PER_DAY / _TWO_PI,
            "eccentricity": float(el.eccentricity), "inclination_deg": deg(float(el.inclination)),
            "raan_deg": deg(float(el.raan)), "arg_perigee_deg": deg(float(el.arg_perigee)),
            "mean_anomaly_deg": deg(float(el.mean_anomaly)),
            "bstar_per_earth_radius": float(el.bstar)}


def from_dict(d: dict, *, where: str = "orbit.sgp4") -> Elements:
    """:class:`Elements` from :func:`to_dict`'s plain numbers; raises :class:`ElementSetError`
    naming ``where`` and the key."""
    missing = [k for k in DICT_UNITS if k not in d]
    if missing:
        raise ElementSetError(f"{where}: missing {', '.join(missing)}")
    try:
        v = {k: float(d[k]) for k in DICT_UNITS}
    except (TypeError, ValueError):
        raise ElementSetError(f"{where}: every value must be a number ({', '.join(DICT_UNITS)})") from None
    _check_elements(where, v["mean_motion_rev_day"], v["eccentricity"])
    return _elements(v["epoch_days_j2000"], v["mean_motion_rev_day"], v["eccentricity"],
                     v["inclination_deg"], v["raan_deg"], v["arg_perigee_deg"],
                     v["mean_anomaly_deg"], v["bstar_per_earth_radius"])


class ElementSetError(ValueError):
    """A TLE or OMM file that cannot be read: the message names the file, the line or field
    and what is wrong."""


def _tle_checksum(line: str) -> int:
    return sum(int(ch) if ch.isdigit() else (1 if ch == "-" else 0) for ch in line[:68]) % 10


def _implied(field: str) -> float:
    """A TLE field with an implied decimal point and exponent, e.g. ' 28098-4' = 0.28098e-4."""
    s = field.strip().replace(" ", "")
    if not s or s in ("00000-0", "00000+0", "-00000-0", "+00000-0"):
        return 0.0
    sign = -1.0 if s[0] == "-" else 1.0
    s = s.lstrip("+-")
    mantissa, exponent = s[:-2], s[-2:]
    return sign * float("0." + mantissa) * 10.0 ** int(exponent)


def _epoch_days(year: int, day_of_year: float) -> float:
    start = _dt.datetime(year, 1, 1)
    return j2000_days(start) + (day_of_year - 1.0)


def _check_elements(where: str, n_rev_day: float, e: float) -> None:
    if not (math.isfinite(n_rev_day) and n_rev_day > 0):
        raise ElementSetError(f"{where}: mean motion {n_rev_day!r} rev/day must be positive")
    if not (0.0 <= e < 1.0):
        raise ElementSetError(f"{where}: eccentricity {e!r} must be in [0, 1)")
    period = _MINUTES_PER_DAY / n_rev_day
    if period >= DEEP_SPACE_PERIOD_MIN:
        raise ElementSetError(
            f"{where}: period {period:.1f} min (mean motion {n_rev_day:g} rev/day) needs the "
            f"deep-space model SDP4, which hystjax does not implement (near-Earth SGP4 only: "
            f"periods below {DEEP_SPACE_PERIOD_MIN:g} min)")


def _elements(epoch, n_rev_day, e, i_deg, raan_deg, argp_deg, m_deg, bstar) -> Elements:
    f = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
    return Elements(epoch=f(epoch), mean_motion=f(n_rev_day * _TWO_PI / _MINUTES_PER_DAY),
                    eccentricity=f(e), inclination=f(math.radians(i_deg)),
                    raan=f(math.radians(raan_deg)), arg_perigee=f(math.radians(argp_deg)),
                    mean_anomaly=f(math.radians(m_deg)), bstar=f(bstar))


def parse_tle(line1: str, line2: str, *, where: str = "TLE") -> Elements:
    """The elements of a two-line element set (the lines without their newline). Raises
    :class:`ElementSetError` naming ``where`` and the line on a bad checksum, a bad number or
    elements outside SGP4's near-Earth range."""
    for k, line in ((1, line1), (2, line2)):
        line = line.rstrip()
        if len(line) < 69 or line[0] != str(k):
            raise ElementSetError(f"{where}: line {k} must be 69 characters beginning with "
                                  f"'{k} ', got {line[:20]!r}...")
        if line[68].isdigit() and int(line[68]) != _tle_checksum(line):
            raise ElementSetError(f"{where}: line {k} checksum is {line[68]}, the line sums to "
                                  f"{_tle_checksum(line)}")
    try:
        yy = int(line1[18:20])
        epoch = _epoch_days(2000 + yy if yy < 57 else 1900 + yy, float(line1[20:32]))
        bstar = _implied(line1[53:61])
        i_deg, raan_deg = float(line2[8:16]), float(line2[17:25])
        e = float("0." + line2[26:33].strip())
        argp_deg, m_deg, n = float(line2[34:42]), float(line2[43:51]), float(line2[52:63])
    except ValueError as exc:
        raise ElementSetError(f"{where}: a field is not a number ({exc})") from None
    _check_elements(where, n, e)
    return _elements(epoch, n, e, i_deg, raan_deg, argp_deg, m_deg, bstar)


_OMM_KEYS = ("EPOCH", "MEAN_MOTION", "ECCENTRICITY", "INCLINATION", "RA_OF_ASC_NODE",
             "ARG_OF_PERICENTER", "MEAN_ANOMALY", "BSTAR")


def parse_omm(fields: dict, *, where: str = "OMM") -> Elements:
    """The elements of one OMM record (CCSDS 502.0-B keys, as CelesTrak writes them:
    EPOCH (UTC, ISO 8601), MEAN_MOTION (rev/day), ECCENTRICITY, INCLINATION, RA_OF_ASC_NODE,
    ARG_OF_PERICENTER, MEAN_ANOMALY (deg), BSTAR (1/Earth radii))."""
    missing = [k for k in _OMM_KEYS if k not in fields or str(fields[k]).strip() == ""]
    if missing:
        raise ElementSetError(f"{where}: missing {', '.join(missing)}")
    try:
        values = {k: float(fields[k]) for k in _OMM_KEYS[1:]}
        epoch = j2000_days(str(fields["EPOCH"]).strip())
    except ValueError as exc:
        raise ElementSetError(f"{where}: a field is not a number or a date ({exc})") from None
    _check_elements(where, values["MEAN_MOTION"], values["ECCENTRICITY"])
    return _elements(epoch, values["MEAN_MOTION"], values["ECCENTRICITY"], values["INCLINATION"],
                     values["RA_OF_ASC_NODE"], values["ARG_OF_PERICENTER"],
                     values["MEAN_ANOMALY"], values["BSTAR"])


def read(path, kind: str | None = None) -> tuple[Elements, str]:
    """The first element set in the file ``path`` and its name: a TLE file (two or three lines
    per set: an optional name line, then lines 1 and 2) or an OMM file in JSON (a record or a
    list of records), CSV (a header of OMM keys) or XML (``kind`` "tle" or "omm"; None: from
    the contents). Raises :class:`ElementSetError` naming the file and what is wrong."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ElementSetError(f"{path}: cannot be read ({exc})") from None
    stripped = text.lstrip()
    if kind is None:
        kind = "omm" if stripped[:1] in ("{", "[", "<") or stripped.startswith("CCSDS_OMM_VERS") \
            or stripped.split(",")[0].strip().upper() in ("OBJECT_NAME", "CCSDS_OMM_VERS") else "tle"
    if kind == "tle":
        lines = [line.rstrip() for line in text.splitlines() if line.strip()]
        for k in range(len(lines) - 1):
            if lines[k].startswith("1 ") and lines[k + 1].startswith("2 "):
                name = lines[k - 1].strip() if k > 0 and not lines[k - 1].startswith("2 ") else ""
                return parse_tle(lines[k], lines[k + 1], where=str(path)), name.removeprefix("0 ")
        raise ElementSetError(f"{path}: no two-line element set (a line '1 ...' followed by a "
                              "line '2 ...')")
    if stripped[:1] in ("{", "["):
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ElementSetError(f"{path}: not JSON ({exc.msg} at line {exc.lineno})") from None
        record = doc[0] if isinstance(doc, list) and doc else doc
        if not isinstance(record, dict):
            raise ElementSetError(f"{path}: expected an OMM record (an object of OMM keys)")
    elif stripped[:1] == "<":
        try:
            root = ElementTree.fromstring(text)
        except ElementTree.ParseError as exc:
            raise ElementSetError(f"{path}: not XML ({exc})") from None
        record = {el.tag.split("}")[-1]: (el.text or "") for el in root.iter()}
    else:
        rows = list(csv.DictReader(io.StringIO(text)))
        if not rows:
            raise ElementSetError(f"{path}: no OMM record (a CSV header and a row)")
        record = {k.strip(): v for k, v in rows[0].items() if k}
    return parse_omm(record, where=str(path)), str(record.get("OBJECT_NAME", "")).strip()
