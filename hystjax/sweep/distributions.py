"""The distribution language of a sweep's ``vary``: which fields a member draws and from what.

``FIELD=DIST`` items (or a ``{field: DIST}`` mapping) parse to a :class:`Dist` (a scalar
distribution in the field's unit, the suffix of its name) or, for ``attitude``, an
:class:`AttitudeDist`; :data:`FIELDS` lists the fields with their fixed key ids. The samplers
draw initial attitudes as unit quaternions, scalar first. The grammar and the fields' meaning:
docs/sweep.md.
"""

from __future__ import annotations

import dataclasses
import math
import re

import jax
import jax.numpy as jnp

from .. import attitude, overrides

#: The fields a sweep can vary and their key ids (fixed: changing one changes its draws).
FIELDS = {
    "attitude": 1,
    "roll_deg": 2,
    "pitch_deg": 3,
    "yaw_deg": 4,
    "rates_deg_s": 5,
    "rate_x_deg_s": 6,
    "rate_y_deg_s": 7,
    "rate_z_deg_s": 8,
    "inertia_xx_scale": 9,
    "inertia_yy_scale": 10,
    "inertia_zz_scale": 11,
    "rod_moment_scale": 12,
    "residual_moment_x_A_m2": 13,
    "residual_moment_y_A_m2": 14,
    "residual_moment_z_A_m2": 15,
    "epoch_offset_days": 16,
    "flux_stretch": 17,
    "field_stretch": 18,
}

_NON_NEGATIVE = ("rod_moment_scale",)  # 0 is a sweep without rods
_POSITIVE = tuple(n for n in FIELDS if n in overrides.POSITIVE and n not in _NON_NEGATIVE)
_KINDS = {"const": 1, "uniform": 2, "normal": 2, "lognormal": 2, "loguniform": 2}
_GRAMMAR = (
    "a number, const(x), uniform(a,b), normal(mu,sigma), lognormal(mu,sigma) or loguniform(a,b)"
)
_ATTITUDE_GRAMMAR = "so3, vertical(SPREAD_DEG) or rpy"


@dataclasses.dataclass(frozen=True)
class Dist:
    """A scalar distribution of the ``--vary`` grammar (see docs/sweep.md).

    Attributes:
        kind: "const", "uniform", "normal", "lognormal" or "loguniform".
        args: its numbers, in the unit of the field it is drawn for.
    """

    kind: str
    args: tuple[float, ...]

    def sample(self, key, shape=()) -> jax.Array:
        """Draw ``shape`` values from ``key`` (pure; traceable)."""
        a = self.args
        if self.kind == "const":
            return jnp.full(shape, a[0])
        if self.kind == "uniform":
            return jax.random.uniform(key, shape, minval=a[0], maxval=a[1])
        if self.kind == "normal":
            return a[0] + a[1] * jax.random.normal(key, shape)
        if self.kind == "lognormal":
            return jnp.exp(a[0] + a[1] * jax.random.normal(key, shape))
        lo, hi = math.log(a[0]), math.log(a[1])
        return jnp.exp(jax.random.uniform(key, shape, minval=lo, maxval=hi))

    def __str__(self) -> str:
        return f"{self.kind}({', '.join(repr(x) for x in self.args)})"


@dataclasses.dataclass(frozen=True)
class AttitudeDist:
    """The ``attitude`` field: ``so3``, ``vertical(spread_deg)`` or ``rpy``.

    Attributes:
        kind: "so3", "vertical" or "rpy".
        spread_deg: half-angle of the cap about the local vertical, deg (``vertical`` only).
    """

    kind: str
    spread_deg: float = 180.0

    def __str__(self) -> str:
        return f"vertical({self.spread_deg!r})" if self.kind == "vertical" else self.kind


def parse_dist(field: str, text: str) -> Dist | AttitudeDist:
    """Parse one ``FIELD=DIST`` value; ValueError with a one-line message naming both on error."""
    if field not in FIELDS:
        raise ValueError(f"vary: unknown field {field!r}; expected one of {', '.join(FIELDS)}")
    raw = str(text).strip()
    where = f"vary {field}={text}"
    m = re.fullmatch(r"([A-Za-z0-9_]+)\s*(?:\((.*)\))?", raw)
    if field == "attitude":
        if m is None:
            raise ValueError(f"{where}: expected {_ATTITUDE_GRAMMAR}")
        name, inner = m.group(1).lower(), m.group(2)
        if name in ("so3", "rpy") and inner is None:
            return AttitudeDist(name)
        if name == "vertical" and inner is not None:
            spread = _numbers(where, inner, 1)[0]
            if not 0.0 < spread <= 180.0:
                raise ValueError(f"{where}: the spread must be in (0, 180] deg, got {spread!r}")
            return AttitudeDist("vertical", spread)
        raise ValueError(f"{where}: expected {_ATTITUDE_GRAMMAR}")
    try:
        value = float(raw)
    except ValueError:
        value = None
    if value is not None:
        dist = Dist("const", (_finite(where, value),))
    else:
        if m is None or m.group(2) is None or m.group(1).lower() not in _KINDS:
            raise ValueError(f"{where}: expected {_GRAMMAR}")
        kind = m.group(1).lower()
        args = _numbers(where, m.group(2), _KINDS[kind])
        if kind in ("uniform", "loguniform") and not args[0] <= args[1]:
            raise ValueError(f"{where}: need a <= b, got a={args[0]!r}, b={args[1]!r}")
        if kind in ("normal", "lognormal") and args[1] < 0:
            raise ValueError(f"{where}: sigma must be >= 0, got {args[1]!r}")
        if kind == "loguniform" and args[0] <= 0:
            raise ValueError(f"{where}: loguniform needs 0 < a, got a={args[0]!r}")
        dist = Dist(kind, args)
    lowest = {
        "const": lambda a: a[0],
        "uniform": lambda a: a[0],
        "loguniform": lambda a: a[0],
        "lognormal": lambda a: math.inf,
        "normal": lambda a: a[0] - 6.0 * a[1],
    }[dist.kind](dist.args)
    if field in _POSITIVE and not lowest > 0:
        raise ValueError(f"{where}: {field} must be positive (for normal, mu - 6 sigma > 0)")
    if field in _NON_NEGATIVE and not lowest >= 0:
        raise ValueError(f"{where}: {field} must be non-negative (for normal, mu - 6 sigma >= 0)")
    return dist


def _finite(where, x):
    if not math.isfinite(x):
        raise ValueError(f"{where}: {x!r} is not a finite number")
    return x


def _numbers(where, inner, count):
    parts = [p.strip() for p in inner.split(",")] if inner.strip() else []
    if len(parts) != count:
        raise ValueError(
            f"{where}: expected {count} number(s) in the parentheses, got {len(parts)}"
        )
    out = []
    for p in parts:
        try:
            out.append(_finite(where, float(p)))
        except ValueError as exc:
            if "finite" in str(exc):
                raise
            raise ValueError(f"{where}: {p!r} is not a number") from None
    return tuple(out)


def parse_vary(items) -> dict[str, Dist | AttitudeDist]:
    """``["FIELD=DIST", ...]`` (CLI form) or a ``{field: DIST}`` mapping to parsed distributions;
    each field at most once; ``roll_deg``/``pitch_deg``/``yaw_deg`` only with ``attitude=rpy``
    (implied when ``attitude`` is not given)."""
    pairs = []
    if isinstance(items, dict):
        pairs = list(items.items())
    else:
        for item in items:
            if "=" not in str(item):
                raise ValueError(f"vary {item}: expected FIELD=DIST")
            field, text = str(item).split("=", 1)
            pairs.append((field.strip(), text))
    out = {}
    for field, text in pairs:
        if field in out:
            raise ValueError(f"vary {field}={text}: {field} is given twice")
        out[field] = text if isinstance(text, (Dist, AttitudeDist)) else parse_dist(field, text)
    rpy = [f for f in ("roll_deg", "pitch_deg", "yaw_deg") if f in out]
    if rpy:
        att = out.setdefault("attitude", AttitudeDist("rpy"))
        if att.kind != "rpy":
            raise ValueError(f"vary {rpy[0]}: only with attitude=rpy, not attitude={att}")
    return out


# ------------------------------------------------------------------------------------------------
# Attitude samplers


def sample_so3(key, shape=()) -> jax.Array:
    """Uniform random rotations (Haar measure) as unit quaternions (..., 4), scalar first, by
    Shoemake's method (uniform on the 3-sphere; the sign is not normalised)."""
    u1, u2, u3 = jax.random.uniform(key, (3, *shape))
    a, b = jnp.sqrt(1.0 - u1), jnp.sqrt(u1)
    t2, t3 = 2 * jnp.pi * u2, 2 * jnp.pi * u3
    return jnp.stack([b * jnp.cos(t3), a * jnp.sin(t2), a * jnp.cos(t2), b * jnp.sin(t3)], -1)


def sample_vertical(key, spread_deg, shape=()) -> jax.Array:
    """Rotations C_bo (orbital -> body) as unit quaternions (..., 4) with the boom +X uniform over
    the spherical cap of half-angle ``spread_deg`` (deg) about the zenith and a uniform turn about
    the boom. ``spread_deg = 180`` gives the Haar measure."""
    u = jax.random.uniform(key, (3, *shape))
    cos_t = 1.0 - u[0] * (1.0 - jnp.cos(jnp.deg2rad(spread_deg)))
    sin_t = jnp.sqrt(jnp.maximum(1.0 - cos_t**2, 0.0))
    phi = 2 * jnp.pi * u[1]
    bx, by, bz = cos_t, sin_t * jnp.cos(phi), sin_t * jnp.sin(phi)
    roll = -jnp.arcsin(jnp.clip(bz, -1.0, 1.0))
    pitch = jnp.arctan2(by, bx)
    yaw = 2 * jnp.pi * u[2] - jnp.pi
    return attitude.quat_from_dcm(attitude.rpy_dcm(roll, pitch, yaw))
