"""Solar radiation pressure on the spacecraft's facets: the force and the torque about the
centre of mass.

For each facet lit from the front (cos theta = n . e > 0, e the unit vector to the Sun and n
the facet's outward normal), O. Montenbruck and E. Gill, *Satellite Orbits* (2000), eq. 3.75:

    F = -P A cos(theta) [(1 - eps_s) e + 2 (eps_s cos(theta) + eps_d / 3) n],

with eps_s and eps_d the specular and diffuse (Lambertian) fractions, and the pressure
P = nu (Phi / c) (1 AU / d)^2, Phi the solar irradiance at 1 AU, d the distance to the Sun and
nu the fraction of the Sun's disc in view (:func:`hystjax.sun.shadow_fraction`). The torque is
the sum of c x F over the facets, c each facet's centre of pressure relative to the centre of
mass. Facets do not shade one another (:mod:`hystjax.surface`).

Units: SI (m, m^2, N, N m); body axes.
"""

from __future__ import annotations

import jax.numpy as jnp

from . import sun, vec3
from .surface import Facets

#: Total solar irradiance at 1 AU, W/m^2 (Kopp and Lean 2011; IAU 2015 nominal 1361 W/m^2).
SOLAR_IRRADIANCE_W_M2 = 1361.0
#: Speed of light, m/s.
SPEED_OF_LIGHT_M_S = 299792458.0


def pressure(distance_m, visible=1.0):
    """Radiation pressure on an absorbing surface facing the Sun, N/m^2, at ``distance_m``
    (m) from the Sun with the fraction ``visible`` of its disc in view."""
    return visible * SOLAR_IRRADIANCE_W_M2 / SPEED_OF_LIGHT_M_S * (sun.AU_M / distance_m) ** 2


def force_and_torque(facets: Facets, sun_unit_body, pressure_n_m2):
    """(force N, torque N m), each (3,) in body axes, of radiation pressure ``pressure_n_m2``
    (N/m^2, :func:`pressure`) arriving from the unit direction ``sun_unit_body`` (towards the
    Sun, body axes) on ``facets`` (see the module docstring)."""
    e = jnp.asarray(sun_unit_body)
    cos = facets.normal @ e  # (F,)
    cos = jnp.where(cos > 0, cos, 0.0)  # facets facing away are not lit
    scale = -pressure_n_m2 * facets.area * cos
    force_each = scale[:, None] * ((1.0 - facets.specular)[:, None] * e
                                   + (2.0 * (facets.specular * cos + facets.diffuse / 3.0))[:, None]
                                   * facets.normal)
    torque = jnp.sum(vec3.cross(facets.centre, force_each), axis=0)
    return jnp.sum(force_each, axis=0), torque
