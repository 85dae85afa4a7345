"""Damping calibration: fit chosen spacecraft parameters so that the simulated libration envelope
or body-rate decay matches an observed one.

The model. A run of :mod:`hystjax.simulator` from the preset's (or the user's) initial state is
cut into equal **intervals** of ``interval_s`` seconds starting at t = 0; the observable of
interval i is, per axis, the largest |omega| (deg/s, inertial body rates, ``quantity="rates"``)
or the largest angle between the boom and the local vertical (deg,
``quantity="off_vertical"``), sampled every ``SimConfig.steps_per_save`` steps. It is computed
on the fly by :func:`hystjax.longrun.envelope` (two-level checkpointing), so a week-long run
costs a few MB of reverse-mode memory. Observed intervals may have gaps; unobserved intervals
are simulated and ignored.

Trainable parameters (:data:`PARAMETERS`) are a pytree (a dict of scalars) separate from the
static settings (:class:`Setup`), each bounded by reparametrisation (:class:`Parameter`):

    lower and upper bound:  value = lower + (upper - lower) sigmoid(u)
    lower bound only:       value = lower + exp(u)        (e.g. a positive scale: log)
    upper bound only:       value = upper - exp(u)
    no bound:               value = initial + scale u

The objective is ``0.5 mean(r^2)`` with ``r = (predicted - observed) / sigma`` over the
observed entries (sigma from the file, else 1 in the observation's unit). It is minimised with
optax: Adam, then L-BFGS (``optax.lbfgs`` with its zoom line search) from Adam's best point.

Derivatives (``derivative=``):

* ``"forward"``: residuals and their Jacobian in one forward-mode pass (``jax.jacfwd``, one
  tangent per parameter); no memory beyond a forward run. ``"auto"`` picks it for up to 3
  parameters.
* ``"reverse"``: ``jax.value_and_grad`` through the two-level checkpointed run (memory ~ sqrt
  of the steps); cheaper for many parameters.
* ``"secant"``: central differences with a finite step ``secant_step`` in the free
  coordinates, the 2n + 1 runs vmapped in one call. For **tumbling** spacecraft over long
  horizons: the exact derivative of one trajectory then measures how the phase of the tumble
  moves (it grows like t^2 and changes sign from one interval to the next), not how the decay
  trend moves; a finite step measures the trend. The AD derivatives remain exact derivatives
  of the simulated envelope; they are the right tool for librating (gravity-gradient) and
  short runs.

Uncertainty (Gauss-Newton at the optimum): J = d predicted / d value (physical units), W =
diag(1 / sigma^2), covariance = (J^T W J)^-1 chi^2 / (m - n) (the residual variance scales it, as
``scipy.optimize.curve_fit`` does by default), 1-sigma = sqrt of its diagonal; correlations
from it. A near-singular J^T W J (parameters that the observable cannot tell apart) is reported
as infinite sigma with a note.

Degeneracy to know: the rod moment is ``rod_moment_per_gauss x B``, so ``rod_moment_scale``
and ``flux_stretch`` (B scaled by F) change the simulation identically; fitting both is refused.

Observation files (:func:`read_observations`): CSV with units in the headers, e.g.::

    # Quetzal-1, Alvarez et al. 2023
    t_start [h],t_end [h],omega_x_max [deg/s],omega_y_max [deg/s],omega_z_max [deg/s],sigma [deg/s]
    0,12,25,25,25,2
    156,168,3.5,3.5,3.5,0.5

time units s, min, h, d; rates deg/s or rad/s; ``off_vertical_max`` in deg or rad; an optional
``sigma`` column (the observable's unit); empty cells are unobserved. Bad files raise
:class:`ObservationFileError` with one line naming the file, row and field.

:func:`simulated_envelope` is the envelope of every interval for given parameter values (to make
synthetic observations or draw a fit). The compiled programs of both are kept (the last few), so
a calibration repeated with the same set-up and data, or an envelope with other values, does not
compile again.

The worked case, Quetzal-1 (:func:`quetzal1_case`), is assembled from pieces a notebook can show
and change one by one: :func:`quetzal1_preset` (the spacecraft and its release),
:func:`quetzal1_settings` (dt, sampling, intervals, the parameters to fit with their bounds, the
optimiser) and :func:`quetzal1_observations` (the flight table, or the known-answer check's).
``python -m fitting.calibrate --quetzal1 [--small] [--out DIR]`` runs it against the flight
result, or with ``--small`` the known-answer check of the machinery.
"""

from __future__ import annotations

import collections
import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import sys
import time
import types
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from hystjax import longrun
from hystjax._files import read_text_file, write_text_atomic
from hystjax.curves import ReferenceCurves
from hystjax.simulator import SimConfig, SimParams, initial_state

from ._optim import lbfgs_stepper

__all__ = [
    "PARAMETERS",
    "CalibrationResult",
    "ObservationFileError",
    "Observations",
    "Parameter",
    "Setup",
    "apply_parameters",
    "calibrate",
    "make_setup",
    "observations_csv_text",
    "parameter",
    "predict",
    "quetzal1_case",
    "quetzal1_observations",
    "quetzal1_preset",
    "quetzal1_settings",
    "read_observations",
    "simulated_envelope",
    "write_observations",
]

_AXES = ("x", "y", "z")
_INERTIA_INDEX = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}

#: Name -> (unit, description) of every parameter :func:`calibrate` can fit.
PARAMETERS = {
    "rod_moment_scale": ("1", "factor on every rod's moment constant (A m^2/G): effective volume x pole factor"),
    "flux_stretch": ("1", "F: the rods trace F B(H) (table's B axis and tip stretched)"),
    "field_stretch": ("1", "S: the rods trace B(H / S) (table's H axis and tip stretched; loop S times wider)"),
    **{f"residual_moment_{a}": ("A m^2", f"residual (magnet) moment along body {a}") for a in _AXES},
    **{f"inertia_{k}": ("kg m^2", f"inertia tensor element I_{k} (symmetric)") for k in _INERTIA_INDEX},
}

#: Parameters that are positive by nature: bounded below by 0 (log parametrisation) by default.
_POSITIVE = {"rod_moment_scale", "flux_stretch", "field_stretch", "inertia_xx", "inertia_yy", "inertia_zz"}


class ObservationFileError(ValueError):
    """An observation file that cannot be used; the message is one line naming the file, the
    row and the field."""


# ----------------------------------------------------------------------------------------------
# parameters


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One trainable parameter and its bounds (in the unit of :data:`PARAMETERS`).

    Attributes:
        name: a key of :data:`PARAMETERS`.
        initial: starting value.
        lower, upper: bounds (None: unbounded on that side); the starting value must lie
            strictly inside.
        scale: for an unbounded parameter, the value change per unit of the free coordinate
            (default: |initial|, or 1 if that is 0).
    """

    name: str
    initial: float
    lower: float | None = None
    upper: float | None = None
    scale: float | None = None

    def __post_init__(self):
        if self.name not in PARAMETERS:
            raise ValueError(f"unknown parameter {self.name!r}: expected one of {', '.join(PARAMETERS)}")
        for field in ("initial", "lower", "upper", "scale"):
            v = getattr(self, field)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"parameter {self.name}: {field} must be a finite number, got {v!r}")
        lo, hi, x = self.lower, self.upper, self.initial
        if (lo is not None and not x > lo) or (hi is not None and not x < hi):
            raise ValueError(f"parameter {self.name}: initial value {x:g} is not strictly inside "
                             f"the bounds ({lo}, {hi})")
        if self.scale is not None and not self.scale > 0:
            raise ValueError(f"parameter {self.name}: scale must be positive, got {self.scale!r}")

    @property
    def transform(self) -> str:
        """``"sigmoid"``, ``"log"``, ``"neglog"`` or ``"affine"`` (see the module docstring)."""
        if self.lower is not None and self.upper is not None:
            return "sigmoid"
        if self.lower is not None:
            return "log"
        if self.upper is not None:
            return "neglog"
        return "affine"

    def _scale(self) -> float:
        return self.scale if self.scale is not None else (abs(self.initial) or 1.0)

    def to_value(self, u):
        """Physical value of the free coordinate ``u`` (traceable)."""
        t = self.transform
        if t == "sigmoid":
            return self.lower + (self.upper - self.lower) * jax.nn.sigmoid(u)
        if t == "log":
            return self.lower + jnp.exp(u)
        if t == "neglog":
            return self.upper - jnp.exp(u)
        return self.initial + self._scale() * u

    def to_free(self, value: float) -> float:
        """Free coordinate of a physical value (host float)."""
        t, x = self.transform, float(value)
        if t == "sigmoid":
            p = (x - self.lower) / (self.upper - self.lower)
            return math.log(p / (1.0 - p))
        if t == "log":
            return math.log(x - self.lower)
        if t == "neglog":
            return math.log(self.upper - x)
        return (x - self.initial) / self._scale()


def _base_value(params: SimParams, name: str) -> float:
    sc = params.spacecraft
    if name in ("rod_moment_scale", "flux_stretch", "field_stretch"):
        return 1.0
    if name.startswith("residual_moment_"):
        return float(sc.residual_moment[_AXES.index(name[-1])])
    return float(sc.inertia[_INERTIA_INDEX[name[len("inertia_"):]]])


def parameter(params: SimParams, name: str, *, initial: float | None = None, lower=None, upper=None,
              scale=None) -> Parameter:
    """A :class:`Parameter` with the defaults for ``name``: the starting value from ``params``
    (1 for the scale factors), and a lower bound of 0 for positive quantities (scale factors,
    diagonal inertia) unless bounds are given."""
    if name not in PARAMETERS:
        raise ValueError(f"unknown parameter {name!r}: expected one of {', '.join(PARAMETERS)}")
    x0 = _base_value(params, name) if initial is None else float(initial)
    if lower is None and upper is None and name in _POSITIVE:
        lower = 0.0
    return Parameter(name, x0, lower, upper, scale)


def apply_parameters(params: SimParams, values: Mapping[str, jax.Array]) -> SimParams:
    """``params`` with the named values set (traceable; see :data:`PARAMETERS`). The scale
    factors multiply the base values; the moment and inertia elements replace them."""
    sc = params.spacecraft
    per_gauss, curves = sc.rod_moment_per_gauss, sc.curves
    moment, inertia = sc.residual_moment, sc.inertia
    for name, v in values.items():
        if name == "rod_moment_scale":
            per_gauss = per_gauss * v
        elif name == "flux_stretch":
            curves = ReferenceCurves(curves.coefficients * v, curves.h_tip, curves.b_tip * v)
        elif name == "field_stretch":
            j = jnp.arange(curves.coefficients.shape[1])
            curves = ReferenceCurves(curves.coefficients / v**j, curves.h_tip * v, curves.b_tip)
        elif name.startswith("residual_moment_"):
            moment = moment.at[_AXES.index(name[-1])].set(v)
        elif name.startswith("inertia_"):
            i, k = _INERTIA_INDEX[name[len("inertia_"):]]
            inertia = inertia.at[i, k].set(v).at[k, i].set(v)
        else:
            raise ValueError(f"unknown parameter {name!r}: expected one of {', '.join(PARAMETERS)}")
    sc = dataclasses.replace(sc, rod_moment_per_gauss=per_gauss, curves=curves,
                             residual_moment=moment, inertia=inertia)
    return dataclasses.replace(params, spacecraft=sc)


# ----------------------------------------------------------------------------------------------
# observations

_TIME_UNITS = {"s": 1.0, "min": 60.0, "h": 3600.0, "d": 86400.0}
_RATE_UNITS = {"deg/s": 1.0, "rad/s": 180.0 / math.pi}
_ANGLE_UNITS = {"deg": 1.0, "rad": 180.0 / math.pi}


@dataclasses.dataclass(frozen=True)
class Observations:
    """An observed envelope, one row per observed interval.

    Attributes:
        quantity: ``"rates"`` (per-axis max |omega|, deg/s) or ``"off_vertical"`` (max angle
            between the boom and the local vertical, deg).
        interval_s: length of every interval, s; interval i covers (i interval_s, (i + 1)
            interval_s] after the initial state.
        segment: (M,) index i of each observed interval (strictly increasing).
        values: (M, q) observed values (q = 3 for rates, 1 for the angle), deg/s or deg; NaN
            where not observed.
        sigma: (M, q) 1-sigma of each value in the same unit, or None (then 1).
        source: file name or label, for messages.
    """

    quantity: str
    interval_s: float
    segment: np.ndarray
    values: np.ndarray
    sigma: np.ndarray | None = None
    source: str = "observations"

    def __post_init__(self):
        if self.quantity not in ("rates", "off_vertical"):
            raise ValueError(f"quantity must be 'rates' or 'off_vertical', got {self.quantity!r}")
        if not (math.isfinite(self.interval_s) and self.interval_s > 0):
            raise ValueError(f"interval_s must be positive, got {self.interval_s!r}")
        seg = np.asarray(self.segment, dtype=np.int64).ravel()
        q = 3 if self.quantity == "rates" else 1
        vals = np.asarray(self.values, dtype=np.float64).reshape(seg.size, q)
        if seg.size < 1 or np.any(seg < 0) or np.any(np.diff(seg) <= 0):
            raise ValueError("segment indices must be non-negative and strictly increasing")
        if not np.any(np.isfinite(vals)):
            raise ValueError(f"{self.source}: no observed values")
        object.__setattr__(self, "segment", seg)
        object.__setattr__(self, "values", vals)
        if self.sigma is not None:
            sig = np.asarray(self.sigma, dtype=np.float64)
            if sig.ndim == 1 and sig.size == seg.size:
                sig = sig[:, None]
            try:
                sig = np.broadcast_to(sig, vals.shape).copy()
            except ValueError:
                raise ValueError(f"{self.source}: sigma of shape {sig.shape} does not fit values of "
                                 f"shape {vals.shape}") from None
            if np.any(~(sig[np.isfinite(vals)] > 0)):
                raise ValueError(f"{self.source}: sigma must be positive where a value is observed")
            object.__setattr__(self, "sigma", sig)

    @property
    def num_segments(self) -> int:
        """Intervals to simulate (up to the last observed one)."""
        return int(self.segment[-1]) + 1

    @property
    def unit(self) -> str:
        return "deg/s" if self.quantity == "rates" else "deg"

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(f"omega_{a}_max" for a in _AXES) if self.quantity == "rates" else ("off_vertical_max",)

    def times_s(self) -> tuple[np.ndarray, np.ndarray]:
        """(t_start, t_end) of each observed interval, s."""
        return self.segment * self.interval_s, (self.segment + 1) * self.interval_s


def _parse_header(name: str, path, col: int) -> tuple[str, str]:
    name = name.strip()
    if not (name.endswith("]") and "[" in name):
        raise ObservationFileError(f"{path}: row 1, field {col + 1}: header {name!r} must be 'name [unit]'")
    base, unit = name[:-1].split("[", 1)
    return base.strip(), unit.strip()


def read_observations(path: str | os.PathLike) -> Observations:
    """Read an observation CSV (see the module docstring); one-line
    :class:`ObservationFileError` for anything wrong (file, row, field)."""
    text = read_text_file(path, ObservationFileError)
    lines = [(i + 1, line) for i, line in enumerate(text.splitlines())
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise ObservationFileError(f"{path}: empty file (no header)")
    hrow, header_line = lines[0]
    header = next(csv.reader([header_line]))
    cols = {}
    for j, h in enumerate(header):
        base, unit = _parse_header(h, path, j)
        if base in cols:
            raise ObservationFileError(f"{path}: row {hrow}, field {base}: duplicate column")
        cols[base] = (j, unit)
    for need in ("t_start", "t_end"):
        if need not in cols:
            raise ObservationFileError(f"{path}: row {hrow}, field {need}: missing column")
        if cols[need][1] not in _TIME_UNITS:
            raise ObservationFileError(f"{path}: row {hrow}, field {need}: unknown time unit "
                                       f"{cols[need][1]!r}; use one of {', '.join(_TIME_UNITS)}")
    rate_cols = [f"omega_{a}_max" for a in _AXES]
    if all(c in cols for c in rate_cols) and "off_vertical_max" not in cols:
        quantity, names, units = "rates", rate_cols, _RATE_UNITS
    elif "off_vertical_max" in cols and not any(c in cols for c in rate_cols):
        quantity, names, units = "off_vertical", ["off_vertical_max"], _ANGLE_UNITS
    else:
        raise ObservationFileError(f"{path}: row {hrow}, field omega_x_max: need either the three "
                                   "columns omega_x_max, omega_y_max, omega_z_max or off_vertical_max")
    for c in names + (["sigma"] if "sigma" in cols else []):
        if cols[c][1] not in units:
            raise ObservationFileError(f"{path}: row {hrow}, field {c}: unknown unit {cols[c][1]!r}; "
                                       f"use one of {', '.join(units)}")
    known = {"t_start", "t_end", "sigma", *names}
    for c in cols:
        if c not in known:
            raise ObservationFileError(f"{path}: row {hrow}, field {c}: unknown column")

    def number(row, r, c, optional=False):
        j, unit = cols[c]
        cell = row[j].strip() if j < len(row) else ""
        if cell == "" and optional:
            return math.nan
        try:
            v = float(cell)
        except ValueError:
            raise ObservationFileError(f"{path}: row {r}, field {c}: {cell!r} is not a number") from None
        if not math.isfinite(v):
            raise ObservationFileError(f"{path}: row {r}, field {c}: {cell!r} is not finite")
        scale = _TIME_UNITS[unit] if c in ("t_start", "t_end") else units[unit]
        return v * scale

    starts, ends, vals, sigs = [], [], [], []
    for r, line in lines[1:]:
        row = next(csv.reader([line]))
        if len(row) > len(header):
            raise ObservationFileError(f"{path}: row {r}: {len(row)} fields, the header has {len(header)}")
        t0, t1 = number(row, r, "t_start"), number(row, r, "t_end")
        if not t1 > t0 or t0 < 0:
            raise ObservationFileError(f"{path}: row {r}, field t_end: need 0 <= t_start < t_end")
        v = [number(row, r, c, optional=True) for c in names]
        for c, x in zip(names, v):
            if x < 0:
                raise ObservationFileError(f"{path}: row {r}, field {c}: an envelope cannot be negative")
        s = number(row, r, "sigma", optional=True) if "sigma" in cols else math.nan
        if "sigma" in cols and not (s > 0):
            raise ObservationFileError(f"{path}: row {r}, field sigma: must be a positive number")
        starts.append(t0), ends.append(t1), vals.append(v), sigs.append(s)
    if not starts:
        raise ObservationFileError(f"{path}: no data rows")
    length = ends[0] - starts[0]
    segments = []
    for (r, _), t0, t1 in zip(lines[1:], starts, ends):
        if abs((t1 - t0) - length) > 1e-6 * length:
            raise ObservationFileError(f"{path}: row {r}, field t_end: every interval must be "
                                       f"{length:g} s long like the first, got {t1 - t0:g} s")
        i = round(t0 / length)
        if abs(t0 - i * length) > 1e-6 * length:
            raise ObservationFileError(f"{path}: row {r}, field t_start: {t0:g} s is not a multiple "
                                       f"of the interval length {length:g} s")
        if segments and i <= segments[-1]:
            raise ObservationFileError(f"{path}: row {r}, field t_start: intervals must increase "
                                       "and not overlap")
        segments.append(i)
    vals = np.asarray(vals)
    if not np.any(np.isfinite(vals)):
        raise ObservationFileError(f"{path}: row {lines[1][0]}, field {names[0]}: no observed values")
    return Observations(quantity, float(length), np.asarray(segments), vals,
                        np.asarray(sigs)[:, None] if "sigma" in cols else None, str(path))


def observations_csv_text(obs: Observations, *, time_unit: str = "h", comment: str = "") -> str:
    """The CSV text of ``obs`` (readable by :func:`read_observations`)."""
    if time_unit not in _TIME_UNITS:
        raise ValueError(f"time_unit must be one of {', '.join(_TIME_UNITS)}, got {time_unit!r}")
    f = _TIME_UNITS[time_unit]
    out = io.StringIO()
    for line in comment.splitlines():
        out.write(f"# {line}\n")
    head = [f"t_start [{time_unit}]", f"t_end [{time_unit}]"] + [f"{c} [{obs.unit}]" for c in obs.columns]
    sig = obs.sigma
    if sig is not None:
        head.append(f"sigma [{obs.unit}]")
    out.write(",".join(head) + "\n")
    t0, t1 = obs.times_s()
    for i in range(obs.segment.size):
        cells = [repr(float(t0[i] / f)), repr(float(t1[i] / f))]
        cells += ["" if not math.isfinite(v) else repr(float(v)) for v in obs.values[i]]
        if sig is not None:
            cells.append(repr(float(np.nanmax(sig[i]))))
        out.write(",".join(cells) + "\n")
    return out.getvalue()


def write_observations(path: str | os.PathLike, obs: Observations, **kwargs) -> None:
    """Write ``obs`` as CSV, atomically."""
    write_text_atomic(path, observations_csv_text(obs, **kwargs))


# ----------------------------------------------------------------------------------------------
# the model


@dataclasses.dataclass(frozen=True)
class Setup:
    """Static settings of a calibration (hashable: the compiled programs depend on them).

    Attributes:
        config: the simulator settings; ``steps_per_save`` is the sampling interval in steps.
        plan: the long-run layout: one segment per interval.
        quantity: ``"rates"`` or ``"off_vertical"``.
    """

    config: SimConfig
    plan: longrun.Plan
    quantity: str


def make_setup(config: SimConfig, observations: Observations, *, sample_s: float = 5.0,
               checkpoint: str = "two-level") -> Setup:
    """A :class:`Setup` for ``observations``: ``steps_per_save`` is the largest divisor of the
    interval's step count with a sampling interval of at most ``sample_s`` seconds.

    Raises:
        ValueError: the interval is not a whole number of steps of ``config.dt``.
    """
    n = observations.interval_s / config.dt
    steps = round(n)
    if steps < 1 or abs(n - steps) > 1e-9 * max(n, 1.0):
        raise ValueError(f"the interval {observations.interval_s:g} s is not a whole number of steps "
                         f"of dt = {config.dt:g} s")
    if not sample_s > 0:
        raise ValueError(f"sample_s must be positive, got {sample_s!r}")
    k = max([d for d in range(1, steps + 1) if steps % d == 0 and d * config.dt <= sample_s] or [1])
    cfg = dataclasses.replace(config, steps_per_save=k)
    return Setup(cfg, longrun.Plan(observations.num_segments, steps // k, checkpoint), observations.quantity)


def predict(values: Mapping[str, jax.Array], base: SimParams, initial: Mapping, setup: Setup,
            segments) -> jax.Array:
    """The simulated envelope of the intervals ``segments`` ((M,) ints) with the parameter
    ``values`` (physical units) applied to ``base``: (M, 3) deg/s or (M, 1) deg. ``initial``
    holds the keyword arguments of :func:`hystjax.simulator.initial_state` (rad, rad/s).
    Traceable; differentiable in ``values`` (and ``base``)."""
    params = apply_parameters(base, values)
    state = initial_state(params, setup.config, **initial)
    _, env = longrun.envelope(params, setup.config, state, setup.plan, setup.quantity)
    return env.reshape(env.shape[0], -1)[jnp.asarray(segments)]


def simulated_envelope(values: Mapping[str, float], base: SimParams, config: SimConfig,
                       initial: Mapping, quantity: str, interval_s: float, intervals: int, *,
                       sample_s: float = 5.0) -> np.ndarray:
    """The simulated envelope of every interval 0 .. ``intervals`` - 1 with the parameter
    ``values`` (physical units, :data:`PARAMETERS`) applied to ``base``: (intervals, 3) deg/s
    for ``quantity="rates"``, (intervals, 1) deg for ``"off_vertical"``.

    Args:
        values: parameter values, e.g. ``{"rod_moment_scale": 0.7}`` (may be empty).
        base: the simulation parameters.
        config: simulator settings (``dt`` in s; ``steps_per_save`` is replaced as in
            :func:`make_setup`).
        initial: keyword arguments of :func:`hystjax.simulator.initial_state` (rad, rad/s).
        quantity: ``"rates"`` or ``"off_vertical"``.
        interval_s: interval length, s (a whole number of steps of ``config.dt``).
        intervals: how many intervals to simulate from t = 0.
        sample_s: sampling interval of the envelope, s.

    The compiled program is kept: another call with the same layout, ``base``, ``initial`` and
    parameter names, whatever the values, runs it again without compiling.
    """
    q = 3 if quantity == "rates" else 1
    count = int(intervals)
    layout = Observations(quantity, float(interval_s), np.arange(count), np.ones((count, q)))
    setup = make_setup(config, layout, sample_s=sample_s)
    initial = dict(initial)
    values = {k: float(v) for k, v in values.items()}
    key = ("envelope", setup, tuple(values), _fingerprint(base, initial))
    program = _cached_program(key, lambda: jax.jit(
        lambda v: predict(v, base, initial, setup, layout.segment)))
    return np.asarray(program(values))


# ----------------------------------------------------------------------------------------------
# the fit


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` found.

    Attributes:
        names: the fitted parameters, in order.
        values: fitted values (physical units, :data:`PARAMETERS`).
        sigma: 1-sigma Gauss-Newton uncertainties (inf where not identifiable).
        correlation: (n, n) correlation matrix (NaN where not identifiable).
        initial: starting values.
        cost: (evaluations,) objective 0.5 mean(r^2) at every optimiser step.
        stages: what ran, e.g. ("adam", "lbfgs"), or ("scan", "adam", "lbfgs").
        predicted, observed, sigma_obs: (M, q) at the optimum, in the observation's unit.
        jacobian: (m, n) d predicted / d value over the observed entries.
        rms: RMS of predicted - observed over the observed entries (observation's unit).
        dof: observed entries minus parameters.
        derivative: how the derivatives were computed.
        seconds: wall time including compilation.
        notes: warnings (not identifiable, stopped early).
        quantity, unit: the observable.
        scan: ((values, cost), ...) of the scanned starting points (empty without ``scan``); the
            optimisers started from the lowest.
    """

    names: tuple
    values: dict
    sigma: dict
    correlation: np.ndarray
    initial: dict
    cost: np.ndarray
    stages: tuple
    predicted: np.ndarray
    observed: np.ndarray
    sigma_obs: np.ndarray
    jacobian: np.ndarray
    rms: float
    dof: int
    derivative: str
    seconds: float
    notes: tuple
    quantity: str
    unit: str
    scan: tuple = ()

    def report(self) -> str:
        """A plain-text table of the fitted values with their 1-sigma uncertainty."""
        lines = [(f"calibration of the {self.quantity} envelope ({self.unit}): "
                  f"{len(self.cost)} steps ({' + '.join(self.stages) or 'none'}), derivatives "
                  f"{self.derivative}, {self.seconds:.1f} s"),
                 f"{'parameter':22s} {'unit':7s} {'initial':>12s} {'fitted':>12s} {'1-sigma':>11s}"]
        for n in self.names:
            s = self.sigma[n]
            lines.append(f"{n:22s} {PARAMETERS[n][0]:7s} {self.initial[n]:12.6g} {self.values[n]:12.6g} "
                         f"{s:11.3g}")
        lines.append(f"residual RMS {self.rms:.4g} {self.unit} over {self.dof + len(self.names)} "
                     f"observed values ({self.dof} degrees of freedom); cost "
                     f"{self.cost[0]:.4g} -> {self.cost.min():.4g}")
        if len(self.names) > 1:
            lines.append("correlations: " + ", ".join(
                f"{self.names[i]}/{self.names[j]} {self.correlation[i, j]:+.2f}"
                for i in range(len(self.names)) for j in range(i + 1, len(self.names))))
        if self.scan:
            best = min(self.scan, key=lambda vc: vc[1])
            lines.append(f"scan of {len(self.scan)} starting points: costs {min(c for _, c in self.scan):.4g} "
                         f"... {max(c for _, c in self.scan):.4g}, lowest at "
                         + ", ".join(f"{k} {v:.6g}" for k, v in best[0].items()))
        lines.extend(f"note: {n}" for n in self.notes)
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        f = lambda a: np.where(np.isfinite(a), a, None).tolist()
        return {
            "quantity": self.quantity, "unit": self.unit, "names": list(self.names),
            "values": self.values, "sigma": {k: (v if math.isfinite(v) else None) for k, v in self.sigma.items()},
            "correlation": f(self.correlation), "initial": self.initial, "cost": self.cost.tolist(),
            "stages": list(self.stages), "predicted": f(self.predicted), "observed": f(self.observed),
            "sigma_obs": f(self.sigma_obs), "jacobian": f(self.jacobian),
            "rms": self.rms, "dof": self.dof, "derivative": self.derivative, "seconds": self.seconds,
            "notes": list(self.notes),
            "scan": [{"values": v, "cost": c if math.isfinite(c) else None} for v, c in self.scan],
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> CalibrationResult:
        """The result that :meth:`to_dict` wrote (e.g. read back from its JSON file), so that a
        finished calibration is reused instead of run again. ``None`` reads back as NaN in the
        arrays and as inf in ``sigma`` (not identifiable)."""
        a = lambda v: np.array(v if v is not None else [], dtype=np.float64)  # None -> nan
        try:
            names = tuple(d["names"])
            return cls(
                names=names, values={k: float(v) for k, v in d["values"].items()},
                sigma={k: (math.inf if v is None else float(v)) for k, v in d["sigma"].items()},
                correlation=a(d["correlation"]).reshape(len(names), len(names)),
                initial={k: float(v) for k, v in d["initial"].items()}, cost=a(d["cost"]),
                stages=tuple(d["stages"]), predicted=a(d["predicted"]), observed=a(d["observed"]),
                sigma_obs=a(d["sigma_obs"]), jacobian=a(d["jacobian"]).reshape(-1, len(names)),
                rms=float(d["rms"]), dof=int(d["dof"]), derivative=str(d["derivative"]),
                seconds=float(d["seconds"]), notes=tuple(d["notes"]), quantity=str(d["quantity"]),
                unit=str(d["unit"]),
                scan=tuple((dict(s["values"]), math.inf if s["cost"] is None else float(s["cost"]))
                           for s in d["scan"]))
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"not a calibration result written by CalibrationResult.to_dict: {e!r}") from None


def save_result(path: str | os.PathLike, result: CalibrationResult, inputs: Mapping | None = None) -> None:
    """Write ``result`` as JSON to ``path`` (atomically: a reader never sees half a file), with
    ``inputs``, a JSON-ready description of what the fit was computed from, for
    :func:`load_result` to compare."""
    text = json.dumps({"inputs": _json_normal(inputs), "result": result.to_dict()}, indent=1)
    write_text_atomic(path, text + "\n")


def load_result(path: str | os.PathLike, inputs: Mapping | None = None) -> CalibrationResult | None:
    """The result :func:`save_result` wrote to ``path`` if it was computed from the same
    ``inputs`` (compared as JSON), else ``None`` (no file, or other inputs: fit again).

    Raises:
        ValueError: the file exists but is not such a result (the message names it).
    """
    path = Path(path)
    if not path.exists():
        return None
    try:
        saved = json.loads(read_text_file(path, ValueError))
        if not (isinstance(saved, dict) and "result" in saved):
            raise ValueError("not a calibration result written by save_result (no 'result' entry)")
        if saved.get("inputs") != _json_normal(inputs):
            return None
        return CalibrationResult.from_dict(saved["result"])
    except ValueError as e:
        raise ValueError(f"{path}: {e}; delete it to fit again") from None


def _json_normal(tree):
    """``tree`` as JSON reads it back (tuples as lists, numpy arrays as lists of numbers)."""
    return json.loads(json.dumps(tree, default=lambda o: o.tolist() if hasattr(o, "tolist") else float(o)))


def _halton(count: int, dims: int) -> np.ndarray:
    """The first ``count`` points (from index 1) of the Halton sequence in [0, 1)^dims."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71]
    if dims > len(primes):
        raise ValueError(f"a scan handles at most {len(primes)} parameters, got {dims}")
    out = np.zeros((count, dims))
    for d in range(dims):
        base = primes[d]
        for i in range(count):
            f, r, k = 1.0, 0.0, i + 1
            while k > 0:
                f /= base
                r += f * (k % base)
                k //= base
            out[i, d] = r
    return out


def _scan_offsets(count: int, dims: int) -> np.ndarray:
    """(count, dims) offsets in [-1, 1]^dims: evenly spaced for one dimension, else the
    origin and count - 1 Halton points."""
    if dims == 1:
        return np.linspace(-1.0, 1.0, count)[:, None] if count > 1 else np.zeros((1, 1))
    return np.concatenate([np.zeros((1, dims)), 2.0 * _halton(count - 1, dims) - 1.0])


def _check_parameters(parameters: Sequence[Parameter]) -> tuple[Parameter, ...]:
    parameters = tuple(parameters)
    if not parameters:
        raise ValueError("calibrate needs at least one parameter to fit")
    names = [p.name for p in parameters]
    for n in names:
        if names.count(n) > 1:
            raise ValueError(f"parameter {n} given twice")
    if "rod_moment_scale" in names and "flux_stretch" in names:
        raise ValueError("rod_moment_scale and flux_stretch cannot be fitted together: the rod moment "
                         "is their product (the simulation depends on it alone)")
    return parameters


class _HostObjective:
    """The objective as a host function with a memo of the last evaluations, wrapped for optax
    with ``jax.pure_callback`` + ``jax.custom_vjp`` (its gradient comes from the compiled
    long-run program, whichever derivative mode; optax's own programs stay tiny)."""

    def __init__(self, value_and_grad: Callable, n: int, on_eval: Callable | None):
        self._vg = value_and_grad
        self._memo: dict = {}
        self.evaluations = 0
        self._on_eval = on_eval
        spec = jax.ShapeDtypeStruct((), jnp.float64)
        gspec = jax.ShapeDtypeStruct((n,), jnp.float64)

        def host(u):
            key = np.asarray(u, np.float64).tobytes()
            if key not in self._memo:
                # callbacks run with the default device set; clear it so that the compiled
                # long-run program of the caller's context is reused, not compiled again
                with jax.default_device(None):
                    v, g = self._vg(np.asarray(u, np.float64))
                self.evaluations += 1
                if len(self._memo) > 8:
                    self._memo.clear()
                self._memo[key] = (np.float64(v), np.asarray(g, np.float64))
                if self._on_eval is not None:
                    self._on_eval(np.asarray(u, np.float64), float(v))
            return self._memo[key]

        self.host = host

        @jax.custom_vjp
        def fn(u):
            return jax.pure_callback(lambda x: host(x)[0], spec, u)

        def fwd(u):
            v, g = jax.pure_callback(host, (spec, gspec), u)
            return v, g

        def bwd(g, ct):
            return (g * ct,)

        fn.defvjp(fwd, bwd)
        self.fn = fn


# Compiled programs, kept for reuse: a calibration or envelope repeated with the same layout and
# the same data (a notebook cell run again) runs the programs compiled the first time. The data
# are compiled in as constants, so a repeated call gives the same numbers bit for bit.
_PROGRAMS: collections.OrderedDict = collections.OrderedDict()
_PROGRAMS_KEPT = 8


def _fingerprint(*trees) -> str:
    """A digest of pytrees' structure and leaves (types, shapes, dtypes and bytes)."""
    leaves, treedef = jax.tree_util.tree_flatten(trees)
    h = hashlib.sha256(str(treedef).encode())
    for leaf in leaves:
        a = np.asarray(leaf)
        h.update(f"{type(leaf).__name__}:{a.dtype}:{a.shape}:".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _cached_program(key, build):
    """The program stored under ``key``, made by ``build()`` the first time (the last
    :data:`_PROGRAMS_KEPT` are kept)."""
    if key in _PROGRAMS:
        _PROGRAMS.move_to_end(key)
    else:
        _PROGRAMS[key] = build()
        while len(_PROGRAMS) > _PROGRAMS_KEPT:
            _PROGRAMS.popitem(last=False)
    return _PROGRAMS[key]


def _calibration_programs(parameters, setup, derivative, secant_step, base, initial, segments, obs_j,
                          w_j, m):
    """The jitted functions of one calibration, of the free coordinates u: weighted residuals
    (m_all,) with d r / d u (m_all, n) (secant or forward mode), the cost 0.5 sum(r^2) / m, and
    the cost with its reverse-mode gradient."""
    n = len(parameters)
    if derivative == "secant":  # the 2n + 1 runs are vmapped: one rod path for all (SimConfig)
        setup = dataclasses.replace(setup, config=dataclasses.replace(setup.config,
                                                                      rod_branching=False))

    def values_of(u):
        return {p.name: p.to_value(u[i]) for i, p in enumerate(parameters)}

    def weighted_residuals(u):
        pred = predict(values_of(u), base, initial, setup, segments)
        return ((pred - obs_j) * w_j).ravel()

    def cost_of(r):
        return 0.5 * jnp.sum(r**2) / m

    def residuals_and_jacobian(u):
        if derivative == "secant":
            pts = jnp.concatenate([u[None], u + jnp.eye(n) * secant_step, u - jnp.eye(n) * secant_step])
            r = jax.vmap(weighted_residuals)(pts)
            return r[0], (r[1:n + 1] - r[n + 1:]).T / (2 * secant_step)
        return longrun.value_and_jacfwd(weighted_residuals, u)

    return types.SimpleNamespace(
        residuals_and_jacobian=jax.jit(residuals_and_jacobian),
        cost=jax.jit(lambda u: cost_of(weighted_residuals(u))),
        value_and_grad=jax.jit(jax.value_and_grad(lambda u: cost_of(weighted_residuals(u)))),
    )


def calibrate(
    base: SimParams,
    config: SimConfig,
    initial: Mapping,
    observations: Observations,
    parameters: Sequence[Parameter],
    *,
    adam_steps: int = 30,
    learning_rate: float = 0.05,
    lbfgs_steps: int = 20,
    derivative: str = "auto",
    secant_step: float = 0.05,
    sample_s: float = 5.0,
    tol: float = 1e-9,
    log_path: str | os.PathLike | None = None,
    progress: Callable | None = None,
    scan: int = 0,
    scan_span: float = 1.0,
    scan_starts: int = 1,
) -> CalibrationResult:
    """Fit ``parameters`` so that the simulated envelope matches ``observations``.

    Args:
        base: the simulation parameters the fitted values are applied to.
        config: simulator settings (``dt`` in s; ``steps_per_save`` is replaced, see
            :func:`make_setup`).
        initial: keyword arguments of :func:`hystjax.simulator.initial_state` (rad, rad/s).
        observations: the observed envelope (:class:`Observations`).
        parameters: :class:`Parameter` specs (see :func:`parameter` for the defaults).
        adam_steps, learning_rate: the Adam stage (learning rate in free coordinates, which
            are O(1): log of a scale, logit of a bounded value).
        lbfgs_steps: iterations of optax.lbfgs after Adam (0: none); stops early when the
            cost changes by less than ``tol`` (relative).
        derivative: ``"auto"``, ``"forward"``, ``"reverse"`` or ``"secant"`` (module docstring).
        secant_step: finite step in the free coordinates for ``"secant"``.
        sample_s: sampling interval of the envelope, s.
        log_path: if given, a JSON file rewritten atomically after every step with the history
            so far (an interrupted long calibration keeps its progress).
        progress: optional ``progress(stage, step, cost, values)`` callback.
        scan: if > 0, first evaluate the cost at this many starting points and start the
            optimisers from the best (a guard against local minima: an envelope misfit is not
            convex in the parameters). The points lie in the box ``initial +- scan_span`` in the
            free coordinates (log of a scale: ``scan_span`` 1 is a factor e = 2.7 either way;
            logit of a bounded value): for one parameter evenly spaced (the initial value
            included when ``scan`` is odd), for more a Halton sequence plus the initial value.
            Each point costs one simulation; the costs are in ``CalibrationResult.scan``.
        scan_span: half-width of the scanned box in the free coordinates (> 0).
        scan_starts: run the optimisers from this many of the best scanned points and keep the
            lowest end (the envelope misfit can have local minima closer together than the
            scan's spacing; measured on nwl: minima at rod_moment_scale 0.70, 0.82, 0.86, 1.24 and 1.28).

    Returns:
        :class:`CalibrationResult`.
    """
    t_start = time.perf_counter()
    parameters = _check_parameters(parameters)
    if derivative not in ("auto", "forward", "reverse", "secant"):
        raise ValueError(f"derivative must be auto, forward, reverse or secant, got {derivative!r}")
    if derivative == "auto":
        derivative = "forward" if len(parameters) <= 3 else "reverse"
    if not (secant_step > 0):
        raise ValueError(f"secant_step must be positive, got {secant_step!r}")
    if not (isinstance(scan_starts, int) and scan_starts >= 1):
        raise ValueError(f"scan_starts must be a positive integer, got {scan_starts!r}")
    if not (isinstance(scan_span, (int, float)) and math.isfinite(scan_span) and scan_span > 0):
        raise ValueError(f"scan_span must be a positive number, got {scan_span!r}")
    for name, v in (("adam_steps", adam_steps), ("lbfgs_steps", lbfgs_steps), ("scan", scan),
                    ("scan_starts", scan_starts)):
        if not (isinstance(v, int) and v >= 0):
            raise ValueError(f"{name} must be a non-negative integer, got {v!r}")
    setup = make_setup(config, observations, sample_s=sample_s)
    names = tuple(p.name for p in parameters)
    n = len(names)
    observed = observations.values
    mask = np.isfinite(observed)
    sig = observations.sigma if observations.sigma is not None else np.ones_like(observed)
    m = int(mask.sum())
    obs_j = jnp.asarray(np.where(mask, observed, 0.0))
    w_j = jnp.asarray(np.where(mask, 1.0 / np.where(mask, sig, 1.0), 0.0))
    segments = observations.segment
    initial = dict(initial)

    key = ("calibrate", parameters, setup, derivative, float(secant_step), m,
           _fingerprint(base, initial, segments, obs_j, w_j))
    programs = _cached_program(key, lambda: _calibration_programs(
        parameters, setup, derivative, float(secant_step), base, initial, segments, obs_j, w_j, m))
    rj_memo: dict = {}

    def rj(u):
        key = np.asarray(u, np.float64).tobytes()
        if key not in rj_memo:
            rj_memo.clear()  # keep the last one: the optimum is usually the last evaluated
            rj_memo[key] = tuple(np.asarray(a)
                                 for a in programs.residuals_and_jacobian(jnp.asarray(u)))
        return rj_memo[key]
    if derivative == "reverse":
        def vg(u):
            v, g = programs.value_and_grad(jnp.asarray(u))
            return float(v), np.asarray(g)
    else:
        def vg(u):
            r, jac = rj(u)
            return float(0.5 * np.sum(r**2) / m), jac.T @ r / m

    history: list[dict] = []
    u0 = np.array([p.to_free(p.initial) for p in parameters])

    def phys(u):
        return {p.name: float(p.to_value(float(u[i]))) for i, p in enumerate(parameters)}

    def log(stage, step, u, cost):
        history.append({"stage": stage, "step": step, "cost": cost, "values": phys(u)})
        if progress is not None:
            progress(stage, step, cost, history[-1]["values"])
        if log_path is not None:
            write_text_atomic(log_path, json.dumps({"names": names, "derivative": derivative,
                                                    "history": history}, indent=1) + "\n")

    notes = []
    scanned = []
    if scan:
        points = u0[None, :] + scan_span * _scan_offsets(scan, n)
        for i, point in enumerate(points):
            c = float(programs.cost(jnp.asarray(point)))
            scanned.append((phys(point), c))
            log("scan", i, point, c)
        finite = [i for i, (_, c) in enumerate(scanned) if math.isfinite(c)]
        if not finite:
            raise ValueError("every scanned starting point gave a non-finite cost: narrow scan_span "
                             "or change the initial values")
        order = sorted(finite, key=lambda i: scanned[i][1])
        starts = [points[i].copy() for i in order[:scan_starts]]
    else:
        starts = [u0]

    objective = _HostObjective(vg, n, None)

    def optimise(u0):
        """Adam, then L-BFGS, from u0: (best cost, best u), the costs, the stages."""
        best = (math.inf, u0)
        costs = []
        u = u0.copy()
        adam = optax.adam(learning_rate)
        state = adam.init(jnp.asarray(u))
        for i in range(adam_steps):
            v, g = objective.host(u)
            if not (math.isfinite(v) and np.all(np.isfinite(g))):
                notes.append(f"Adam stopped at step {i}: non-finite cost or gradient")
                break
            costs.append(float(v))
            if v < best[0]:
                best = (float(v), u.copy())
            log("adam", i, u, float(v))
            updates, state = adam.update(jnp.asarray(g), state, jnp.asarray(u))
            u = np.asarray(optax.apply_updates(jnp.asarray(u), updates))
        stages = ("adam",) if adam_steps else ()
        if lbfgs_steps:
            v, _ = objective.host(u)
            if math.isfinite(v) and v < best[0]:
                best = (float(v), u.copy())
            u = best[1].copy()
            lbfgs_init, lbfgs_step = lbfgs_stepper(objective.fn)
            st = lbfgs_init(jnp.asarray(u))
            x = jnp.asarray(u)
            previous = math.inf
            for i in range(lbfgs_steps):
                new, st, value = lbfgs_step(x, st)
                value = float(value)
                if not math.isfinite(value):
                    notes.append(f"L-BFGS stopped at step {i}: non-finite cost")
                    break
                costs.append(value)
                if value < best[0]:
                    best = (value, np.asarray(x).copy())
                log("lbfgs", i, np.asarray(x), value)
                if abs(previous - value) <= tol * max(abs(value), 1e-300):
                    break
                previous = value
                x = new
            vx, _ = objective.host(np.asarray(x))
            if math.isfinite(vx) and vx < best[0]:
                best = (float(vx), np.asarray(x).copy())
            stages = stages + ("lbfgs",)
        if not costs:
            costs.append(float(objective.host(best[1])[0]))
        return best, costs, stages

    runs = [optimise(u) for u in starts]
    chosen = min(range(len(runs)), key=lambda i: runs[i][0][0])
    best, costs, stages = runs[chosen]
    if len(runs) > 1:
        notes.append(f"{len(runs)} local fits from the best scanned points ended at costs "
                     + ", ".join(f"{r[0][0]:.4g}" for r in runs) + f"; kept fit {chosen + 1}")
    u_best = best[1]

    # Gauss-Newton at the optimum, in physical units: J_x = J_u / (d value / d u)
    x_best = np.array([float(p.to_value(float(u_best[i]))) for i, p in enumerate(parameters)])
    du = np.array([float(jax.grad(p.to_value)(float(u_best[i]))) for i, p in enumerate(parameters)])
    r_w, jac_u = rj(u_best)
    w_flat = np.asarray(w_j).ravel()
    pred = np.where(mask.ravel(), r_w / np.where(w_flat > 0, w_flat, 1.0) + np.asarray(obs_j).ravel(), np.nan)
    pred = pred.reshape(observed.shape)
    jac = jac_u / np.where(w_flat > 0, w_flat, 1.0)[:, None] / du[None, :]
    flat_mask = mask.ravel()
    jac = jac[flat_mask]
    res = (pred - np.where(mask, observed, 0.0)).ravel()[flat_mask]
    wv = (1.0 / np.where(mask, sig, 1.0)).ravel()[flat_mask]
    dof = m - n
    chi2 = float(np.sum((res * wv) ** 2))
    jw = jac * wv[:, None]
    info = jw.T @ jw
    evals = np.linalg.eigvalsh(info) if n else np.zeros(0)
    sigma = {nm: math.inf for nm in names}
    corr = np.full((n, n), np.nan)
    if dof <= 0:
        notes.append(f"{m} observed values for {n} parameters: no degrees of freedom left for an uncertainty")
    elif evals.size and evals[0] > 1e-12 * max(evals[-1], 1e-300):
        cov = np.linalg.inv(info) * chi2 / dof
        sd = np.sqrt(np.diag(cov))
        sigma = {nm: float(sd[i]) for i, nm in enumerate(names)}
        corr = cov / np.outer(sd, sd)
    else:
        notes.append("J^T J is singular at the optimum: the observations cannot tell these "
                     "parameters apart (uncertainty infinite)")
    return CalibrationResult(
        names=names,
        values={nm: float(x_best[i]) for i, nm in enumerate(names)},
        sigma=sigma,
        correlation=corr,
        initial={p.name: float(p.initial) for p in parameters},
        cost=np.asarray(costs),
        stages=(("scan",) if scanned else ()) + stages,
        predicted=pred,
        observed=observed,
        sigma_obs=sig,
        jacobian=jac,
        rms=float(np.sqrt(np.mean(res**2))),
        dof=dof,
        derivative=derivative,
        seconds=time.perf_counter() - t_start,
        notes=tuple(notes),
        quantity=observations.quantity,
        unit=observations.unit,
        scan=tuple(scanned),
    )


# ----------------------------------------------------------------------------------------------
# the worked case: Quetzal-1

#: The known answer of the known-answer check (``quetzal1_case(small=True)``).
SMALL_TRUE_SCALE = 2.2

#: Alvarez et al. (J. Small Satellites 12(2), 2023): Quetzal-1's body rates fell from about
#: +/-25 deg/s to +/-3.5 deg/s per axis within one week of deployment.
QUETZAL1_FLIGHT = {"initial_deg_s": 25.0, "final_deg_s": 3.5, "days": 7.0}

#: The worked case's release (assumed): body rates relative to the orbital frame, deg/s,
#: (25/sqrt 2, -25/sqrt 2, 25). The transverse rate of 25 deg/s turns between X and Y while Z
#: keeps 25 deg/s, so that each body axis starts with the +/-25 deg/s envelope the paper reports.
QUETZAL1_RELEASE_DEG_S = (QUETZAL1_FLIGHT["initial_deg_s"] / math.sqrt(2.0),
                          -QUETZAL1_FLIGHT["initial_deg_s"] / math.sqrt(2.0),
                          QUETZAL1_FLIGHT["initial_deg_s"])


def quetzal1_preset() -> dict:
    """The ``quetzal1`` preset (an editable copy, see :func:`hystjax.presets.get`) with its
    ``initial`` rates set to :data:`QUETZAL1_RELEASE_DEG_S` (deg/s, orbital frame), as the worked
    case runs it."""
    from hystjax import presets

    preset = presets.get("quetzal1")
    preset["initial"]["rates_orbital_deg_s"] = list(QUETZAL1_RELEASE_DEG_S)
    return preset


def quetzal1_settings(*, small: bool = False) -> dict:
    """The worked case's sizes and fit settings (a fresh dict, safe to edit).

    Keys:
        dt_s: RK4 step, s (flight 0.5, known-answer check 1).
        sample_s: sampling interval of the envelope, s (5).
        fit: ``{name: keyword arguments of parameter()}``, the parameters to fit with their
            bounds in the units of :data:`PARAMETERS`: ``rod_moment_scale`` bounded below by 0.
        calibrate: the optimiser's keyword arguments of :func:`calibrate` (secant derivatives,
            ``secant_step`` in the free coordinate, the log of the scale).

    The known-answer check (``small``) also has ``interval_s`` and ``intervals``: the layout it
    simulates, 6 intervals of 1 h (s), and ``truth``: the known answer,
    ``{"rod_moment_scale": SMALL_TRUE_SCALE}``. The flight case's intervals are those of its
    observation table (:func:`quetzal1_observations`).
    """
    fit = {"rod_moment_scale": {"lower": 0.0}}
    if small:
        return {"dt_s": 1.0, "sample_s": 5.0, "fit": fit,
                "calibrate": {"adam_steps": 3, "learning_rate": 0.2, "lbfgs_steps": 5,
                              "derivative": "secant", "secant_step": 0.05, "tol": 1e-6},
                "interval_s": 3600.0, "intervals": 6, "truth": {"rod_moment_scale": SMALL_TRUE_SCALE}}
    return {"dt_s": 0.5, "sample_s": 5.0, "fit": fit,
            "calibrate": {"adam_steps": 4, "learning_rate": 0.2, "lbfgs_steps": 6,
                          "derivative": "secant", "secant_step": 0.1, "tol": 1e-6}}


def quetzal1_observations(*, small: bool = False, final_deg_s=None) -> Observations:
    """The worked case's observed per-axis body-rate envelope (max |omega| per interval, deg/s):
    the first and the last interval of the run.

    Flight (``small`` False), Alvarez et al. 2023 (:data:`QUETZAL1_FLIGHT`), in 12-h intervals:
    0-12 h after release 25 deg/s on X, Y and Z (sigma 2 deg/s); the last 12 h of the week
    3.5 deg/s on X and Y (sigma 0.5 deg/s, for the paper's "about") and Z unobserved (NaN): by
    then Z, the magnet's axis, carries the spin about the magnet that the X and Y rods cannot
    damp. Five values are fitted.

    Known-answer check (``small`` True), not flight data, in the 1-h intervals of
    ``quetzal1_settings(small=True)``: 0-1 h 25 deg/s on each axis (sigma 2 deg/s), and the
    last hour ``final_deg_s`` ((3,) deg/s, sigma 0.3 deg/s), which the caller takes from the
    model's own envelope at the known answer. Six values are fitted.
    """
    r = QUETZAL1_FLIGHT["initial_deg_s"]
    if small:
        if final_deg_s is None:
            raise ValueError("the known-answer check needs final_deg_s: the model's own envelope of "
                             "the last interval at the known answer")
        s = quetzal1_settings(small=True)
        interval, count = s["interval_s"], s["intervals"]
        final, final_sigma = [float(v) for v in np.ravel(final_deg_s)], 0.3
        source = (f"known-answer check, not flight data: {r:g} deg/s at the start and the model's "
                  f"own envelope after {interval * count / 3600.0:g} h at rod_moment_scale "
                  f"{SMALL_TRUE_SCALE:g}")
    else:
        interval, count = 12 * 3600.0, round(QUETZAL1_FLIGHT["days"] * 2)
        final, final_sigma = [QUETZAL1_FLIGHT["final_deg_s"]] * 2 + [math.nan], 0.5
        source = (f"Quetzal-1 per-axis body-rate envelope: about {r:g} deg/s after deployment, about "
                  f"{QUETZAL1_FLIGHT['final_deg_s']:g} deg/s one week later (Alvarez et al., J. Small "
                  "Satellites 12(2), 2023); sigma assumed")
    return Observations("rates", interval, np.array([0, count - 1]), np.array([[r] * 3, final]),
                        np.array([[2.0], [final_sigma]]), source)


def quetzal1_case(*, small: bool = False, curves: ReferenceCurves | None = None,
                  derivative: str = "secant", out: str | os.PathLike | None = None,
                  verbose: bool = True) -> dict:
    """Calibrate Quetzal-1's effective rod moment scale against the flight result, or (``small``)
    run the known-answer check of the same set-up.

    Built from :func:`quetzal1_preset` (the ``quetzal1`` preset, its curve table unless
    ``curves`` is given, released with :data:`QUETZAL1_RELEASE_DEG_S`),
    :func:`quetzal1_settings` and :func:`quetzal1_observations`, as
    ``notebooks/calibration.ipynb`` is. One parameter, ``rod_moment_scale``, stands for
    everything that scales the rods' torque (volume, pole factor, the flux level of the loop the
    rods run); derivatives by secant (a tumbling week: see the module docstring) unless
    ``derivative`` says otherwise. Flight: a week at dt 0.5 s in 12-h intervals, 1.2 M steps per
    run, three runs (vmapped) per derivative. ``small``: 6 h in 1-h intervals at dt 1 s whose last
    target is the model's own envelope at ``rod_moment_scale`` = :data:`SMALL_TRUE_SCALE` (a
    check of the machinery with a known answer, not evidence about Quetzal-1).

    Returns a dict with the fitted scale, its 1-sigma, the implied effective rod volume, the
    envelopes (deg/s), and the result's report; with ``out``, writes
    ``quetzal1-calibration.json``, ``quetzal1-calibration-log.json`` and
    ``quetzal1-observations.csv`` there (atomically).
    """
    from hystjax import presets

    preset = quetzal1_preset()
    params, config, initial, _ = presets.build(preset, curves=curves)
    settings = quetzal1_settings(small=small)
    config = dataclasses.replace(config, dt=settings["dt_s"])

    def envelope_of(values, interval_s, intervals):
        return simulated_envelope(values, params, config, initial, "rates", interval_s, intervals,
                                  sample_s=settings["sample_s"])

    if small:
        target = envelope_of(settings["truth"], settings["interval_s"], settings["intervals"])
        obs = quetzal1_observations(small=True, final_deg_s=target[-1])
    else:
        obs = quetzal1_observations()
    specs = [parameter(params, name, **kw) for name, kw in settings["fit"].items()]
    log_path = None if out is None else Path(out) / "quetzal1-calibration-log.json"
    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        write_observations(Path(out) / "quetzal1-observations.csv", obs, comment=obs.source)

    def show(stage, step, cost, vals):
        if verbose:
            print(f"  {stage} {step:3d}: cost {cost:.6g}  rod_moment_scale {vals['rod_moment_scale']:.5g}",
                  file=sys.stderr, flush=True)

    options = {**settings["calibrate"], "derivative": derivative}
    result = calibrate(params, config, initial, obs, specs, sample_s=settings["sample_s"],
                       log_path=log_path, progress=show, **options)
    scale, s_sig = result.values["rod_moment_scale"], result.sigma["rod_moment_scale"]
    rod = preset["spacecraft"]["rods"][0]
    length = rod["length_in"] * presets.INCH
    diameter = rod["diameter_in"] * presets.INCH
    volume = math.pi / 4 * diameter**2 * length
    interval, count = obs.interval_s, obs.num_segments
    summary = {
        "small": small,
        "curves": preset["spacecraft"]["curves"] if curves is None else "given",
        "horizon_h": interval * count / 3600.0,
        "interval_h": interval / 3600.0,
        "rod_moment_scale": scale,
        "rod_moment_scale_sigma": s_sig,
        "rod_moment_per_gauss_A_m2_per_G": float(params.spacecraft.rod_moment_per_gauss[0]) * scale,
        "datasheet_rod_volume_mm3": volume * 1e9,
        "effective_rod_volume_mm3": volume * 1e9 * scale,
        "equivalent_diameter_mm": diameter * 1e3 * math.sqrt(scale),
        "observed_deg_s": obs.values.tolist(),
        "interval_end_h": ((np.arange(count) + 1) * interval / 3600.0).tolist(),
        "envelope_deg_s": envelope_of(result.values, interval, count).tolist(),
        "predicted_deg_s": result.predicted.tolist(),
        "report": result.report(),
        "result": result.to_dict(),
    }
    if small:
        summary["known_answer"] = SMALL_TRUE_SCALE
        summary["known_answer_within_sigma"] = abs(scale - SMALL_TRUE_SCALE) / s_sig
    if out is not None:
        write_text_atomic(Path(out) / "quetzal1-calibration.json", json.dumps(summary, indent=1) + "\n")
    if verbose:
        print(result.report())
        print(f"effective rod moment scale {scale:.4g} +/- {s_sig:.2g}: an effective rod volume of "
              f"{summary['effective_rod_volume_mm3']:.1f} mm^3 per rod vs {summary['datasheet_rod_volume_mm3']:.1f} "
              f"mm^3 for a 95 x 1 mm rod (a {summary['equivalent_diameter_mm']:.2f} mm rod of the same length)")
        if small:
            k = summary["known_answer_within_sigma"]
            print(f"known-answer check (the target is the model's own envelope at rod_moment_scale "
                  f"{SMALL_TRUE_SCALE:g}, not flight data): recovered {scale:.4g} +/- {s_sig:.2g}, "
                  f"{k:.1f} sigma from the answer: {'met' if k <= 2.0 else 'NOT met'} (criterion: "
                  "within 2 sigma)")
    return summary


def _main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m fitting.calibrate", description="Damping calibration "
                                     "worked case: Quetzal-1's rate decay (Alvarez et al. 2023).")
    parser.add_argument("--quetzal1", action="store_true", help="run the Quetzal-1 worked case")
    parser.add_argument("--small", action="store_true",
                        help="instead of the week, a 6 h check of the machinery whose target is the "
                        "model's own output at a known answer (quick; not flight data)")
    parser.add_argument("--datasheet-table", action="store_true",
                        help="use fitting.datasheet.rod_table for HyMu-80 95 x 1 mm (tip 0.6 Oe) "
                        "instead of the preset's table")
    parser.add_argument("--derivative", default="secant", choices=["secant", "forward", "reverse"])
    parser.add_argument("--out", default=None, metavar="DIR", help="write the results here")
    args = parser.parse_args(argv)
    if not args.quetzal1:
        parser.error("nothing to do: give --quetzal1")
    jax.config.update("jax_enable_x64", True)
    curves = None
    if args.datasheet_table:
        from .datasheet import HYMU80, rod_table

        curves, _ = rod_table(**HYMU80, length_m=0.095, diameter_m=0.001, h_tip_oe=0.6)
    quetzal1_case(small=args.small, curves=curves, derivative=args.derivative, out=args.out)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_main())
