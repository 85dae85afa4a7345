"""Monte-Carlo sweeps: many releases of one satellite, vmapped in chunks, sharded over every device,
reduced on the fly, written chunk by chunk so an interrupted sweep can be resumed.

    from hystjax import sweep
    spec = sweep.SweepSpec("nwl", n=1000, orbits=30, seed=1,
                           vary={"attitude": "so3", "rates_deg_s": "normal(0, 0.02)"})
    result = sweep.run_sweep(spec, "out/sweep")        # files under out/sweep, see below
    result.members["settling_time_orbits"], result.summary["fraction_inverted"]

**What is drawn.** Member ``i`` of a sweep with seed ``s`` draws everything from the key
``fold_in(fold_in(key(s), i), FIELD_ID)``, one sub-key per field (:data:`FIELDS`, fixed ids), so a
member's numbers depend only on (seed, i, that field's distribution): not on the chunk size, the
number of devices, a resume, or which other fields are varied. The draws are computed in aligned
blocks of :data:`DRAW_BLOCK` members of one compiled shape, so they are bit-identical however a
sweep is chunked.

**Distributions** (``vary`` / ``--vary FIELD=DIST``). ``DIST`` is one of:

* a number, or ``const(x)``: that value for every member;
* ``uniform(a, b)`` (a <= b); ``normal(mu, sigma)`` (sigma >= 0);
* ``lognormal(mu, sigma)``: exp of normal(mu, sigma), so the median is exp(mu);
* ``loguniform(a, b)`` (0 < a <= b): log-uniform between a and b.

Numbers are in the field's unit (the suffix of its name). Fields (defaults: the preset's value):

* ``attitude``: ``so3`` (default: uniform over all rotations, Haar measure),
  ``vertical(SPREAD_DEG)`` (boom +X uniform over the spherical cap of half-angle SPREAD_DEG
  about the local vertical (zenith), turned about the boom uniformly; ``vertical(180)`` is
  ``so3`` again), or ``rpy`` (``roll_deg``, ``pitch_deg``, ``yaw_deg`` below; default the
  preset's angles). Relative to the orbital frame at t = 0.
* ``roll_deg``, ``pitch_deg``, ``yaw_deg``: deg, in the sense of
  :func:`hystjax.attitude.rpy_dcm` (imply ``attitude=rpy``).
* ``rates_deg_s``: deg/s, body rates relative to the orbital frame, all three body axes drawn
  independently from this one distribution; ``rate_x_deg_s``, ``rate_y_deg_s``, ``rate_z_deg_s``
  set one axis (default: the preset's ``rates_orbital_deg_s``).
* ``inertia_xx_scale``, ``inertia_yy_scale``, ``inertia_zz_scale``: dimensionless factors on the
  principal-axis elements, I' = D I D with D = diag(sqrt(scale)) (products of inertia scale with
  the geometric mean); nothing checks the triangle inequality of the drawn tensor.
* ``rod_moment_scale``: dimensionless factor on every rod's moment per gauss (the report's
  conversion constant H_DC of eqs. 40-44).
* ``residual_moment_x_A_m2``, ``..._y_...``, ``..._z_...``: A m^2, the fixed moment along each body
  axis (replaces the preset's component; quetzal1's magnet is ``residual_moment_z_A_m2``).
* ``epoch_offset_days``: days added to the orbit's epoch (Earth's rotation angle and the field's
  epoch at release; the orbit itself is unchanged).

**How members run.** A member is a pure function of (base parameters, its draws): build the
parameters, :func:`hystjax.simulator.initial_state`, then a ``lax.scan`` over orbits of a scan over
the orbit's blocks of ``steps_per_save`` steps (each block the simulator's checkpointed inner scan
of :func:`hystjax.simulator.step`). Nothing of the trajectory is stored: after every block the
off-vertical angle and the body rate are sampled and reduced (per-orbit max and min, settling
carries). The step is set so that an orbit is a whole number of blocks: dt = P / (blocks per
orbit x steps_per_save) with the number of blocks rounded up from the requested dt. A fractional
``orbits`` (at least 1) runs its whole orbits and then the partial one, rounded to the nearest
block: its samples feed the settling tests, not the per-orbit envelopes (a partial orbit's
maximum is no orbit's maximum).

A chunk of members is ``vmap``-ped and its batch is sharded over all devices (``jax.devices()``,
one mesh axis ``"members"``, :class:`jax.sharding.NamedSharding`): the chunk is padded to a
multiple of the device count (every chunk, the last too, to the same padded size: one compiled
program per sweep) and the padding is dropped afterwards. Members never interact, so the numbers
are the same whatever the chunking: bit for bit on one device layout (tested for chunk sizes and
resume), and to rounding across device counts (1 vs 8 devices: within 1e-10 relative after a few
orbits), since XLA may compile a batch of one member per device differently from a larger one.
Over long runs a tumbling member amplifies such ulp-level differences like any chaotic system.

**Results per member** (:data:`MEMBER_FIELDS`, units in the names). The off-vertical angle is the
angle between the boom +X and the zenith, the report's theta2 = acos(E11) (section 4.1.14, eq. 1).
The settling time is the first sample time from which the off-vertical angle stays below
``angle_threshold_deg`` for one whole orbit (inf if it never does within the run, a partial
last orbit included); the final libration amplitude (max off-vertical over the last whole orbit),
``inverted`` (the boom captured upside-down: the off-vertical angle stayed above 180 deg -
``angle_threshold_deg`` over the last whole orbit), the envelopes of the whole orbits (one entry
each), the same settling test on the body rate |omega| (inertial, deg/s) against
``rate_threshold_deg_s``, and health counters (rod stack overflows and beyond-tip samples, deepest
stack sampled at the block ends, a non-finite state).

**Which metric applies.** A gravity-gradient vehicle (nwl) is judged by the off-vertical angle. A
magnet-stabilised one (quetzal1: a magnet along +Z) has no preferred vertical: its boom angle is
meaningless and it is judged by the body rate (the flight data of Quetzal-1 are body rates). The
``metric`` setting picks the headline of the summary and plots: ``"off_vertical"`` or ``"rate"``;
by default ``"rate"`` when the preset's residual moment exceeds :data:`MAGNET_THRESHOLD_A_M2`,
else ``"off_vertical"``. Both are always computed.

**Files** (``run_sweep(spec, out)`` / ``hystjax sweep --out DIR``): ``manifest.json`` (format,
version, seed, preset data, n, orbits, chunk size, distributions, settings, chunks done),
``chunk-NNNNNN.npz`` (one per chunk, written atomically when it completes), and at the end
``results.npz`` (all members), ``members.csv`` (scalar results under ``# key: value`` lines of
:func:`provenance`: version, preset, seed, the reference-curve table's provenance),
``summary.json`` (statistics and the same provenance) and the plots ``settling.png``,
``envelopes.png``, ``outcomes.png`` (:func:`sweep_figures`). ``resume=True`` reuses every
chunk file present and runs the rest; it refuses (ValueError, one line) when the manifest was
written for other settings. An interruption loses at most the chunk in flight.

**Several hosts.** Start one process per host with the same command and the same output folder
on a shared file system; each calls :func:`jax.distributed.initialize` before anything else.
``hystjax sweep --distributed`` does that with no arguments (jax finds SLURM, Open MPI and Cloud
TPU set-ups itself); elsewhere give the coordinator (process 0's host and a free port), the number
of processes and each one's id::

    host0$ hystjax sweep --preset nwl --n 100000 --orbits 30 --out /shared/sweep \\
               --coordinator host0:1234 --num-processes 2 --process-id 0
    host1$ hystjax sweep --preset nwl --n 100000 --orbits 30 --out /shared/sweep \\
               --coordinator host0:1234 --num-processes 2 --process-id 1

From Python, call ``jax.distributed.initialize(...)`` first and then :func:`run_sweep` in every
process. ``jax.devices()`` then lists every host's devices and each chunk is sharded over all of
them: every process computes the (cheap) draws of the whole chunk and places its own shards
(``jax.make_array_from_callback``), the results are gathered to every process
(``process_allgather``), and only process 0 writes files and shows the progress bar. Make the
chunk a multiple of the total device count (larger on GPUs: thousands of members).

Units: s, deg, deg/s, A m^2, days, as the names say; the simulator's own units are SI.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import os
import re
import sys
import tempfile
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from . import attitude, integrate, presets, simulator
from . import orbit as orbit_mod
from ._files import write_text_atomic
from .fieldio import comment_lines
from .hysteresis import DEFAULT_CAPACITY
from .simulator import SimConfig, SimParams, SimState

FORMAT_TAG = "hystjax-sweep/1"

#: Members drawn together in one compiled shape; a member's draws never depend on the chunking.
DRAW_BLOCK = 256

#: Default off-vertical threshold of the settling test and of ``inverted``, deg. Above the nwl
#: preset's floor: its orbit's eccentricity (0.06) forces a pitch libration of about 10 deg that
#: the rods cannot remove (a release at rest 5 deg off the vertical swings to 10.7 deg).
DEFAULT_ANGLE_THRESHOLD_DEG = 15.0

#: A residual moment above this (A m^2) makes the default metric the body rate.
MAGNET_THRESHOLD_A_M2 = presets.MAGNET_THRESHOLD_A_M2

_DEG = math.pi / 180.0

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
}

_POSITIVE = ("inertia_xx_scale", "inertia_yy_scale", "inertia_zz_scale")
_NON_NEGATIVE = ("rod_moment_scale",)
_KINDS = {"const": 1, "uniform": 2, "normal": 2, "lognormal": 2, "loguniform": 2}
_GRAMMAR = (
    "a number, const(x), uniform(a,b), normal(mu,sigma), lognormal(mu,sigma) or loguniform(a,b)"
)
_ATTITUDE_GRAMMAR = "so3, vertical(SPREAD_DEG) or rpy"


# ------------------------------------------------------------------------------------------------
# Distributions


@dataclasses.dataclass(frozen=True)
class Dist:
    """A scalar distribution of the ``--vary`` grammar (see the module docstring).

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


# ------------------------------------------------------------------------------------------------
# Settling logic


class SettleCarry(NamedTuple):
    """Streaming state of the settling test.

    Attributes:
        run_start: time of the first sample of the present run of samples below the threshold
            (inf while the latest sample is not below), in the unit of the times (s here).
        settle: the settling time found (inf until found).
    """

    run_start: jax.Array
    settle: jax.Array


def settle_init(dtype=jnp.float64) -> SettleCarry:
    inf = jnp.asarray(jnp.inf, dtype)
    return SettleCarry(inf, inf)


def settle_update(carry: SettleCarry, t, value, threshold, window) -> SettleCarry:
    """Feed one sample ``value`` at time ``t``: the settling time is the first sample time from
    which every sample is below ``threshold`` (strictly; NaN counts as above) up to at least
    ``window`` later (one orbit period, s). Pure, branch-free."""
    below = value < threshold
    run_start = jnp.where(below, jnp.minimum(carry.run_start, t), jnp.inf)
    found = below & (t - run_start >= window) & jnp.isinf(carry.settle)
    return SettleCarry(run_start, jnp.where(found, run_start, carry.settle))


def settling_time(times, values, threshold, window):
    """The settling time of a sampled series (times increasing, s; values in the threshold's
    unit): the first sample time from which the series stays below ``threshold`` for ``window``;
    inf if it never does within the series. The same test a sweep applies on the fly."""
    times = jnp.asarray(times, float)
    values = jnp.asarray(values, float)

    def body(c, tv):
        return settle_update(c, tv[0], tv[1], threshold, window), None

    carry, _ = jax.lax.scan(body, settle_init(times.dtype), jnp.stack([times, values], -1))
    return carry.settle


# ------------------------------------------------------------------------------------------------
# Sweep specification


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """What to sweep. Hashable settings only; the numbers that vary are drawn from ``seed``.

    Attributes:
        preset: a preset name (:data:`hystjax.presets.PRESETS`) or a preset dict.
        n: number of members.
        orbits: length of every member's run, orbits (Keplerian periods), at least 1; a
            fraction runs a partial last orbit (rounded to a whole block) that the settling tests
            see and the per-orbit envelopes do not. An integral value is stored as an int.
        seed: the sweep's seed (0 <= seed < 2**32).
        vary: ``{field: DIST}`` (text or parsed), see the module docstring; or "FIELD=DIST" items.
        chunk: members per chunk (one file each; the batch run at once across the devices).
        dt_s: requested integration step, s (default the preset's); rounded down so an orbit is a
            whole number of blocks.
        steps_per_save: steps per block, i.e. between samples of the angle and rate (default the
            preset's).
        capacity: reversal-stack capacity per rod.
        angle_threshold_deg: off-vertical threshold of the settling test and of ``inverted``, deg.
        rate_threshold_deg_s: body-rate threshold of the rate settling test, deg/s.
        metric: "off_vertical" or "rate" (the summary's headline); None: from the preset.
    """

    preset: str | dict = "nwl"
    n: int = 100
    orbits: int | float = 10
    seed: int = 0
    vary: dict | tuple = ()
    chunk: int = 64
    dt_s: float | None = None
    steps_per_save: int | None = None
    capacity: int = DEFAULT_CAPACITY
    angle_threshold_deg: float = DEFAULT_ANGLE_THRESHOLD_DEG
    rate_threshold_deg_s: float = 1.0
    metric: str | None = None

    def __post_init__(self):
        preset = (
            presets.get(self.preset) if isinstance(self.preset, str) else copy.deepcopy(self.preset)
        )
        object.__setattr__(self, "preset", preset)
        object.__setattr__(self, "vary", parse_vary(self.vary or {}))
        _check_int("n", self.n, 1, 2**31 - 1)
        object.__setattr__(self, "orbits", _check_orbits(self.orbits))
        _check_int("seed", self.seed, 0, 2**32 - 1)
        _check_int("chunk", self.chunk, 1, 2**31 - 1)
        _check_int("capacity", self.capacity, 4, 2**20)
        if self.steps_per_save is not None:
            _check_int("steps_per_save", self.steps_per_save, 1, 10**7)
        for name in ("dt_s", "angle_threshold_deg", "rate_threshold_deg_s"):
            value = getattr(self, name)
            if value is None and name == "dt_s":
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be a positive number, got {value!r}")
        if self.angle_threshold_deg >= 90:
            raise ValueError(
                f"angle_threshold_deg: must be below 90 deg, got {self.angle_threshold_deg!r}"
            )
        metric = self.metric or default_metric(preset)
        if metric not in ("off_vertical", "rate"):
            raise ValueError(f"metric: expected 'off_vertical' or 'rate', got {self.metric!r}")
        object.__setattr__(self, "metric", metric)

    @property
    def preset_name(self) -> str:
        return str(self.preset.get("name", "custom"))

    def manifest_key(self) -> dict:
        """The settings that determine the numbers (compared on resume), as plain data."""
        setup = prepare(self)
        return {
            "format": FORMAT_TAG,
            "version": _version(),
            "preset": self.preset_name,
            "preset_data": self.preset,
            "curves_sha256": _curves_digest(setup.base.params.spacecraft.curves),
            "seed": self.seed,
            "n": self.n,
            "orbits": self.orbits,
            "chunk": self.chunk,
            "vary": {k: str(v) for k, v in sorted(self.vary.items())},
            "dt_s": setup.config.dt,
            "steps_per_save": setup.config.steps_per_save,
            "blocks_per_orbit": setup.blocks_per_orbit,
            "capacity": self.capacity,
            "field": setup.config.field,
            "rod_update": setup.config.rod_update,
            "angle_threshold_deg": float(self.angle_threshold_deg),
            "rate_threshold_deg_s": float(self.rate_threshold_deg_s),
            "metric": self.metric,
        }


def provenance(spec: SweepSpec) -> dict:
    """Where a sweep's numbers come from: the hystjax version, the preset's name, the seed and the
    preset's reference-curve table (the embedded file's name, its provenance text, the table's
    digest). Written into ``manifest.json``, ``summary.json`` and ``members.csv``."""
    name = str(spec.preset["spacecraft"]["curves"])
    curves_file = presets.embedded_curves_file(name)
    return {
        "hystjax_version": _version(),
        "preset": spec.preset_name,
        "seed": spec.seed,
        "curves": name,
        "curves_sha256": _curves_digest(curves_file.curves),
        "curves_provenance": curves_file.provenance,
    }


def _curves_digest(curves) -> str:
    """A digest of the rods' reference-curve table (its file can change under a preset's name)."""
    h = hashlib.sha256()
    for a in (curves.coefficients, curves.h_tip, curves.b_tip):
        h.update(np.ascontiguousarray(np.asarray(a, np.float64)).tobytes())
    return h.hexdigest()[:16]


def _check_orbits(value) -> int | float:
    """A run length in orbits: a real number in [1, 1e7], an int when integral (so a manifest's
    key and digest are the same whether 3 or 3.0 was given)."""
    text = repr(value)
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        value = float(value)
        text = repr(int(value)) if value.is_integer() else repr(value)
        if not math.isfinite(value):
            raise ValueError(f"orbits {text}: must be a finite number of orbits")
        if value <= 0:
            raise ValueError(f"orbits {text}: must be positive, at least one whole orbit")
        if value < 1:
            raise ValueError(
                f"orbits {text}: less than one whole orbit; the per-orbit envelopes need at least 1"
            )
        if value <= 10**7:
            return int(value) if value.is_integer() else value
    raise ValueError(f"orbits {text}: must be a number of orbits in [1, 10000000]")


def _check_int(name, value, lo, hi):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise ValueError(f"{name}: must be an integer in [{lo}, {hi}], got {value!r}")


def _version() -> str:
    from . import __version__

    return __version__


#: "rate" for a magnet-stabilised preset, else "off_vertical" (:func:`hystjax.presets.metric`).
default_metric = presets.metric


@dataclasses.dataclass(frozen=True)
class _Static:
    """Hashable settings of the compiled member program: ``orbits`` whole orbits of
    ``blocks_per_orbit`` blocks, then ``tail_blocks`` (< ``blocks_per_orbit``) more.
    ``shared_orbit``: the members' orbit (epoch included) is the base's, so every member's
    environment is the same function of time and is computed once per block for all of them."""

    config: SimConfig
    orbits: int
    blocks_per_orbit: int
    tail_blocks: int = 0
    shared_orbit: bool = False


@dataclasses.dataclass(frozen=True)
class Base:
    """The arrays shared by all members (replicated on every device).

    Attributes:
        params: the preset's :class:`~hystjax.simulator.SimParams`.
        period_s: orbit period, s (the settling window).
        angle_threshold_deg: deg. rate_threshold_deg_s: deg/s.
    """

    params: SimParams
    period_s: jax.Array
    angle_threshold_deg: jax.Array
    rate_threshold_deg_s: jax.Array


jax.tree_util.register_dataclass(
    Base,
    data_fields=["params", "period_s", "angle_threshold_deg", "rate_threshold_deg_s"],
    meta_fields=[],
)


class Setup(NamedTuple):
    """A prepared sweep: base arrays, static settings, the preset's initial values (SI)."""

    base: Base
    static: _Static
    initial: dict

    @property
    def config(self) -> SimConfig:
        return self.static.config

    @property
    def blocks_per_orbit(self) -> int:
        return self.static.blocks_per_orbit


def prepare(spec: SweepSpec) -> Setup:
    """Build the base parameters and the static settings of a sweep (host side). The run is
    ``spec.orbits`` orbits rounded to the nearest whole block: its whole orbits and the blocks of
    the partial one."""
    preset = copy.deepcopy(spec.preset)
    params, config, initial, _ = presets.build(preset)
    period = float(params.orbit.period)
    dt = float(spec.dt_s if spec.dt_s is not None else config.dt)
    k = int(spec.steps_per_save if spec.steps_per_save is not None else config.steps_per_save)
    blocks = max(1, math.ceil(period / (dt * k)))
    config = SimConfig(
        dt=period / (blocks * k),
        steps_per_save=k,
        field=config.field,
        rod_update=config.rod_update,
        capacity=spec.capacity,
        rod_branching=False,  # the members are vmapped: one path for all (SimConfig)
    )
    f = lambda x: jnp.asarray(np.float64(x))
    base = Base(params, f(period), f(spec.angle_threshold_deg), f(spec.rate_threshold_deg_s))
    total = max(blocks, math.floor(spec.orbits * blocks + 0.5))
    shared = "epoch_offset_days" not in spec.vary
    return Setup(base, _Static(config, total // blocks, blocks, total % blocks, shared), initial)


# ------------------------------------------------------------------------------------------------
# Draws


@dataclasses.dataclass(frozen=True)
class Draws:
    """What one member (or, with a leading axis, many) starts from.

    Attributes:
        member: int64 member index.
        q_bo: (4,) initial attitude, unit quaternion taking orbital components to body
            components (scalar first), at t = 0.
        rates_deg_s: (3,) body rates relative to the orbital frame, body axes, deg/s.
        inertia_scale: (3,) factors on I_xx, I_yy, I_zz (I' = D I D, D = diag(sqrt(scale))).
        rod_moment_scale: factor on every rod's moment per gauss.
        residual_moment_A_m2: (3,) fixed moment, body axes, A m^2.
        epoch_offset_days: added to the orbit's epoch, days.
    """

    member: jax.Array
    q_bo: jax.Array
    rates_deg_s: jax.Array
    inertia_scale: jax.Array
    rod_moment_scale: jax.Array
    residual_moment_A_m2: jax.Array
    epoch_offset_days: jax.Array


jax.tree_util.register_dataclass(
    Draws, data_fields=[f.name for f in dataclasses.fields(Draws)], meta_fields=[]
)


def _draw_one(spec_vary, defaults, seed_key, member):
    """The draws of one member (traceable in ``member``)."""
    key = jax.random.fold_in(seed_key, member)
    sub = {name: jax.random.fold_in(key, fid) for name, fid in FIELDS.items()}

    def scalar(name, default):
        d = spec_vary.get(name)
        return jnp.asarray(default, float) if d is None else d.sample(sub[name]).astype(float)

    att = spec_vary.get("attitude", AttitudeDist("so3"))
    if att.kind == "so3":
        q = sample_so3(sub["attitude"])
    elif att.kind == "vertical":
        q = sample_vertical(sub["attitude"], att.spread_deg)
    else:
        rpy = [scalar(f"{a}_deg", defaults[a]) * _DEG for a in ("roll", "pitch", "yaw")]
        q = attitude.quat_from_dcm(attitude.rpy_dcm(*rpy))
    rates = jnp.asarray(defaults["rates_deg_s"], float)
    if "rates_deg_s" in spec_vary:
        rates = spec_vary["rates_deg_s"].sample(sub["rates_deg_s"], (3,)).astype(float)
    rates = jnp.stack(
        [
            scalar(f"rate_{a}_deg_s", rates[i]) if f"rate_{a}_deg_s" in spec_vary else rates[i]
            for i, a in enumerate("xyz")
        ]
    )
    inertia = jnp.stack([scalar(f"inertia_{a}{a}_scale", 1.0) for a in "xyz"])
    residual = jnp.stack(
        [scalar(f"residual_moment_{a}_A_m2", defaults["residual"][i]) for i, a in enumerate("xyz")]
    )
    return Draws(
        member=member,
        q_bo=q,
        rates_deg_s=rates,
        inertia_scale=inertia,
        rod_moment_scale=scalar("rod_moment_scale", 1.0),
        residual_moment_A_m2=residual,
        epoch_offset_days=scalar("epoch_offset_days", 0.0),
    )


_draw_block_cache: dict = {}
_block_memo: dict = {}


def _draw_block_fn(vary_items, defaults_items):
    key = (vary_items, defaults_items)
    fn = _draw_block_cache.get(key)
    if fn is None:
        vary, defaults = dict(vary_items), {k: v for k, v in defaults_items}

        def block(seed, start):
            seed_key = jax.random.key(seed)
            members = start + jnp.arange(DRAW_BLOCK, dtype=jnp.uint32)
            return jax.vmap(lambda m: _draw_one(vary, defaults, seed_key, m))(members)

        fn = _draw_block_cache[key] = jax.jit(block)
    return fn


def _defaults(spec: SweepSpec):
    ini, sc = spec.preset["initial"], spec.preset["spacecraft"]
    return (
        ("roll", float(ini["roll_deg"])),
        ("pitch", float(ini["pitch_deg"])),
        ("yaw", float(ini["yaw_deg"])),
        ("rates_deg_s", tuple(float(x) for x in ini["rates_orbital_deg_s"])),
        ("residual", tuple(float(x) for x in sc["residual_moment_A_m2"])),
    )


def draw(spec: SweepSpec, members) -> Draws:
    """The draws of the given member indices (numpy arrays with a leading member axis),
    bit-identical however the indices are grouped (computed in aligned blocks of
    :data:`DRAW_BLOCK`)."""
    members = np.asarray(members, np.int64).reshape(-1)
    if members.size and (members.min() < 0 or members.max() >= 2**32 - DRAW_BLOCK):
        raise ValueError(
            f"member indices must be in [0, 2**32 - {DRAW_BLOCK}), "
            f"got {members.min()}..{members.max()}"
        )
    if not members.size:
        raise ValueError("draw: no member indices")
    fn = _draw_block_fn(tuple(sorted(spec.vary.items())), _defaults(spec))
    ids = np.unique(members // DRAW_BLOCK)
    blocks = []
    for b in ids:
        memo = (fn, spec.seed, int(b))
        if memo not in _block_memo:
            if len(_block_memo) >= 8:
                _block_memo.pop(next(iter(_block_memo)))
            out = fn(np.uint32(spec.seed), np.uint32(b * DRAW_BLOCK))
            _block_memo[memo] = jax.tree_util.tree_map(np.asarray, out)
        blocks.append(_block_memo[memo])
    pos = np.searchsorted(ids, members // DRAW_BLOCK) * DRAW_BLOCK + members % DRAW_BLOCK
    stacked = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs)[pos], *blocks)
    return dataclasses.replace(stacked, member=members)


# ------------------------------------------------------------------------------------------------
# One member, reduced on the fly


def member_params(base: SimParams, d: Draws, *, shared_orbit: bool = False) -> SimParams:
    """The member's parameters: the base with its inertia, rod, residual and epoch draws (the
    base's orbit itself with ``shared_orbit``, when the epoch is not drawn)."""
    sc = base.spacecraft
    root = jnp.sqrt(d.inertia_scale)
    spacecraft = dataclasses.replace(
        sc,
        inertia=sc.inertia * root[:, None] * root[None, :],
        rod_moment_per_gauss=sc.rod_moment_per_gauss * d.rod_moment_scale,
        residual_moment=d.residual_moment_A_m2,
    )
    orbit = base.orbit
    if not shared_orbit:
        orbit = dataclasses.replace(orbit, epoch=orbit.epoch + d.epoch_offset_days)
    return SimParams(spacecraft=spacecraft, orbit=orbit)


def member_initial_state(params: SimParams, config: SimConfig, d: Draws) -> SimState:
    """The member's state at t = 0 (:func:`hystjax.simulator.initial_state` from its draws)."""
    roll, pitch, yaw = attitude.rpy_from_dcm(attitude.dcm(d.q_bo))
    return simulator.initial_state(
        params, config, roll=roll, pitch=pitch, yaw=yaw, rates_orbital=d.rates_deg_s * _DEG
    )


def off_vertical_deg(params: SimParams, state: SimState):
    """Angle between the boom (+X) and the local vertical (zenith), deg, in [0, 180]."""
    r, _ = orbit_mod.state_eci(params.orbit, state.t)
    boom = attitude.dcm(state.q)[0]  # body X in ECI components
    cross = jnp.cross(boom, r)
    sq = jnp.sum(cross**2)
    ok = sq > 0
    sin = jnp.where(ok, jnp.sqrt(jnp.where(ok, sq, 1.0)), 0.0)  # double where: finite gradients
    return jnp.rad2deg(jnp.arctan2(sin, jnp.dot(boom, r)))


def _rate_deg_s(state: SimState):
    w = jnp.rad2deg(state.omega)
    sq = jnp.sum(w**2)
    ok = sq > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, sq, 1.0)), 0.0), jnp.abs(w)


class _MemberReducer:
    """What a sweep member keeps of its samples (:func:`hystjax.integrate.run`): per orbit the
    largest and smallest off-vertical angle and the largest rates (reset at each orbit's end),
    and over the run the deepest stack and the two settling accumulators (thresholds in deg and
    deg/s, window the orbit period in s)."""

    def __init__(self, threshold_deg, rate_threshold_deg_s, period_s, dtype):
        self._thr_a, self._thr_r, self._period = threshold_deg, rate_threshold_deg_s, period_s
        ninf, pinf = jnp.asarray(-jnp.inf, dtype), jnp.asarray(jnp.inf, dtype)
        self._fresh = {"max_ang": ninf, "min_ang": pinf, "max_rate": ninf,
                       "max_axes": jnp.full(3, ninf)}
        self._dtype = dtype

    def start(self, first):
        """The accumulator with the sample at the initial state folded in."""
        acc = dict(self._fresh, depth=first["depth"], settle_a=settle_init(self._dtype),
                   settle_r=settle_init(self._dtype))
        return self.update(acc, first)

    def init(self, shapes):
        raise TypeError("a sweep member's accumulator starts from its initial sample (start)")

    def update(self, acc, x):
        return {
            "max_ang": jnp.maximum(acc["max_ang"], x["ang"]),
            "min_ang": jnp.minimum(acc["min_ang"], x["ang"]),
            "max_rate": jnp.maximum(acc["max_rate"], x["rate"]),
            "max_axes": jnp.maximum(acc["max_axes"], x["axes"]),
            "depth": jnp.maximum(acc["depth"], x["depth"]),
            "settle_a": settle_update(acc["settle_a"], x["t"], x["ang"], self._thr_a, self._period),
            "settle_r": settle_update(acc["settle_r"], x["t"], x["rate"], self._thr_r, self._period),
        }

    def emit(self, acc):
        out = (acc["max_ang"], acc["min_ang"], acc["max_rate"], acc["max_axes"])
        return dict(acc, **self._fresh), out


def simulate_member(base: Base, static: _Static, d: Draws) -> dict:
    """Run one member for ``static.orbits`` whole orbits and ``static.tail_blocks`` more blocks
    and reduce its samples to :data:`MEMBER_FIELDS` (pure; vmap it over ``d``). The tail's
    samples feed the settling tests, the stack depth and the health counters; the per-orbit
    envelopes and the ``final_*`` results cover the whole orbits only."""
    config = static.config
    params = member_params(base.params, d, shared_orbit=static.shared_orbit)
    state = member_initial_state(params, config, d)
    period, thr_a, thr_r = base.period_s, base.angle_threshold_deg, base.rate_threshold_deg_s

    dtype = state.t.dtype
    reducer = _MemberReducer(thr_a, thr_r, period, dtype)

    def sample(params, config, s):
        rate, axes = _rate_deg_s(s)
        return {"ang": off_vertical_deg(params, s), "rate": rate, "axes": axes,
                "depth": s.rods.depth, "t": s.t}

    first = sample(params, config, state)
    acc0 = reducer.start(first)  # the initial sample belongs to the first orbit
    start = jnp.zeros((), dtype) if static.shared_orbit else None  # one clock for all members
    orbits = integrate.Plan(static.orbits, static.blocks_per_orbit, "block")
    whole, (env_max, env_min, env_rate, env_axes), acc = integrate.run(
        params, config, state, orbits, sample, reducer, acc=acc0, start_time=start)
    final = whole
    if static.tail_blocks:  # the blocks after the last whole orbit: settling and depth only
        tail = integrate.Plan(1, static.tail_blocks, "block")
        final, _, acc = integrate.run(
            params, config, whole, tail, sample, reducer, acc=acc,
            first_block=static.orbits * static.blocks_per_orbit, start_time=start)
    finite = jnp.all(
        jnp.stack(
            [
                jnp.all(jnp.isfinite(x))
                for x in (final.q, final.omega, final.rods.b, final.rods.stack_h)
            ]
        )
    )
    settle_a, settle_r = acc["settle_a"].settle, acc["settle_r"].settle
    inverted = env_min[-1] >= 180.0 - thr_a
    return {
        "settling_time_s": settle_a,
        "settling_time_orbits": settle_a / period,
        "rate_settling_time_s": settle_r,
        "rate_settling_time_orbits": settle_r / period,
        "final_amplitude_deg": env_max[-1],
        "final_min_off_vertical_deg": env_min[-1],
        "final_amplitude_about_captured_deg": jnp.where(inverted, 180.0 - env_min[-1], env_max[-1]),
        "inverted": inverted,
        "final_rate_deg_s": env_rate[-1],
        "envelope_max_off_vertical_deg": env_max,
        "envelope_min_off_vertical_deg": env_min,
        "envelope_max_rate_deg_s": env_rate,
        "envelope_max_axis_rate_deg_s": env_axes,
        "initial_off_vertical_deg": first["ang"],
        "initial_rate_deg_s": first["rate"],
        "overflow_count": final.rods.overflow_count,
        "beyond_tip_count": final.rods.beyond_tip_count,
        "max_stack_depth": acc["depth"],
        "nonfinite": ~finite,
    }


#: Name -> (unit, description) of every per-member result (also the draws, from :class:`Draws`).
MEMBER_FIELDS = {
    "member": ("1", "member index"),
    "settling_time_s": (
        "s",
        (
            "first time the off-vertical angle stays below the threshold for a "
            "whole orbit; inf if never within the run (a partial last orbit included)"
        ),
    ),
    "settling_time_orbits": ("orbits", "the same in orbit periods"),
    "rate_settling_time_s": (
        "s",
        (
            "first time |omega| stays below the rate threshold for a whole orbit; inf if never "
            "within the run (a partial last orbit included)"
        ),
    ),
    "rate_settling_time_orbits": ("orbits", "the same in orbit periods"),
    "final_amplitude_deg": ("deg", "max off-vertical angle over the last whole orbit"),
    "final_min_off_vertical_deg": ("deg", "min off-vertical angle over the last whole orbit"),
    "final_amplitude_about_captured_deg": (
        "deg",
        "max distance from the captured vertical (upright or inverted) over the last whole orbit",
    ),
    "inverted": (
        "bool",
        "boom captured upside-down: off-vertical >= 180 - threshold over the last whole orbit",
    ),
    "final_rate_deg_s": ("deg/s", "max |omega| (inertial body rate) over the last whole orbit"),
    "envelope_max_off_vertical_deg": (
        "deg",
        "(whole orbits,) max off-vertical angle in each whole orbit (a partial one has none)",
    ),
    "envelope_min_off_vertical_deg": (
        "deg",
        "(whole orbits,) min off-vertical angle in each whole orbit",
    ),
    "envelope_max_rate_deg_s": ("deg/s", "(whole orbits,) max |omega| in each whole orbit"),
    "envelope_max_axis_rate_deg_s": (
        "deg/s",
        "(whole orbits, 3) max |omega_x|, |omega_y|, |omega_z| in each whole orbit",
    ),
    "initial_off_vertical_deg": ("deg", "off-vertical angle at release"),
    "initial_rate_deg_s": ("deg/s", "|omega| (inertial) at release"),
    "overflow_count": ("1", "(rods,) reversal-stack overflows of each rod"),
    "beyond_tip_count": ("1", "(rods,) accepted steps at or beyond the major-loop tip, each rod"),
    "max_stack_depth": ("1", "(rods,) deepest reversal stack of each rod, at the block ends"),
    "nonfinite": ("bool", "the state became NaN or inf"),
    "q_bo": ("1", "(4,) initial attitude quaternion, orbital -> body, scalar first"),
    "rates_deg_s": ("deg/s", "(3,) initial body rates relative to the orbital frame"),
    "inertia_scale": ("1", "(3,) factors on I_xx, I_yy, I_zz"),
    "rod_moment_scale": ("1", "factor on the rods' moment per gauss"),
    "residual_moment_A_m2": ("A m^2", "(3,) fixed moment, body axes"),
    "epoch_offset_days": ("days", "offset of the orbit's epoch"),
}


# ------------------------------------------------------------------------------------------------
# Chunks across devices


def device_mesh(devices=None) -> Mesh:
    """A one-axis mesh ``("members",)`` over ``devices`` (default every device of every process)."""
    devices = jax.devices() if devices is None else list(devices)
    return Mesh(np.asarray(devices), ("members",))


_runner_cache: dict = {}


def _runner(static: _Static, mesh: Mesh):
    key = (static, mesh)
    fn = _runner_cache.get(key)
    if fn is None:
        batch = NamedSharding(mesh, PartitionSpec("members"))
        replicated = NamedSharding(mesh, PartitionSpec())
        fn = jax.jit(
            jax.vmap(lambda b, d: simulate_member(b, static, d), in_axes=(None, 0)),
            in_shardings=(replicated, batch),
            out_shardings=batch,
        )
        _runner_cache[key] = fn
    return fn


def _global(x, sharding):
    x = np.asarray(x)
    return jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])


def _gather(x) -> np.ndarray:
    if jax.process_count() == 1:
        return np.asarray(x)
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.process_allgather(x, tiled=True))


def padded_size(count: int, num_devices: int) -> int:
    """A chunk of ``count`` members padded to a multiple of the device count."""
    return -(-count // num_devices) * num_devices


def run_members(
    setup: Setup, draws: Draws, *, batch: int | None = None, mesh: Mesh | None = None
) -> dict:
    """Simulate the members of ``draws`` (a leading member axis) in one batch sharded over
    ``mesh`` (default every device). ``batch`` pads the batch to that many members before padding
    to the device count (so batches of different sizes share one compiled program). Returns
    numpy arrays: the results of :func:`simulate_member` and the draws, per member."""
    mesh = device_mesh() if mesh is None else mesh
    count = int(np.asarray(draws.member).shape[0])
    size = padded_size(max(count, batch or 0), mesh.devices.size)
    pad = lambda x: np.concatenate([x, np.repeat(x[-1:], size - count, 0)]) if size > count else x
    batch_s = NamedSharding(mesh, PartitionSpec("members"))
    replicated = NamedSharding(mesh, PartitionSpec())
    d = jax.tree_util.tree_map(lambda x: _global(pad(np.asarray(x)), batch_s), draws)
    b = jax.tree_util.tree_map(lambda x: _global(x, replicated), setup.base)
    out = _runner(setup.static, mesh)(b, d)
    result = {"member": np.asarray(draws.member)}
    result.update({k: _gather(v)[:count] for k, v in out.items()})
    for f in dataclasses.fields(Draws):
        result[f.name] = np.asarray(getattr(draws, f.name))
    return result


# ------------------------------------------------------------------------------------------------
# The driver: chunks, files, resume


@dataclasses.dataclass
class SweepResult:
    """A finished sweep: per-member arrays (:data:`MEMBER_FIELDS`), the summary, the manifest."""

    members: dict
    summary: dict
    manifest: dict
    out: Path | None = None


def chunk_ranges(n: int, chunk: int) -> list[tuple[int, int]]:
    """Member index ranges [start, stop) of the chunks."""
    return [(s, min(s + chunk, n)) for s in range(0, n, chunk)]


def _chunk_name(i: int) -> str:
    return f"chunk-{i:06d}.npz"


def _key_digest(key: dict) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def _write_npz_atomic(path: Path, arrays: dict) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _read_chunk(path: Path, digest: str, start: int, stop: int) -> dict | None:
    try:
        with np.load(path) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError):
        return None
    if str(data.pop("_digest", "")) != digest:
        return None
    if not np.array_equal(data.get("member"), np.arange(start, stop)):
        return None
    return data


def _barrier(name: str) -> None:
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def load_manifest(out: str | os.PathLike) -> dict | None:
    """The ``manifest.json`` of a sweep folder as a dict, None if there is none; ValueError if it
    is not JSON."""
    path = Path(out) / "manifest.json"
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a sweep manifest ({exc})") from None


def _check_resume(out: Path, old: dict, key: dict) -> None:
    if old.get("format") != FORMAT_TAG:
        raise ValueError(f"resume=True: {out}/manifest.json is not a {FORMAT_TAG} manifest")
    for name, value in key.items():
        if old.get(name) != value:
            if isinstance(value, dict) or isinstance(old.get(name), dict):
                detail = "differs"
            else:
                detail = f"is {old.get(name)!r}, requested {value!r}"
            raise ValueError(
                f"resume=True: {out}/manifest.json was written for other settings: {name} "
                f"{detail}; repeat the original settings or choose another out folder"
            )


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike | None = None,
    *,
    resume: bool = False,
    progress: bool = True,
    mesh: Mesh | None = None,
    on_chunk: Callable[[int, dict], None] | None = None,
    plots: bool = True,
) -> SweepResult:
    """Run (or, with ``resume``, continue) a sweep.

    With ``out``: writes the manifest first, then one chunk file as each chunk completes, and at
    the end ``results.npz``, ``members.csv``, ``summary.json`` and (``plots``) the PNG plots. An
    existing manifest in ``out`` is an error unless ``resume``; with ``resume`` the manifest must
    exist and match ``spec``, every chunk file of it is reused and only the missing chunks run (a
    finished sweep runs none: it is read back and its final files written again).
    Without ``out``: everything stays in memory. ``on_chunk(i, results)`` is called after chunk
    ``i`` is written (a hook for progress or tests). Returns the :class:`SweepResult`.
    """
    setup = prepare(spec)
    mesh = device_mesh() if mesh is None else mesh
    key = spec.manifest_key()
    digest = _key_digest(key)
    ranges = chunk_ranges(spec.n, spec.chunk)
    writer = jax.process_index() == 0
    done: dict[int, dict] = {}
    manifest = dict(
        key,
        digest=digest,
        num_chunks=len(ranges),
        chunks_done=[],
        complete=False,
        devices={
            "count": mesh.devices.size,
            "platform": jax.devices()[0].platform,
            "processes": jax.process_count(),
        },
        member_fields={k: {"unit": u, "description": s} for k, (u, s) in MEMBER_FIELDS.items()},
        provenance=provenance(spec),
    )
    if out is not None:
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise ValueError(f"out={out}: exists and is not a folder")
        old = load_manifest(out)
        if old is not None and not resume:
            raise ValueError(
                f"out={out}: holds a sweep already (manifest.json); pass resume=True to "
                "continue it (a finished sweep is read back) or choose another out folder"
            )
        if resume and old is None:
            raise ValueError(f"resume=True: {out}/manifest.json not found; nothing to resume")
        if old is not None:
            _check_resume(out, old, key)
            for i, (a, b) in enumerate(ranges):
                data = _read_chunk(out / _chunk_name(i), digest, a, b)
                if data is not None:
                    done[i] = data
        _barrier("hystjax-sweep-read")  # every process has read the folder before 0 writes
        if writer:
            out.mkdir(parents=True, exist_ok=True)
            manifest["chunks_done"] = sorted(done)
            write_text_atomic(out / "manifest.json", _dumps(manifest))
    bar = _progress(
        spec.n, progress, initial=sum(b - a for i, (a, b) in enumerate(ranges) if i in done)
    )
    try:
        for i, (a, b) in enumerate(ranges):
            if i in done:
                continue
            draws = draw(spec, np.arange(a, b))
            result = run_members(setup, draws, batch=min(spec.chunk, spec.n), mesh=mesh)
            done[i] = result
            if out is not None and writer:
                _write_npz_atomic(out / _chunk_name(i), dict(result, _digest=np.asarray(digest)))
                manifest["chunks_done"] = sorted(done)
                write_text_atomic(out / "manifest.json", _dumps(manifest))
            bar.update(b - a)
            if on_chunk is not None:
                on_chunk(i, result)
    finally:
        bar.close()
    members = {k: np.concatenate([done[i][k] for i in range(len(ranges))]) for k in done[0]}
    summary = summarize(members, spec)
    manifest["complete"] = True
    if out is not None and writer:
        _write_npz_atomic(out / "results.npz", members)
        write_text_atomic(out / "members.csv", members_csv(members, manifest["provenance"]))
        write_text_atomic(out / "summary.json", _dumps(summary))
        if plots:
            plot_sweep(members, summary, out)
        write_text_atomic(out / "manifest.json", _dumps(manifest))
    return SweepResult(members, summary, manifest, out)


def load_sweep(out: str | os.PathLike) -> SweepResult:
    """Read a sweep folder: the finished results, or the chunks done so far of an unfinished one
    (then the summary covers those members only)."""
    out = Path(out)
    manifest = load_manifest(out)
    if manifest is None:
        raise ValueError(f"{out}: no manifest.json; not a sweep folder")
    if (out / "results.npz").exists() and manifest.get("complete"):
        with np.load(out / "results.npz") as z:
            members = {k: z[k] for k in z.files}
    else:
        digest = str(manifest.get("digest", ""))
        pieces = [
            _read_chunk(out / _chunk_name(i), digest, a, b)
            for i, (a, b) in enumerate(chunk_ranges(manifest["n"], manifest["chunk"]))
        ]
        pieces = [p for p in pieces if p is not None]
        if not pieces:
            raise ValueError(f"{out}: no finished chunks yet")
        members = {k: np.concatenate([p[k] for p in pieces]) for k in pieces[0]}
    summary = summarize(members, None, manifest=manifest)
    return SweepResult(members, summary, manifest, out)


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress(total, enabled, initial=0):
    if not enabled or jax.process_index() != 0:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="member",
        desc="sweep",
        file=sys.stderr,
        leave=False,
        dynamic_ncols=True,
    )


def _dumps(obj) -> str:
    return json.dumps(_json_safe(obj), indent=1) + "\n"


def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (np.ndarray, jax.Array)):
        return _json_safe(np.asarray(x).tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None  # JSON has no inf/NaN: null
    return x


# ------------------------------------------------------------------------------------------------
# Summary, table, plots

PERCENTILES = (5, 25, 50, 75, 95)


def _percentiles(values) -> dict:
    v = np.asarray(values, float)
    if v.size == 0:
        return {f"p{p}": None for p in PERCENTILES}
    # inf (never settled) sorts last: a percentile that falls on it is reported as null
    return {f"p{p}": float(np.percentile(v, p, method="lower")) for p in PERCENTILES}


def summarize(members: dict, spec: SweepSpec | None, *, manifest: dict | None = None) -> dict:
    """Statistics of a sweep: its settings and :func:`provenance` (from ``spec``, else the
    manifest's), fractions settled and inverted, percentiles (method "lower", so an unsettled inf
    member makes the upper ones null in JSON) of the settling times (orbits), final amplitudes and
    rates, health totals."""
    meta = manifest if spec is None else spec.manifest_key()
    origin = provenance(spec) if spec is not None else meta.get("provenance")
    n = int(np.asarray(members["member"]).size)
    st = np.asarray(members["settling_time_orbits"], float)
    rst = np.asarray(members["rate_settling_time_orbits"], float)
    inverted = np.asarray(members["inverted"], bool)
    bad = np.asarray(members["nonfinite"], bool)
    settled = np.isfinite(st)
    upright_settled = settled & ~inverted
    return {
        "preset": meta["preset"],
        "n": n,
        "orbits": meta["orbits"],
        "seed": meta["seed"],
        "metric": meta["metric"],
        "vary": meta["vary"],
        "angle_threshold_deg": meta["angle_threshold_deg"],
        "rate_threshold_deg_s": meta["rate_threshold_deg_s"],
        "provenance": origin,
        "fraction_settled": float(settled.mean()),
        "fraction_inverted": float(inverted.mean()),
        "fraction_upright_settled": float(upright_settled.mean()),
        "fraction_rate_settled": float(np.isfinite(rst).mean()),
        "settling_time_orbits": _percentiles(st),
        "settling_time_orbits_median_of_settled": float(np.median(st[settled]))
        if settled.any()
        else None,
        "rate_settling_time_orbits": _percentiles(rst),
        "final_amplitude_deg": _percentiles(members["final_amplitude_deg"]),
        "final_amplitude_about_captured_deg": _percentiles(
            members["final_amplitude_about_captured_deg"]
        ),
        "final_rate_deg_s": _percentiles(members["final_rate_deg_s"]),
        "health": {
            "members_nonfinite": int(bad.sum()),
            "members_with_overflow": int((np.asarray(members["overflow_count"]).sum(-1) > 0).sum()),
            "members_beyond_tip": int((np.asarray(members["beyond_tip_count"]).sum(-1) > 0).sum()),
            "deepest_stack": int(np.max(members["max_stack_depth"])),
        },
    }


_CSV_COLUMNS = (
    "member",
    "settling_time_orbits",
    "rate_settling_time_orbits",
    "final_amplitude_deg",
    "final_amplitude_about_captured_deg",
    "inverted",
    "final_rate_deg_s",
    "initial_off_vertical_deg",
    "initial_rate_deg_s",
    "rod_moment_scale",
    "epoch_offset_days",
    "nonfinite",
)


def members_csv(members: dict, comments: dict | None = None) -> str:
    """The scalar per-member results as CSV text: ``comments`` as ``# key: value`` lines
    (:func:`hystjax.fieldio.comment_lines`; the sweep writes its :func:`provenance`), then the
    header (name [unit]) and one row per member. Read it with ``comment="#"``."""
    cols = list(_CSV_COLUMNS)
    head = ",".join(f"{c} [{MEMBER_FIELDS[c][0]}]" for c in cols)
    cols_v = [np.asarray(members[c]) for c in cols]
    rows = []
    for k in range(cols_v[0].shape[0]):
        rows.append(",".join(_fmt(v[k]) for v in cols_v))
    return comment_lines(comments or {}) + head + "\n" + "".join(r + "\n" for r in rows)


def _fmt(x) -> str:
    if isinstance(x, (np.bool_, bool)):
        return "1" if x else "0"
    if isinstance(x, (np.integer, int)):
        return str(int(x))
    return repr(float(x))


def _title(summary: dict) -> str:
    """The plots' default title: preset, members, orbits, seed and distributions of a summary."""
    vary = ", ".join(f"{k}={v}" for k, v in sorted(summary["vary"].items())) or "attitude=so3"
    return (
        f"{summary['preset']}: {summary['n']} members, {summary['orbits']} orbits, "
        f"seed {summary['seed']}; {vary}"
    )


def _wrapped(text: str, width_in: float, fontsize: float) -> str:
    """``text`` broken into lines that fit ``width_in`` inches at ``fontsize`` points (a glyph of
    the default sans-serif font is at most about 0.62 em wide on average)."""
    chars = max(20, int(width_in * 72.0 / (0.62 * fontsize)))
    return "\n".join(textwrap.wrap(text, chars)) if text else ""


#: The rate envelope is drawn on a log axis when its 95th percentile exceeds its 5th by more
#: than this factor (a decay over decades); else on a linear axis from 0, where a decline of some
#: percent shows.
RATE_LOG_AXIS_SPAN = 30.0


def nearer_vertical_envelope_deg(members: dict) -> np.ndarray:
    """(members, whole orbits) the largest angle of the boom from the nearer vertical in each whole
    orbit, deg: min(max off-vertical, 180 deg - min off-vertical). It is the libration amplitude of
    a boom captured upright or upside-down alike, and above 90 deg exactly when the boom crossed
    the horizon in that orbit (tumbling)."""
    emax = np.asarray(members["envelope_max_off_vertical_deg"], float)
    emin = np.asarray(members["envelope_min_off_vertical_deg"], float)
    return np.minimum(emax, 180.0 - emin)


def sweep_figures(members: dict, summary: dict, *, title: str | None = None) -> dict:
    """The sweep's plots as matplotlib Figures, by file name.

    * ``settling.png``: histogram and CDF of the headline settling time (orbits), or the
      statement that no member settled.
    * ``envelopes.png``: fan (median, 25-75 % and 5-95 % of the members, percentiles by numpy's
      method "lower" like :func:`summarize`'s) of each whole orbit's envelope, with the settling
      threshold drawn and named. Off-vertical metric: the largest angle from the nearer vertical
      (:func:`nearer_vertical_envelope_deg`, deg, so a boom captured upside-down counts by its
      libration, not as 180 deg), on 0-180 deg with the 90 deg line above which the boom crossed
      the horizon when the 95th percentile exceeds 60 deg, else on the libration's own range.
      Rate metric: the max |omega| (deg/s), on a linear axis from 0 unless it spans more than
      :data:`RATE_LOG_AXIS_SPAN` (then log).
    * ``outcomes.png``: fraction of the members inverted / upright within the threshold, and
      below / above the horizon, in each whole orbit.

    ``title`` defaults to the summary's preset, size, seed and distributions. Titles are wrapped
    to the figure's width, legends lie outside the data, axes of counts have integer ticks.
    """
    from matplotlib.ticker import MaxNLocator, MultipleLocator

    from .plots import new_figure

    title = _title(summary) if title is None else title

    rate = summary["metric"] == "rate"
    thr = summary["rate_threshold_deg_s"] if rate else summary["angle_threshold_deg"]
    st = np.asarray(members["rate_settling_time_orbits" if rate else "settling_time_orbits"], float)
    orbits = float(summary["orbits"])
    n = st.size
    what = f"|omega| < {thr:g} deg/s" if rate else f"off-vertical < {thr:g} deg"
    figures = {}

    fig, (ax_h, ax_c) = new_figure(1, 2, figsize=(11, 4.2))
    fin = st[np.isfinite(st)]
    ax_h.set_xlim(0, orbits)
    if fin.size:
        ax_h.hist(
            fin,
            bins=np.linspace(0, orbits, min(40, max(math.ceil(orbits), 5)) + 1),
            color="tab:blue",
            alpha=0.8,
        )
        ax_h.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax_h.set_ylabel("members")
    else:
        ax_h.set_yticks([])
        ax_h.text(
            0.5,
            0.5,
            f"no member settled within {orbits:g} orbits\n(threshold: {what} for a whole orbit)",
            transform=ax_h.transAxes,
            ha="center",
            va="center",
            fontsize=11,
        )
    ax_h.set_xlabel("settling time [orbits]")
    ax_h.set_title(
        _wrapped(f"settling ({what} for an orbit): {fin.size}/{n} settled", 5.0, 10), fontsize=10
    )
    srt = np.sort(fin)
    ax_c.step(
        np.concatenate([[0], srt, [orbits]]),
        np.concatenate([[0], np.arange(1, srt.size + 1), [srt.size]]) / n,
        where="post",
    )
    ax_c.set_xlim(0, orbits)
    ax_c.set_ylim(0, 1)
    ax_c.set_xlabel("time [orbits]")
    ax_c.set_ylabel("fraction settled")
    ax_c.set_title("CDF (unsettled members never reach it)", fontsize=10)
    for ax in (ax_h, ax_c):
        ax.grid(alpha=0.3)
    fig.suptitle(_wrapped(title, 10.5, 9), fontsize=9)
    figures["settling.png"] = fig

    if rate:
        env = np.asarray(members["envelope_max_rate_deg_s"], float)
    else:
        env = nearer_vertical_envelope_deg(members)
    whole = env.shape[-1]
    k = np.arange(1, whole + 1)
    fig, ax = new_figure(figsize=(10, 4.8))
    # method "lower", as the summary's percentiles: every line is some member's value
    p = (
        np.nanpercentile(env, [5, 25, 50, 75, 95], axis=0, method="lower")
        if env.size
        else np.zeros((5, whole))
    )
    ax.fill_between(k, p[0], p[4], color="tab:blue", alpha=0.15, label="5-95 % of the members")
    ax.fill_between(k, p[1], p[3], color="tab:blue", alpha=0.3, label="25-75 %")
    ax.plot(k, p[2], color="tab:blue", lw=2, label="median")
    if rate:
        ax.axhline(
            thr, color="tab:red", ls="--", lw=1, label=f"threshold {thr:g} deg/s (settled below)"
        )
        ax.set_ylabel("max |omega| in the orbit [deg/s]")
        positive = p[0][p[0] > 0]
        if positive.size and np.nanmax(p[4]) > RATE_LOG_AXIS_SPAN * np.nanmin(positive):
            ax.set_yscale("log")
        else:
            ax.set_ylim(0, 1.05 * max(float(np.nanmax(p[4])) if env.size else thr, thr))
    else:
        ax.axhline(
            thr, color="tab:red", ls="--", lw=1, label=f"threshold {thr:g} deg (settled below)"
        )
        top = float(np.nanmax(p[4])) if env.size else 180.0
        if top > 60:  # the whole range, with the horizon
            ax.axhline(
                90, color="0.3", ls=":", lw=1, label="90 deg: above, the boom crossed the horizon"
            )
            ax.set_ylim(0, 180)
            ax.yaxis.set_major_locator(MultipleLocator(30))
        else:  # every member captured: the libration's own range
            ax.set_ylim(0, 5 * math.ceil(1.15 * max(top, thr) / 5))
        label = "largest angle from the nearer vertical in the orbit [deg]"
        ax.set_ylabel(_wrapped(label, 4.2, 10))
    ax.set_xlabel("orbit")
    ax.set_xlim(k[0] - 0.5 if whole else 0, k[-1] + 0.5 if whole else 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    ax.set_title(_wrapped(title, 7.5, 9), fontsize=9)
    figures["envelopes.png"] = fig

    emin = np.asarray(members["envelope_min_off_vertical_deg"], float)
    emax = np.asarray(members["envelope_max_off_vertical_deg"], float)
    athr = summary["angle_threshold_deg"]
    fig, ax = new_figure(figsize=(10, 4.2))
    for values, style, colour, label in (
        (emin >= 180 - athr, "o-", "tab:red", f"inverted: within {athr:g} deg of nadir all orbit"),
        (emax < athr, "o-", "tab:green", f"upright: within {athr:g} deg of zenith all orbit"),
        (emin > 90, "--", "tab:red", "boom below the horizon all orbit"),
        (emax < 90, "--", "tab:green", "boom above the horizon all orbit"),
    ):
        ax.plot(
            k,
            values.mean(0),
            style,
            ms=3,
            lw=1.5 if style == "o-" else 1,
            color=colour,
            label=label,
        )
    ax.set_ylim(0, 1)
    ax.set_xlabel("orbit")
    ax.set_ylabel("fraction of members")
    ax.set_title(
        _wrapped(
            f"captured: inverted {summary['fraction_inverted']:.2f} at the end; {title}", 7.0, 9
        ),
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    figures["outcomes.png"] = fig
    for name in ("envelopes.png", "outcomes.png"):  # orbit numbers: integer ticks
        figures[name].axes[0].xaxis.set_major_locator(MaxNLocator(integer=True))
        if not orbits.is_integer():
            figures[name].axes[0].set_xlabel(f"orbit (whole orbits only, of {orbits:g})")
    return figures


def plot_sweep(members: dict, summary: dict, out, *, title: str | None = None) -> list[Path]:
    """Write the :func:`sweep_figures` to ``out`` as PNG files (atomically); returns their
    paths."""
    from .plots import save_figure

    figures = sweep_figures(members, summary, title=title)
    return [save_figure(fig, Path(out) / name) for name, fig in figures.items()]
