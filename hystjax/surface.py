"""The spacecraft's outer surface as flat facets, for the surface forces (solar radiation
pressure, :mod:`hystjax.solar_pressure`; the aerodynamic force, :mod:`hystjax.aerodynamics`).

A facet is a flat plate with an area, an outward unit normal, a centre of pressure, optical
coefficients (the fractions of the incident light reflected specularly and diffusely; the rest
is absorbed) and gas-surface coefficients (the tangential and normal momentum accommodation of
the air molecules, and the speed of the diffusely re-emitted molecules as a fraction of the
incident speed). :func:`box` makes the six faces of a rectangular body, :func:`panel` a flat two-sided panel,
:func:`boom` a cylindrical boom as a prism, and :func:`concat` joins sets of facets (a box and
its panels and booms). Shadowing of one facet by another is not
modelled: exact for a convex body such as a box, an approximation for panels that can shade it.

Units: m, m^2; body axes.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import _pytree


@_pytree.dataclass
class Facets:
    """Flat facets (F of them), all fields arrays (trainable, vmappable).

    Attributes:
        area: (F,) area of each facet, m^2.
        normal: (F, 3) outward unit normal, body axes.
        centre: (F, 3) centre of pressure relative to the centre of mass, body axes, m.
        specular: (F,) fraction of the incident light reflected specularly, 0-1.
        diffuse: (F,) fraction reflected diffusely (Lambertian), 0-1; specular + diffuse <= 1,
            the rest absorbed.
        accommodation_tangential: (F,) tangential momentum accommodation sigma_t of the air
            molecules, 0-1 (1: all tangential momentum given to the facet).
        accommodation_normal: (F,) normal momentum accommodation sigma_n, 0-1 (0: specular
            reflection of the molecules; 1: diffuse re-emission at the speed below).
        reemission_speed_ratio: (F,) speed of the re-emitted molecules over the incident speed,
            dimensionless (about 0.05 to 0.1 for a wall near room temperature in low orbit).
    """

    area: jax.Array
    normal: jax.Array
    centre: jax.Array
    specular: jax.Array
    diffuse: jax.Array
    accommodation_tangential: jax.Array
    accommodation_normal: jax.Array
    reemission_speed_ratio: jax.Array

    @property
    def count(self) -> int:
        return self.area.shape[-1]


#: Gas-surface defaults (assumed): full accommodation, molecules re-emitted at a tenth of the
#: incident speed. At normal incidence they give the drag coefficient 2 (1 + 0.1) = 2.2 that is
#: customary for small satellites in low orbit.
ACCOMMODATION = 1.0
REEMISSION_SPEED_RATIO = 0.1


def facets(area, normal, centre, specular, diffuse, accommodation_tangential=ACCOMMODATION,
           accommodation_normal=ACCOMMODATION,
           reemission_speed_ratio=REEMISSION_SPEED_RATIO) -> Facets:
    """Facets from array-likes (areas m^2, centres m, the rest dimensionless; see
    :class:`Facets`), checked: positive areas, unit normals (normalised here), optical
    fractions and accommodation coefficients in [0, 1] with specular + diffuse <= 1, and a
    re-emission speed ratio in [0, 1]. Raises ValueError naming the field and the facet."""
    area = np.atleast_1d(np.asarray(area, np.float64))
    n = area.shape[0]
    normal = np.asarray(normal, np.float64).reshape(n, 3)
    centre = np.asarray(centre, np.float64).reshape(n, 3)
    specular = np.broadcast_to(np.asarray(specular, np.float64), (n,))
    diffuse = np.broadcast_to(np.asarray(diffuse, np.float64), (n,))
    gas = [np.broadcast_to(np.asarray(x, np.float64), (n,)) for x in
           (accommodation_tangential, accommodation_normal, reemission_speed_ratio)]
    in_unit = lambda x: (x >= 0) & (x <= 1)  # noqa: E731
    for name, values, ok in (("area", area, area > 0),
                             ("specular", specular, (specular >= 0) & (specular <= 1)),
                             ("diffuse", diffuse, (diffuse >= 0) & (diffuse <= 1)),
                             ("specular + diffuse", specular + diffuse, specular + diffuse <= 1 + 1e-12),
                             ("accommodation_tangential", gas[0], in_unit(gas[0])),
                             ("accommodation_normal", gas[1], in_unit(gas[1])),
                             ("reemission_speed_ratio", gas[2], in_unit(gas[2]))):
        bad = np.flatnonzero(~(ok & np.isfinite(values)))
        if bad.size:
            raise ValueError(f"facets: {name} of facet {bad[0]} is {float(values[bad[0]]):g}; "
                             + ("must be positive" if name == "area" else "must be in [0, 1]"))
    length = np.linalg.norm(normal, axis=1)
    bad = np.flatnonzero(~(np.isfinite(length) & (length > 0)))
    if bad.size:
        raise ValueError(f"facets: normal of facet {bad[0]} is {normal[bad[0]].tolist()}; "
                         "must be a nonzero vector")
    if not np.all(np.isfinite(centre)):
        raise ValueError("facets: every centre must be finite (m)")
    f = lambda x: jnp.asarray(x, jnp.float64)
    return Facets(f(area), f(normal / length[:, None]), f(centre), f(specular), f(diffuse),
                  *(f(x) for x in gas))


def box(size_m, *, specular=0.1, diffuse=0.2, offset_m=(0.0, 0.0, 0.0),
        accommodation_tangential=ACCOMMODATION, accommodation_normal=ACCOMMODATION,
        reemission_speed_ratio=REEMISSION_SPEED_RATIO) -> Facets:
    """The six faces of a rectangular box of edges ``size_m`` = (x, y, z), m, aligned with the
    body axes, its centre at ``offset_m`` (m) from the centre of mass; optical fractions shared
    by all faces (defaults: a CubeSat's mix of solar cells and anodised aluminium, assumed) and
    gas-surface coefficients shared too (defaults: :data:`ACCOMMODATION`,
    :data:`REEMISSION_SPEED_RATIO`)."""
    size = np.asarray(size_m, np.float64)
    if size.shape != (3,) or not np.all(size > 0):
        raise ValueError(f"box: size_m must be three positive lengths (m), got {size_m!r}")
    offset = np.asarray(offset_m, np.float64)
    normals, centres, areas = [], [], []
    for axis in range(3):
        others = [size[i] for i in range(3) if i != axis]
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            normals.append(n)
            centres.append(offset + n * size[axis] / 2)
            areas.append(others[0] * others[1])
    return facets(areas, normals, centres, specular, diffuse, accommodation_tangential,
                  accommodation_normal, reemission_speed_ratio)


def panel(size_m, normal, *, centre_m=(0.0, 0.0, 0.0), specular=0.1, diffuse=0.2,
          back_specular=None, back_diffuse=None, **gas) -> Facets:
    """A flat panel (a solar array, a deployed antenna plate) of ``size_m`` = (width, height),
    m, its front facing ``normal`` (body axes) and its centre at ``centre_m`` (m from the
    centre of mass): two facets, front and back, each of the whole area; the back's optical
    fractions default to the front's. ``gas``: the gas-surface keywords of :func:`facets`."""
    w, h = (float(x) for x in np.broadcast_to(np.asarray(size_m, np.float64), (2,)))
    if not (w > 0 and h > 0):
        raise ValueError(f"panel: size_m must be two positive lengths (m), got {size_m!r}")
    n = np.asarray(normal, np.float64)
    back_specular = specular if back_specular is None else back_specular
    back_diffuse = diffuse if back_diffuse is None else back_diffuse
    return facets([w * h, w * h], [n, -n], [centre_m, centre_m], [specular, back_specular],
                  [diffuse, back_diffuse], **gas)


def boom(length_m, diameter_m, axis, *, start_m=(0.0, 0.0, 0.0), sides=8, specular=0.1,
         diffuse=0.2, **gas) -> Facets:
    """A cylindrical boom of ``length_m`` and ``diameter_m`` (m) from ``start_m`` (m from the
    centre of mass) along ``axis`` (body axes), as the ``sides`` long faces of a regular prism
    of the same perimeter, each face's centre of pressure at its middle (the ends are left
    out: a boom's ends are small). Seen across its axis the prism's projected area is the
    cylinder's L d on average over the roll angle (Cauchy: a convex polygon's mean width is
    its perimeter over pi), and from 5.2 % below to 2.6 % above it for 8 sides. ``gas``: the
    keywords of :func:`facets`."""
    if not (length_m > 0 and diameter_m > 0 and isinstance(sides, int) and sides >= 3):
        raise ValueError(f"boom: length_m and diameter_m must be positive (m) and sides an "
                         f"integer >= 3, got {length_m!r}, {diameter_m!r}, {sides!r}")
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    phi = 2 * np.pi * np.arange(sides) / sides
    normals = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
    width = np.pi * diameter_m / sides  # the perimeter shared among the faces
    inradius = width / (2.0 * np.tan(np.pi / sides))
    middle = np.asarray(start_m, np.float64) + 0.5 * length_m * a
    return facets(np.full(sides, width * length_m), normals, middle + inradius * normals,
                  specular, diffuse, **gas)


def concat(*parts: Facets) -> Facets:
    """One set of facets from several."""
    return jax.tree_util.tree_map(lambda *a: jnp.concatenate(a, axis=0), *parts)
