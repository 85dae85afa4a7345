"""Observation files: the observed envelope (:class:`Observations`) and its CSV format.

A file has units in the headers, e.g.::

    # Quetzal-1, Alvarez et al. 2023
    t_start [h],t_end [h],omega_x_max [deg/s],omega_y_max [deg/s],omega_z_max [deg/s],sigma [deg/s]
    0,12,25,25,25,2
    156,168,3.5,3.5,3.5,0.5

time units s, min, h, d; rates deg/s or rad/s; ``off_vertical_max`` in deg or rad; an optional
``sigma`` column (the observable's unit); empty cells are unobserved. Every interval is as long
as the first and starts at a whole multiple of that length. Bad files raise
:class:`ObservationFileError` with one line naming the file, row and field. The format in full:
``docs/calibration.md``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import os

import numpy as np

from hystjax.textfiles import read_text_file, write_text_atomic

_AXES = ("x", "y", "z")

_TIME_UNITS = {"s": 1.0, "min": 60.0, "h": 3600.0, "d": 86400.0}
_RATE_UNITS = {"deg/s": 1.0, "rad/s": 180.0 / math.pi}
_ANGLE_UNITS = {"deg": 1.0, "rad": 180.0 / math.pi}


class ObservationFileError(ValueError):
    """An observation file that cannot be used; the message is one line naming the file, the
    row and the field."""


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
