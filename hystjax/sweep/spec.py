"""A sweep's specification: its settings (:class:`SweepSpec`), their checks, its provenance and
the setup every member shares (:func:`prepare`).

The settings that determine the numbers (:meth:`SweepSpec.manifest_key`) are what a resume
compares. :func:`prepare` builds the base arrays (replicated on every device) and the hashable
static settings of the compiled member program, with the step set so an orbit is a whole number
of blocks. Units as the names say: s, deg, deg/s, A m^2.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import _pytree, presets, rodmodel
from ..hysteresis import DEFAULT_CAPACITY
from ..modelfile import read_model_file
from ..simulator import SimConfig, SimParams
from .distributions import parse_vary

FORMAT_TAG = "hystjax-sweep/1"


#: Default off-vertical threshold of the settling test and of ``inverted``, deg. Above the nwl
#: preset's floor: its orbit's eccentricity (0.06) forces a pitch libration of about 10 deg that
#: the rods cannot remove (a release at rest 5 deg off the vertical swings to 10.7 deg).
DEFAULT_ANGLE_THRESHOLD_DEG = 15.0

#: A residual moment above this (A m^2) makes the default metric the body rate.
MAGNET_THRESHOLD_A_M2 = presets.MAGNET_THRESHOLD_A_M2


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
        vary: ``{field: DIST}`` (text or parsed), see docs/sweep.md; or "FIELD=DIST" items.
        chunk: members per chunk (one file each; the batch run at once across the devices).
        dt_s: requested integration step, s (default the preset's); rounded down so an orbit is a
            whole number of blocks.
        steps_per_save: steps per block, i.e. between samples of the angle and rate (default the
            preset's).
        capacity: reversal-stack capacity per rod.
        angle_threshold_deg: off-vertical threshold of the settling test and of ``inverted``, deg.
        rate_threshold_deg_s: body-rate threshold of the rate settling test, deg/s.
        metric: "off_vertical" or "rate" (the summary's headline); None: from the preset.
        rod_model_file: a rod-model file (a GE reference-curve table or a
            ``hystjax-rod-model/1`` file, :func:`hystjax.modelfile.read_model_file`) for every
            member's rods in place of the preset's table; None: the preset's.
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
    rod_model_file: str | None = None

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
        if self.rod_model_file is not None:
            object.__setattr__(self, "rod_model_file", str(self.rod_model_file))
            read_model_file(self.rod_model_file)  # a bad file: ModelFileError naming it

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
            "curves_sha256": _curves_digest(setup.base.params.spacecraft.rod_model),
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
    if spec.rod_model_file is not None:
        name = spec.rod_model_file
        model, text = _rod_model_file(name)
    else:
        name = str(spec.preset["spacecraft"]["curves"])
        curves_file = presets.embedded_curves_file(name)
        model, text = curves_file.curves, curves_file.provenance
    return {
        "hystjax_version": _version(),
        "preset": spec.preset_name,
        "seed": spec.seed,
        "curves": name,
        "rod_model": rodmodel.name_of(model),
        "curves_sha256": _curves_digest(model),
        "curves_provenance": text,
    }


def _rod_model_file(path: str) -> tuple[rodmodel.Model, str]:
    """The model and the provenance text of a rod-model file (any format read_model_file reads)."""
    f = read_model_file(path)
    return f.model, f.provenance


def _curves_digest(model) -> str:
    """A digest of the rods' model: its name (other than a GE table's) and its parameters, in
    the order of its pytree leaves (a file can change under a preset's name)."""
    h = hashlib.sha256()
    if rodmodel.name_of(model) != "ge1964":
        h.update(rodmodel.name_of(model).encode())
    for a in jax.tree_util.tree_leaves(model):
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
    from .. import __version__

    return __version__


def default_metric(preset: dict) -> str:
    """A sweep's headline metric for a preset: :func:`hystjax.presets.metric`, except that a
    preset judged by its "ram" angle, which the sweep's member reduction does not follow, is
    judged by its body rate."""
    named = presets.metric(preset)
    return "rate" if named == "ram" else named


@dataclasses.dataclass(frozen=True)
class _Static:
    """Hashable settings of the compiled member program: ``orbits`` whole orbits of
    ``blocks_per_orbit`` blocks, then ``tail_blocks`` (< ``blocks_per_orbit``) more.
    ``shared_orbit``: the members' orbit (epoch included) is the base's, so every member's
    environment is the same function of time and is computed once per block for all of them.
    ``varied``: the names the sweep varies (None: all); the parameters of the others stay the
    base's, shared by every member (:meth:`~hystjax.sweep.members.Draws.overrides`)."""

    config: SimConfig
    orbits: int
    blocks_per_orbit: int
    tail_blocks: int = 0
    shared_orbit: bool = False
    varied: frozenset | None = None


@_pytree.dataclass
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
    rod_model = None if spec.rod_model_file is None else _rod_model_file(spec.rod_model_file)[0]
    params, config, initial, _ = presets.build(preset, rod_model=rod_model)
    period = float(params.orbit.period)
    dt = float(spec.dt_s if spec.dt_s is not None else config.dt)
    k = int(spec.steps_per_save if spec.steps_per_save is not None else config.steps_per_save)
    blocks = max(1, math.ceil(period / (dt * k)))
    config = dataclasses.replace(
        config,  # the preset's field and rod coupling
        dt=period / (blocks * k),
        steps_per_save=k,
        capacity=spec.capacity,
        rod_branching=False,  # the members are vmapped: one path for all (SimConfig)
    )
    f = lambda x: jnp.asarray(np.float64(x))
    base = Base(params, f(period), f(spec.angle_threshold_deg), f(spec.rate_threshold_deg_s))
    total = max(blocks, math.floor(spec.orbits * blocks + 0.5))
    shared = "epoch_offset_days" not in spec.vary
    return Setup(base, _Static(config, total // blocks, blocks, total % blocks, shared,
                               frozenset(spec.vary)), initial)
