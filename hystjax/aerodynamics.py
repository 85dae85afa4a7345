"""The aerodynamic force and torque on the spacecraft's facets in free-molecular flow.

Above about 150 km the mean free path of the air is far longer than a small satellite, so each
facet meets the molecules of the free stream directly (free-molecular flow), and at orbital
speed their thermal motion is small against the flow (the hyperthermal limit). For a facet of
area A and outward normal n, moving at speed v relative to the air along the unit vector u,
with cos(theta) = n . u > 0 (the facet faces the flow), the momentum the molecules bring and
take away gives (Schaaf and Chambre 1958, as written in P. C. Hughes, *Spacecraft Attitude
Dynamics*, 1986, section 8.4):

    F = -rho v^2 A cos(theta) [sigma_t u + ((2 - sigma_n - sigma_t) cos(theta) + sigma_n v_b/v) n]

with sigma_t and sigma_n the tangential and normal momentum accommodation and v_b / v the speed
of the diffusely re-emitted molecules over the incident speed (:class:`hystjax.surface.Facets`).
Specular reflection (sigma = 0) gives -2 rho v^2 A cos^2(theta) n; full accommodation with
v_b = 0 gives -rho v^2 A cos(theta) u, Basilisk's ``facetDragDynamicEffector`` with drag
coefficient 2. Facets facing away from the flow feel nothing, and facets do not shade one
another (exact for a convex body such as a box).

The torque is the sum of c x F over the facets, c each facet's centre of pressure relative to
the centre of mass. The air co-rotates with the Earth: v is the velocity relative to the
atmosphere, v_eci - omega_E x r_eci (:func:`air_relative_velocity`).

Units: SI (m, m^2, m/s, kg/m^3, N, N m); body axes for the facets and the results.
"""

from __future__ import annotations

import jax.numpy as jnp

from . import vec3
from .surface import Facets


def air_relative_velocity(r_eci_m, v_eci_m_s, earth_rate_rad_s):
    """Velocity relative to an atmosphere turning with the Earth, m/s, ECI: v - omega x r with
    omega = (0, 0, ``earth_rate_rad_s``) rad/s, from the position ``r_eci_m`` (m) and the
    velocity ``v_eci_m_s`` (m/s)."""
    r = jnp.asarray(r_eci_m)
    wind = earth_rate_rad_s * jnp.stack([-r[..., 1], r[..., 0], jnp.zeros_like(r[..., 2])], -1)
    return jnp.asarray(v_eci_m_s) - wind


def force_and_torque(facets: Facets, velocity_body_m_s, density_kg_m3):
    """(force N, torque N m), each (3,) in body axes, of the free-molecular flow of density
    ``density_kg_m3`` (kg/m^3) on ``facets`` moving at ``velocity_body_m_s`` (m/s, body axes,
    relative to the air; see the module docstring)."""
    v = jnp.asarray(velocity_body_m_s)
    speed = jnp.sqrt(vec3.dot(v, v))
    u = v / speed
    cos = facets.normal @ u  # (F,)
    cos = jnp.where(cos > 0, cos, 0.0)  # facets facing away from the flow
    st, sn = facets.accommodation_tangential, facets.accommodation_normal
    scale = -density_kg_m3 * speed * speed * facets.area * cos
    normal_part = (2.0 - sn - st) * cos + sn * facets.reemission_speed_ratio
    force_each = scale[:, None] * (st[:, None] * u + normal_part[:, None] * facets.normal)
    torque = jnp.sum(vec3.cross(facets.centre, force_each), axis=0)
    return jnp.sum(force_each, axis=0), torque
