"""The density of the upper atmosphere, for the aerodynamic torque
(:mod:`hystjax.aerodynamics`): a piecewise-exponential model of NRLMSIS 2.1's global mean.

The packaged table (``hystjax/data/atmosphere-nrlmsis21.json``, written by
``tools/make_atmosphere_table.py``) holds, at node altitudes h_k every 20 km from 100 to
1000 km, the logarithm of NRLMSIS 2.1's total mass density averaged over the globe, the local
time and the seasons, for ten activity levels from F10.7 = 65 to 250 sfu (the daily flux equal
to its 81-day mean). The daily Ap goes with F10.7, linearly between the pairs of
ECSS-E-ST-10-04C's low (65 sfu, Ap 0), moderate (140, Ap 15) and long-term high (250, Ap 45)
activity: one number, F10.7, sets the activity.

Between nodes the density is exponential in altitude with the local scale height
H_k = (h_{k+1} - h_k) / ln(rho_k / rho_{k+1}) (log-density linear in h), as in the piecewise
exponential atmospheres of Vallado's *Fundamentals of Astrodynamics* (table 8-4); beyond the
ends the end segments continue. Between activity levels, log-density is linear in F10.7.

Against NRLMSIS 2.1 (``tests/test_aerodynamics.py``): its global mean, on a grid offset from
the table's and at altitudes and activities between the table's, is within 1 % of the model
from 200 to 1000 km. What the model leaves out (the diurnal bulge, latitude, season and
geomagnetic storms) puts NRLMSIS at single places and times of 2010-2019 within a factor 0.17
to 3.4 of it (0.27 to 2.3 below 400 km at low activity): over an orbit these variations
largely average out, which is what an attitude torque's effect accumulates.

Units: m and kg/m^3 in the functions (km and sfu where named).
"""

from __future__ import annotations

import functools
import importlib.resources
import json

import jax.numpy as jnp
import numpy as np

#: WGS-84 equatorial radius, m, and flattening.
WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
#: ECSS-E-ST-10-04C's activity levels, F10.7 in sfu.
ACTIVITY_SFU = {"low": 65.0, "moderate": 140.0, "high": 250.0}


@functools.lru_cache(maxsize=1)
def table():
    """The packaged table: (f107_sfu (L,), ap (L,), altitude_km (N,), log_density (L, N) of
    kg/m^3, source text), NumPy float64."""
    doc = json.loads((importlib.resources.files("hystjax") / "data"
                      / "atmosphere-nrlmsis21.json").read_text())
    if doc.get("format") != "hystjax-atmosphere/1":
        raise ValueError(f"atmosphere-nrlmsis21.json: unknown format {doc.get('format')!r}")
    return (np.asarray(doc["f107_sfu"], float), np.asarray(doc["ap"], float),
            np.asarray(doc["altitude_km"], float), np.asarray(doc["log_density_kg_m3"], float),
            doc["source"])


def check_activity(f107_sfu) -> float:
    """``f107_sfu`` as a float if the table covers it (65 to 250 sfu); raises ValueError
    naming the value otherwise. Accepts the names "low", "moderate" and "high" too."""
    if isinstance(f107_sfu, str):
        if f107_sfu not in ACTIVITY_SFU:
            raise ValueError(f"solar activity {f107_sfu!r}: choose low, moderate, high or an "
                             "F10.7 in sfu")
        return ACTIVITY_SFU[f107_sfu]
    levels = table()[0]
    if not (isinstance(f107_sfu, (int, float)) and levels[0] <= f107_sfu <= levels[-1]):
        raise ValueError(f"solar activity F10.7 {f107_sfu!r}: must be a number of sfu from "
                         f"{levels[0]:g} to {levels[-1]:g} (the density table's range)")
    return float(f107_sfu)


def log_density_nodes(f107_sfu):
    """(altitude nodes (N,) m, ln of density (N,) kg/m^3) at the activity F10.7 ``f107_sfu``
    (sfu, 65 to 250; differentiable): linear in F10.7 between the table's levels."""
    levels, _, altitude_km, log_density, _ = table()
    f = jnp.asarray(f107_sfu, jnp.float64)
    k = jnp.clip(jnp.searchsorted(jnp.asarray(levels), f, side="right") - 1, 0, levels.size - 2)
    lo, hi = jnp.asarray(levels)[k], jnp.asarray(levels)[k + 1]
    w = (f - lo) / (hi - lo)
    table_j = jnp.asarray(log_density)
    return jnp.asarray(altitude_km * 1e3), (1.0 - w) * table_j[k] + w * table_j[k + 1]


def density(altitude_m, nodes):
    """Mass density, kg/m^3, at the geodetic altitude ``altitude_m`` (m; any shape) from the
    piecewise-exponential ``nodes`` of :func:`log_density_nodes` (see the module docstring)."""
    h_nodes, log_rho = nodes
    h = jnp.asarray(altitude_m)
    k = jnp.clip(jnp.searchsorted(h_nodes, h, side="right") - 1, 0, h_nodes.shape[0] - 2)
    slope = (log_rho[k + 1] - log_rho[k]) / (h_nodes[k + 1] - h_nodes[k])  # -1 / H_k
    return jnp.exp(log_rho[k] + slope * (h - h_nodes[k]))


def geodetic_altitude(r_m):
    """Height above the WGS-84 ellipsoid, m, of the position ``r_m`` (m, (..., 3), ECI or ECEF:
    the height does not depend on the longitude), to within about 100 m below 2000 km.

    The geodetic latitude follows from the geocentric one by one Bowring-style correction,
    tan(phi) = tan(phi_c) / (1 - e^2 a / (a + h0)) with h0 the height over a sphere, and the
    height is the distance along the normal: h = rho cos(phi) + z sin(phi) - N (1 - e^2 sin^2 phi),
    N = a / sqrt(1 - e^2 sin^2 phi)."""
    r = jnp.asarray(r_m)
    e2 = WGS84_F * (2.0 - WGS84_F)
    rho = jnp.sqrt(r[..., 0] ** 2 + r[..., 1] ** 2)
    z = r[..., 2]
    h0 = jnp.sqrt(rho * rho + z * z) - WGS84_A_M
    phi = jnp.arctan2(z, rho * (1.0 - e2 * WGS84_A_M / (WGS84_A_M + h0)))
    s, c = jnp.sin(phi), jnp.cos(phi)
    n = WGS84_A_M / jnp.sqrt(1.0 - e2 * s * s)
    return rho * c + z * s - n * (1.0 - e2 * s * s)
