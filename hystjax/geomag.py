r"""Geomagnetic field models: the IGRF-14 main field and its tilted centred dipole.

All functions are pure JAX (``jit``, ``vmap``, ``grad``), accept leading batch axes that
broadcast against each other, and compute in float64 when ``jax_enable_x64`` is on.

Units: positions and radii in km, angles in radians, dates as decimal years (e.g. 2025.5), fields
in nT, Gauss coefficients in nT (secular variation in nT/yr), dipole moments in A m^2.

Frames: geocentric spherical (r, colatitude theta, east longitude phi) with field components
(B_r up, B_theta south, B_phi east), and the Earth-fixed Cartesian frame (x towards the Greenwich
meridian on the equator, z towards the geographic north pole).  No geodetic conversion is done.

Model (IGRF-14: Alken et al., 2025, doi:10.5281/zenodo.14012302; Langel, 1987, "The main field",
in Geomagnetism vol. 1, ed. Jacobs; Winch et al., 2005, Geophys. J. Int. 160, 487):
B = -grad V with the internal potential

    V(r, theta, phi, t) = a sum_{n=1}^{N} (a/r)^{n+1} sum_{m=0}^{n}
                          [g_n^m(t) cos(m phi) + h_n^m(t) sin(m phi)] P_n^m(cos theta),

a = 6371.2 km, P_n^m the Schmidt quasi-normalised associated Legendre functions (no
Condon-Shortley phase).  The potential is evaluated in Cartesian form, which has no coordinate
singularity on the polar axis, so values *and derivatives* are exact at the poles:
P_n^m(cos theta) cos/sin(m phi) = R_n^m(z/r) Re/Im[((x + i y)/r)^m], where
R_n^m = P_n^m / sin^m(theta) is a polynomial in cos(theta) (see :func:`_harmonics`).

The field B = -grad V is evaluated in closed form by Cunningham's recursion of the solid
harmonics in Cartesian coordinates (Montenbruck & Gill, 2000, "Satellite Orbits", eqs. 3.29-3.33,
written there for the gravity field), unrolled over the static degree: no trigonometric function,
no division by sin(theta), and one fused kernel per batch of points (:func:`igrf_field_ecef`).
:func:`igrf_potential_ecef` keeps the potential itself, whose automatic gradient the tests check
the closed form against.
"""

from __future__ import annotations

import functools
import importlib.resources
import json
import math

import jax
import jax.numpy as jnp
import numpy as np

from . import _pytree

#: IGRF reference radius a (km).
REFERENCE_RADIUS_KM = 6371.2
#: Years covered by IGRF-14: 5-year epochs 1900-2025, then the predictive SV to 2030.
#: Outside this range the functions extrapolate linearly (they never raise under ``jit``).
IGRF_VALID_YEARS = (1900.0, 2030.0)
#: Vacuum permeability mu0 (N A^-2), CODATA 2018.
MU0 = 1.25663706212e-6


@_pytree.dataclass
class IGRFCoefficients:
    """IGRF Gauss coefficients as a pytree.

    ``epochs`` (E,) decimal years; ``g``, ``h`` (E, N+1, N+1) in nT, indexed [epoch, n, m]
    (zero for m > n, for n = 0 and for h with m = 0); ``g_sv``, ``h_sv`` (N+1, N+1) the secular
    variation after the last epoch, nT/yr.
    """

    epochs: jax.Array
    g: jax.Array
    h: jax.Array
    g_sv: jax.Array
    h_sv: jax.Array

    @property
    def degree(self) -> int:
        """Maximum spherical-harmonic degree N."""
        return self.g.shape[-1] - 1


def _float_dtype():
    return jnp.result_type(float)  # float64 iff x64 is enabled


def load_igrf() -> IGRFCoefficients:
    """The packaged IGRF-14 coefficients (``hystjax/data/igrf14.json``), cached per float dtype."""
    return _load_igrf(np.dtype(_float_dtype()).name)


@functools.lru_cache(maxsize=None)
def _load_igrf(dtype: str) -> IGRFCoefficients:
    doc = json.loads((importlib.resources.files("hystjax") / "data" / "igrf14.json").read_text())
    if doc.get("format") != "hystjax-igrf/1":
        raise ValueError(f"igrf14.json: unknown format {doc.get('format')!r}")
    with jax.ensure_compile_time_eval():  # concrete arrays even if first called under jit
        return IGRFCoefficients(**{k: jnp.asarray(np.asarray(doc[k], np.float64), dtype)
                                   for k in ("epochs", "g", "h", "g_sv", "h_sv")})


def igrf_coefficients(decimal_year, coeffs: IGRFCoefficients | None = None):
    """Gauss coefficients (g, h), each (..., N+1, N+1) in nT, at ``decimal_year`` (...,) (years).

    IGRF convention: linear in time between the 5-year epochs t_k,
    g(t) = g_k + (g_{k+1} - g_k) (t - t_k) / (t_{k+1} - t_k), and after the last epoch
    g(t) = g_last + g_sv (t - t_last).  Dates outside :data:`IGRF_VALID_YEARS` extrapolate the
    first interval's slope (before 1900) or the secular variation (after 2030); they are not
    clamped and raise nothing.  Times are decimal years as given; the model does not know about
    calendars (the IGRF epochs are 1 January of each epoch year).
    """
    c = load_igrf() if coeffs is None else coeffs
    t = jnp.asarray(decimal_year, _float_dtype())
    return _piecewise_linear(c.epochs, c.g, c.g_sv, t), _piecewise_linear(c.epochs, c.h, c.h_sv, t)


def _piecewise_linear(epochs, values, last_rate, t):
    """Values (..., *S) at times t (...,): linear between the epochs (E,) of ``values``
    (E, *S), then ``last_rate`` (*S) per unit of t after the last epoch (the IGRF convention of
    :func:`igrf_coefficients`)."""
    step = jnp.diff(epochs).reshape((-1,) + (1,) * (values.ndim - 1))
    rate = jnp.concatenate([jnp.diff(values, axis=0) / step, last_rate[None]])
    k = jnp.clip(jnp.searchsorted(epochs, t, side="right") - 1, 0, epochs.shape[0] - 1)
    dt = (t - epochs[k]).reshape(jnp.shape(t) + (1,) * (values.ndim - 1))
    return values[k] + rate[k] * dt


@functools.lru_cache(maxsize=None)
def _recursion_tables(n_max: int):
    """Coefficients of the Schmidt recursion, (N+1, N+1) each, for :func:`_harmonics`."""
    n, m = np.meshgrid(np.arange(n_max + 1), np.arange(n_max + 1), indexing="ij")
    below = m < n
    root = np.sqrt(np.where(below, n**2 - m**2, 1.0))
    alpha = np.where(below, (2 * n - 1) / root, 0.0)
    beta = np.where(below, np.sqrt(np.clip((n - 1) ** 2 - m**2, 0, None)) / root, 0.0)
    # Sectoral R_n^n: R_0^0 = R_1^1 = 1, R_n^n = sqrt((2n-1)/(2n)) R_{n-1}^{n-1} (n >= 2).
    ratios = [1.0, 1.0] + [np.sqrt((2 * k - 1) / (2 * k)) for k in range(2, n_max + 1)]
    sectoral = np.cumprod(ratios)
    return alpha, beta, np.diag(sectoral[: n_max + 1])


def _harmonics(u, v, w, n_max: int):
    r"""Surface harmonics at the unit vector (u, v, w) = (x, y, z) / r, by recursion.

    Returns R (..., N+1, N+1) with R[n, m] = R_n^m(w) = P_n^m(cos theta) / sin^m(theta), and
    C, S (..., N+1) with C[m] + i S[m] = (u + i v)^m = sin^m(theta) exp(i m phi).
    P_n^m are Schmidt quasi-normalised; R obeys the standard Schmidt recursion (Langel, 1987;
    Winch et al., 2005) with sin(theta) factored out of the sectoral terms:
    R_n^n = sqrt((2n-1)/(2n)) R_{n-1}^{n-1} (R_0^0 = R_1^1 = 1) and, for m < n,
    R_n^m = [(2n-1) w R_{n-1}^m - sqrt((n-1)^2 - m^2) R_{n-2}^m] / sqrt(n^2 - m^2).
    Everything is a polynomial in (u, v, w), so smooth everywhere, the poles included.
    """
    alpha, beta, sectoral = _recursion_tables(n_max)
    r0 = jnp.broadcast_to(jnp.asarray(sectoral[0], w.dtype), w.shape + (n_max + 1,))
    c0, s0 = jnp.ones_like(u), jnp.zeros_like(u)

    def step(carry, table):  # degree n-1, n-2 -> n
        r1, r2, c, s = carry
        a, b, d = table
        rn = a * w[..., None] * r1 - b * r2 + d
        c, s = u * c - v * s, u * s + v * c
        return (rn, r1, c, s), (rn, c, s)

    tables = tuple(jnp.asarray(t[1:], w.dtype) for t in (alpha, beta, sectoral))
    _, (r, c, s) = jax.lax.scan(step, (r0, jnp.zeros_like(r0), c0, s0), tables)
    return (jnp.moveaxis(jnp.concatenate([r0[None], r]), 0, -2),
            jnp.moveaxis(jnp.concatenate([c0[None], c]), 0, -1),
            jnp.moveaxis(jnp.concatenate([s0[None], s]), 0, -1))


def _potential(position_km, g, h):
    """Internal potential V (nT km) at Earth-fixed ``position_km`` (..., 3); g, h in nT."""
    n_max = g.shape[-1] - 1
    r = jnp.linalg.norm(position_km, axis=-1)
    u, v, w = jnp.moveaxis(position_km, -1, 0) / r
    legendre, cos_m, sin_m = _harmonics(u, v, w, n_max)
    terms = legendre * (g * cos_m[..., None, :] + h * sin_m[..., None, :])
    radial = (REFERENCE_RADIUS_KM / r[..., None]) ** (jnp.arange(n_max + 1) + 1)
    return REFERENCE_RADIUS_KM * jnp.sum(radial * jnp.sum(terms, axis=-1), axis=-1)


def _checked(coeffs, max_degree):
    """The coefficients to use (the packaged ones when ``coeffs`` is None), checking that
    ``max_degree`` (static) is within their degree."""
    c = load_igrf() if coeffs is None else coeffs
    if not 1 <= max_degree <= c.degree:
        raise ValueError(f"max_degree must be in 1..{c.degree}, got {max_degree}")
    return c


def _truncated(decimal_year, max_degree, coeffs):
    """(g, h) at ``decimal_year`` (years), nT, cut to ``max_degree`` (static, checked)."""
    c = _checked(coeffs, max_degree)
    g, h = igrf_coefficients(decimal_year, c)
    return g[..., : max_degree + 1, : max_degree + 1], h[..., : max_degree + 1, : max_degree + 1]


def igrf_potential_ecef(position_km, decimal_year, *, max_degree: int = 13,
                        coeffs: IGRFCoefficients | None = None):
    """IGRF internal potential V (...,) in nT km at Earth-fixed ``position_km`` (..., 3) in km
    and ``decimal_year`` (...,) in years (module docstring); the field is -grad V."""
    g, h = _truncated(decimal_year, max_degree, coeffs)
    return _potential(jnp.asarray(position_km, _float_dtype()), g, h)


@functools.lru_cache(maxsize=None)
def _cunningham_tables(n_max: int):
    """The linear map from the Schmidt coefficients to the weights of the field sums, and the
    coefficients of the recursion, laid out by order m (rows) and degree n = m + j (columns).

    Montenbruck & Gill (2000) eq. 3.33 writes each Cartesian component of grad V as a sum over
    the solid harmonics V_{n'm'}, W_{n'm'} of degree n' = n + 1 (2 <= n' <= N + 1) with weights
    linear in the *unnormalised* coefficients; the Schmidt ones convert as
    g_unnorm = g sqrt(2 (n-m)! / (n+m)!) for m > 0.  Returns ``to_v``, ``to_w`` (3, M, M,
    2 (N+1)^2) with M = N + 2, mapping [g.ravel(), h.ravel()] to the weight of V_{m+j, m} (of
    W_{m+j, m}) in component (x, y, z) of grad V, and ``alpha``, ``beta`` (M, M), the
    coefficients (2n-1)/(n-m) and (n+m-1)/(n-m) of eq. 3.30 at n = m + j (zero beyond N + 1).
    """
    size, width = (n_max + 1) ** 2, n_max + 2
    to_v = np.zeros((3, width, width, 2 * size))
    to_w = np.zeros((3, width, width, 2 * size))
    for n in range(1, n_max + 1):
        for m in range(n + 1):
            c = n * (n_max + 1) + m  # g[n, m] in the flattened (g, h)
            s = size + c  # h[n, m]
            k = 1.0 if m == 0 else math.sqrt(2.0 * math.factorial(n - m) / math.factorial(n + m))
            up, same = (m + 1, n - m), (m, n + 1 - m)  # V_{n+1,m+1}, V_{n+1,m} as (order, j)
            if m == 0:  # eq. 3.33, m = 0
                to_v[(0, *up, c)] -= k
                to_w[(1, *up, c)] -= k
            else:  # eq. 3.33, m > 0
                f = (n - m + 2) * (n - m + 1)
                down = (m - 1, n + 2 - m)  # V_{n+1,m-1}
                to_v[(0, *up, c)] -= 0.5 * k
                to_w[(0, *up, s)] -= 0.5 * k
                to_v[(0, *down, c)] += 0.5 * f * k
                to_w[(0, *down, s)] += 0.5 * f * k
                to_w[(1, *up, c)] -= 0.5 * k
                to_v[(1, *up, s)] += 0.5 * k
                to_w[(1, *down, c)] -= 0.5 * f * k
                to_v[(1, *down, s)] += 0.5 * f * k
            to_v[(2, *same, c)] -= (n - m + 1) * k
            to_w[(2, *same, s)] -= (n - m + 1) * k
    m, j = np.meshgrid(np.arange(width), np.arange(width), indexing="ij")
    n = m + j
    inside = (j >= 1) & (n <= n_max + 1)
    alpha = np.where(inside, (2 * n - 1) / np.maximum(j, 1), 0.0)
    beta = np.where(inside, (n + m - 1) / np.maximum(j, 1), 0.0)
    return to_v, to_w, alpha, beta


def _field_from_weights(x, y, z, weight_v, weight_w, n_max: int):
    """B = -grad V (..., 3) in nT at Earth-fixed x, y, z (km) from the weights of
    :func:`_cunningham_tables` (..., 3, M, M).

    Cunningham's recursion (Montenbruck & Gill eqs. 3.29-3.31, unnormalised, no Condon-Shortley
    phase, a the reference radius), one order m at a time (a ``lax.scan`` over m, the degrees
    unrolled inside): the sectoral harmonics V_00 = a / r, W_00 = 0,
    V_{m+1,m+1} = (2m+1) (x a/r^2 V_mm - y a/r^2 W_mm),
    W_{m+1,m+1} = (2m+1) (x a/r^2 W_mm + y a/r^2 V_mm), carried from one order to the next, and
    down each order V_nm = (2n-1)/(n-m) z a/r^2 V_{n-1,m} - (n+m-1)/(n-m) a^2/r^2 V_{n-2,m}
    (W alike), each harmonic added to the three sums as soon as it is made.  The loop over
    orders keeps the compiled kernel small, whatever XLA fuses it with.
    """
    _, _, alpha, beta = _cunningham_tables(n_max)
    a = REFERENCE_RADIUS_KM
    inv = 1.0 / (x * x + y * y + z * z)
    rho, xi, eta, zeta = a * a * inv, x * a * inv, y * a * inv, z * a * inv

    def order(carry, xs):
        v_mm, w_mm, *sums = carry
        m, alpha_m, beta_m, weight_vm, weight_wm = xs
        for sectoral, weights in ((v_mm, weight_vm), (w_mm, weight_wm)):
            previous, current = 0.0, sectoral
            for j in range(n_max + 2):
                if j:
                    previous, current = current, alpha_m[j] * zeta * current - beta_m[j] * rho * previous
                for i in range(3):
                    sums[i] = sums[i] + weights[..., i, j] * current
        factor = 2.0 * m + 1.0
        return (factor * (xi * v_mm - eta * w_mm), factor * (xi * w_mm + eta * v_mm), *sums), None

    zero = jnp.zeros_like(x)
    xs = (jnp.arange(n_max + 2, dtype=x.dtype), jnp.asarray(alpha, x.dtype), jnp.asarray(beta, x.dtype),
          jnp.moveaxis(weight_v, -2, 0), jnp.moveaxis(weight_w, -2, 0))
    (_, _, *sums), _ = jax.lax.scan(order, (a * jnp.sqrt(inv), zero, zero, zero, zero), xs)
    return -jnp.stack(sums, -1)


def _weight_tables(c: IGRFCoefficients, max_degree: int):
    """The weights of :func:`_field_from_weights` at each epoch of ``c`` (E, 3, M, M) and after
    the last one per year (3, M, M), for V and for W.  The weights are linear in the
    coefficients, so they follow the coefficients' piecewise-linear time dependence exactly."""
    to_v, to_w, _, _ = _cunningham_tables(max_degree)
    cut = slice(0, max_degree + 1)

    def flat(g, h):
        g, h = g[..., cut, cut], h[..., cut, cut]
        return jnp.concatenate([g.reshape(*g.shape[:-2], -1), h.reshape(*h.shape[:-2], -1)], -1)

    table, rate = flat(c.g, c.h), flat(c.g_sv, c.h_sv)
    return tuple((jnp.einsum("cmjk,...k->...cmj", jnp.asarray(t, table.dtype), table),
                  jnp.einsum("cmjk,...k->...cmj", jnp.asarray(t, rate.dtype), rate))
                 for t in (to_v, to_w))


@functools.lru_cache(maxsize=None)
def _packaged_weight_tables(dtype: str, max_degree: int):
    """:func:`_weight_tables` of the packaged coefficients, computed once per dtype and degree."""
    with jax.ensure_compile_time_eval():  # concrete arrays even if first called under jit
        return _weight_tables(load_igrf(), max_degree)


def igrf_field_ecef(position_km, decimal_year, *, max_degree: int = 13,
                    coeffs: IGRFCoefficients | None = None):
    """IGRF main field B = -grad V (..., 3) in nT, Earth-fixed frame, at ``position_km`` (..., 3).

    ``position_km``: Earth-fixed (geocentric Cartesian) position in km, any nonzero radius;
    ``decimal_year`` (...,) in years, broadcast against the position's leading axes;
    ``max_degree`` (static) truncates the expansion at degree 1 <= N <= 13.  The gradient is in
    closed form (module docstring), a polynomial in x/r^2, y/r^2, z/r^2 and a/r: exact and smooth
    on the polar axis, and so are its own derivatives.
    """
    c = _checked(coeffs, max_degree)
    if coeffs is None:
        tables = _packaged_weight_tables(np.dtype(_float_dtype()).name, max_degree)
    else:
        tables = _weight_tables(c, max_degree)
    t = jnp.asarray(decimal_year, _float_dtype())
    weight_v, weight_w = (_piecewise_linear(c.epochs, table, rate, t) for table, rate in tables)
    position = jnp.asarray(position_km, _float_dtype())
    shape = jnp.broadcast_shapes(position.shape[:-1], weight_v.shape[:-3])
    position = jnp.broadcast_to(position, shape + (3,))
    x, y, z = (position[..., i] for i in range(3))
    return _field_from_weights(x, y, z, weight_v, weight_w, max_degree)


def spherical_basis(colatitude_rad, longitude_rad):
    """Unit vectors (r_hat, theta_hat south, phi_hat east), each (..., 3), Earth-fixed frame."""
    st, ct = jnp.sin(colatitude_rad), jnp.cos(colatitude_rad)
    sp, cp = jnp.sin(longitude_rad), jnp.cos(longitude_rad)
    return (jnp.stack([st * cp, st * sp, ct], -1), jnp.stack([ct * cp, ct * sp, -st], -1),
            jnp.stack([-sp, cp, jnp.zeros_like(cp)], -1))


def igrf_field_spherical(r_km, colatitude_rad, longitude_rad, decimal_year, *,
                         max_degree: int = 13, coeffs: IGRFCoefficients | None = None):
    """IGRF main field (B_r, B_theta, B_phi) in nT, geocentric spherical components.

    ``r_km`` geocentric radius (km), ``colatitude_rad`` theta in [0, pi] (rad),
    ``longitude_rad`` east longitude phi (rad), ``decimal_year`` (years); all broadcast.
    B_r is positive outwards, B_theta southwards, B_phi eastwards:
    B_r = -dV/dr, B_theta = -(1/r) dV/dtheta, B_phi = -(1/(r sin theta)) dV/dphi.
    Computed as :func:`igrf_field_ecef` projected on :func:`spherical_basis`, which keeps values
    and derivatives finite and exact at theta = 0 and pi (where B_theta, B_phi refer to the
    limiting directions at that longitude).
    """
    basis = spherical_basis(colatitude_rad, longitude_rad)
    b = igrf_field_ecef(jnp.asarray(r_km)[..., None] * basis[0], decimal_year,
                        max_degree=max_degree, coeffs=coeffs)
    return tuple(jnp.sum(b * e, axis=-1) for e in basis)


def dipole_moment_ecef(decimal_year, *, coeffs: IGRFCoefficients | None = None):
    """Centred-dipole moment m (..., 3) in A m^2, Earth-fixed frame, at ``decimal_year`` (years).

    Matching the degree-1 potential a (a/r)^2 (g_1^0 cos theta + g_1^1 sin theta cos phi +
    h_1^1 sin theta sin phi) = (mu0 / 4 pi) m . r_hat / r^2 gives
    m = (4 pi a^3 / mu0) (g_1^1, h_1^1, g_1^0) (SI: a in m, g in T).  g_1^0 < 0, so m points
    roughly to geographic south; |m| is about 7.7e22 A m^2 in 2025.
    """
    g, h = igrf_coefficients(decimal_year, coeffs)
    g1 = jnp.stack([g[..., 1, 1], h[..., 1, 1], g[..., 1, 0]], axis=-1) * 1e-9  # T
    return 4 * jnp.pi * (REFERENCE_RADIUS_KM * 1e3) ** 3 / MU0 * g1


def dipole_field_ecef(position_km, decimal_year, *, coeffs: IGRFCoefficients | None = None):
    """Tilted centred dipole field (..., 3) in nT, Earth-fixed frame, at ``position_km`` (..., 3).

    B = (mu0 / 4 pi) [3 (m . r_hat) r_hat - m] / r^3 with m from :func:`dipole_moment_ecef`
    (the IGRF degree-1 terms at ``decimal_year``, years); ``position_km`` in km.
    """
    m = dipole_moment_ecef(decimal_year, coeffs=coeffs)
    r_vec = jnp.asarray(position_km, _float_dtype()) * 1e3  # m
    r = jnp.linalg.norm(r_vec, axis=-1, keepdims=True)
    r_hat = r_vec / r
    b = MU0 / (4 * jnp.pi) * (3 * jnp.sum(m * r_hat, -1, keepdims=True) * r_hat - m) / r**3
    return b * 1e9
