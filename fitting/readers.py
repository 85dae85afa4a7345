"""Readers of measured B-H loops: a long CSV, WebPlotDigitizer's multi-dataset export, and raw
test-rig oscilloscope recordings; with deterministic cleaning and a report of what was dropped.

Every reader returns H in **oersted** and B in **gauss** (the units hystjax works in); files may
use other units, converted with :mod:`hystjax.units`. Nothing is written by the readers.

Branch kinds (the ``kind`` of a :class:`Branch`):

- ``major-ascending``: the major loop's branch traced with H increasing (-H_tip to +H_tip);
- ``major-descending``: the major loop's branch traced with H decreasing;
- ``ascending``: a reversal curve that leaves the major *descending* branch with H increasing
  (GE 1964, section 4.3.1: the reference curves 2..K);
- ``descending``: a reversal curve that leaves the major *ascending* branch with H decreasing.

Along every branch B must not fall as it is traversed: ascending kinds are sorted by
increasing H, descending kinds by decreasing H (see :func:`clean_branch`).

File formats:

1. Long CSV (:func:`read_long_csv`): a header row naming the columns ``curve, kind, H, B`` (in
   any order, case-insensitive; other columns are ignored), one point per row. Lines starting
   with ``#`` are comments; one of them may give the units, ``# units: H=Oe, B=kG``.
2. WebPlotDigitizer "export all datasets" CSV (:func:`read_wpd_csv`): row 1 the dataset names,
   each spanning two columns (the second cell blank), row 2 ``X,Y`` for every dataset, then
   numbers, with blank cells where a dataset is shorter. The kind is read from the dataset's
   name (see :func:`classify_name`).
3. Raw recordings of the USST-RADSAT hysteresis-rod rig (:func:`read_rig_csv`, :func:`rig_loop`).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import os
import re
import warnings
from pathlib import Path

import numpy as np

from hystjax import units
from hystjax._files import read_text_file

#: The branch kinds, in the order a LoopSet lists them.
KINDS = ("major-ascending", "major-descending", "ascending", "descending")
#: Kinds traversed with H increasing.
ASCENDING_KINDS = ("major-ascending", "ascending")
#: Fewest points a branch may have (after cleaning).
MIN_POINTS = 3
#: Vacuum permeability, T m / A.
MU0 = 4.0e-7 * math.pi
#: Largest intrinsic induction B - mu0 H (G) of any soft magnetic material: the saturation of
#: iron-cobalt (about 35 % Co, Permendur-type alloys), 2.45 T; every other soft magnetic material
#: saturates lower (iron 2.15 T, 48 % Ni-Fe 1.6 T, 80 % Ni-Fe 0.8 T). Measured loops whose tip
#: lies above it are refused: the units, the calibration or the channel assignment is wrong.
B_SATURATION_MAX_G = 24500.0
#: A rig channel's sample is a single-sample outlier (:func:`read_rig_recording`) when it lies
#: more than this many robust standard deviations of the channel's sample-to-sample differences
#: off the line through its neighbours (the USST-RADSAT recordings reach 11 at the pickup EMF's
#: peaks; a number cut from millivolts to volts reaches hundreds).
OUTLIER_FACTOR = 50.0
#: Series resistor Rx (ohm) of each folder of the USST-RADSAT rig recordings, from the folders'
#: readme files (Initial_Data: 456 ohm; 2021-11-26: 178.2; 2021-11-27: 45.9; 2021-11-29: 9.9).
USST_RX_OHM = {
    "Initial_Data": 456.0,
    "data-2021-11-26": 178.2,
    "data-2021-11-27": 45.9,
    "data-2021-11-29": 9.9,
}


class LoopFileError(ValueError):
    """A loop file that cannot be read; the message is one line naming the file, the line or row
    and what is wrong."""


class LoopDataWarning(UserWarning):
    """Measured loop data that are suspicious but usable (a dropped rig sample, an amplitude a
    little beyond a table's tip); the message is one line naming the file and the value."""


# --------------------------------------------------------------------------------------------
# Data types


@dataclasses.dataclass(frozen=True)
class Branch:
    """One measured curve, cleaned: H in Oe, B in G, in traversal order (ascending kinds by
    increasing H, descending kinds by decreasing H)."""

    name: str
    kind: str
    h_oe: np.ndarray
    b_g: np.ndarray

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"branch {self.name!r}: unknown kind {self.kind!r}")


@dataclasses.dataclass(frozen=True)
class Dropped:
    """One point removed by cleaning. ``row`` is the file's line (long CSV, rig) or row (WPD)
    number, 1-based, or None when the point did not come from one row."""

    row: int | None
    h: float
    b: float
    reason: str


@dataclasses.dataclass(frozen=True)
class CurveReport:
    """What cleaning did to one curve: ``kept`` points kept out of ``n_in``, and the drops."""

    name: str
    kind: str
    n_in: int
    kept: int
    dropped: tuple[Dropped, ...]

    def __str__(self) -> str:
        head = f"{self.name} ({self.kind}): kept {self.kept} of {self.n_in}"
        if not self.dropped:
            return head
        counts: dict[str, int] = {}
        for d in self.dropped:
            key = d.reason.split(":")[0]
            counts[key] = counts.get(key, 0) + 1
        rows = ", ".join(str(d.row) for d in self.dropped if d.row is not None)
        text = head + "; dropped " + ", ".join(f"{n} {k}" for k, n in counts.items())
        return text + (f" (rows {rows})" if rows else "")


@dataclasses.dataclass(frozen=True)
class CleaningReport:
    """Per-curve cleaning results; ``str()`` gives one line per curve."""

    curves: tuple[CurveReport, ...]

    @property
    def n_dropped(self) -> int:
        return sum(len(c.dropped) for c in self.curves)

    def __str__(self) -> str:
        return "\n".join(str(c) for c in self.curves)


@dataclasses.dataclass(frozen=True)
class LoopSet:
    """The branches read from one source (H in Oe, B in G), with the cleaning report."""

    branches: tuple[Branch, ...]
    source: str
    report: CleaningReport

    def of_kind(self, kind: str) -> tuple[Branch, ...]:
        if kind not in KINDS:
            raise ValueError(f"unknown kind {kind!r}: expected one of {', '.join(KINDS)}")
        return tuple(b for b in self.branches if b.kind == kind)

    def _one(self, kind: str) -> Branch:
        found = self.of_kind(kind)
        if not found:
            raise LookupError(f"{self.source}: no {kind} branch")
        return found[0]

    def major_ascending(self) -> Branch:
        """The major loop's ascending branch (LookupError when there is none)."""
        return self._one("major-ascending")

    def major_descending(self) -> Branch:
        """The major loop's descending branch (LookupError when there is none)."""
        return self._one("major-descending")

    def ascending(self) -> tuple[Branch, ...]:
        """The ascending reversal curves (those leaving the major descending branch)."""
        return self.of_kind("ascending")

    def descending(self) -> tuple[Branch, ...]:
        """The descending reversal curves (those leaving the major ascending branch)."""
        return self.of_kind("descending")


# --------------------------------------------------------------------------------------------
# Cleaning


def _isotonic(y: np.ndarray) -> np.ndarray:
    """Least-squares non-decreasing fit of y (pool-adjacent-violators)."""
    vals: list[float] = []
    wts: list[int] = []
    for v in y:
        vals.append(float(v))
        wts.append(1)
        while len(vals) > 1 and vals[-2] > vals[-1]:
            w = wts[-2] + wts[-1]
            vals[-2] = (vals[-2] * wts[-2] + vals[-1] * wts[-1]) / w
            wts[-2] = w
            vals.pop()
            wts.pop()
    return np.repeat(vals, wts)


def clean_branch(name, kind, h, b, rows=None, *, b_tol=0.02, source="data"):
    """Clean one curve, deterministically; returns ``(Branch, CurveReport)``.

    Steps, in order: drop non-finite points; sort (ascending kinds by increasing H, ties by
    increasing B; descending kinds by decreasing H, ties by decreasing B; the sort is stable);
    merge exact duplicates (same H and B; the first row is kept); then drop the points that break
    the monotonicity of B beyond the tolerance: B is fitted by the least-squares monotone
    (isotonic) sequence along the traversal, the point farthest from that fit is dropped if it is
    off by more than ``b_tol`` times the branch's B range, and the fit is repeated until no point
    is. Small wiggles within the tolerance are kept (the fitter sees them as noise).

    Args:
        name, kind: the curve's name and kind (one of :data:`KINDS`).
        h, b: the points, in any unit (the report quotes them in that unit).
        rows: the file row of every point, for the report (None: no rows).
        b_tol: monotonicity tolerance, a fraction of the branch's B range.
        source: the file name, for error messages.

    Raises:
        LoopFileError: fewer than :data:`MIN_POINTS` points remain.
    """
    h = np.asarray(h, dtype=float)
    b = np.asarray(b, dtype=float)
    rows = [None] * len(h) if rows is None else list(rows)
    n_in = len(h)
    dropped: list[Dropped] = []

    finite = np.isfinite(h) & np.isfinite(b)
    for i in np.flatnonzero(~finite):
        dropped.append(Dropped(rows[i], float(h[i]), float(b[i]), "non-finite"))
    idx = np.flatnonzero(finite)

    sign = 1.0 if kind in ASCENDING_KINDS else -1.0
    order = np.lexsort((sign * b[idx], sign * h[idx]))  # last key is primary; lexsort is stable
    idx = idx[order]

    keep = []
    for i in idx:
        if keep and h[i] == h[keep[-1]] and b[i] == b[keep[-1]]:
            dropped.append(Dropped(rows[i], float(h[i]), float(b[i]),
                                   f"duplicate: of row {rows[keep[-1]]}"))
        else:
            keep.append(i)
    idx = np.array(keep, dtype=int)

    if len(idx) >= MIN_POINTS:
        while True:
            y = sign * b[idx]
            tol = b_tol * float(np.ptp(y))
            off = np.abs(y - _isotonic(y))
            j = int(np.argmax(off))
            if tol <= 0 or off[j] <= tol:
                break
            i = idx[j]
            dropped.append(Dropped(rows[i], float(h[i]), float(b[i]),
                                   f"non-monotonic: B is {off[j]:.4g} off the monotone fit "
                                   f"(tolerance {tol:.4g})"))
            idx = np.delete(idx, j)

    if len(idx) < MIN_POINTS:
        raise LoopFileError(f"{source}: curve {name!r} has {len(idx)} usable points "
                            f"(fewer than {MIN_POINTS}) after cleaning")
    branch = Branch(name, kind, h[idx].copy(), b[idx].copy())
    return branch, CurveReport(name, kind, n_in, len(idx), tuple(dropped))


def _loopset(curves, source, h_unit, b_unit, b_tol) -> LoopSet:
    """curves: list of (name, kind, h, b, rows) in file units -> cleaned LoopSet in Oe, G."""
    majors = {}
    for name, kind, *_ in curves:
        if kind.startswith("major-"):
            if kind in majors:
                raise LoopFileError(f"{source}: curves {majors[kind]!r} and {name!r} are both "
                                    f"{kind} (at most one of each major branch)")
            majors[kind] = name
    branches, reports = [], []
    for name, kind, h, b, rows in curves:
        h_oe = units.h_to_oe(np.asarray(h, dtype=float), h_unit)
        b_g = units.b_to_g(np.asarray(b, dtype=float), b_unit)
        branch, rep = clean_branch(name, kind, h_oe, b_g, rows, b_tol=b_tol, source=source)
        branches.append(branch)
        reports.append(rep)
    order = sorted(range(len(branches)), key=lambda k: KINDS.index(branches[k].kind))
    return LoopSet(tuple(branches[k] for k in order), source,
                   CleaningReport(tuple(reports[k] for k in order)))


# --------------------------------------------------------------------------------------------
# Shared file helpers


def _read_text(path) -> tuple[str, str]:
    name = str(path)
    text = read_text_file(path, LoopFileError)
    if not text.strip():
        raise LoopFileError(f"{name}: empty file")
    return name, text


def _number(cell: str, name: str, where: str) -> float:
    try:
        return float(cell)
    except ValueError:
        raise LoopFileError(f"{name}: {where}: non-numeric cell {cell!r}") from None


def _check_units(name, h_unit, b_unit):
    if h_unit not in units.H_UNITS_TO_OE:
        raise LoopFileError(f"{name}: unknown H unit {h_unit!r}: expected one of "
                            + ", ".join(repr(u) for u in units.H_UNITS_TO_OE))
    if b_unit not in units.B_UNITS_TO_G:
        raise LoopFileError(f"{name}: unknown B unit {b_unit!r}: expected one of "
                            + ", ".join(repr(u) for u in units.B_UNITS_TO_G))


# --------------------------------------------------------------------------------------------
# 1. Long CSV

_UNITS_LINE = re.compile(r"^#\s*units\s*:(.*)$", re.IGNORECASE)
_UNIT_ITEM = re.compile(r"^\s*([HB])\s*=\s*(\S+?)\s*$", re.IGNORECASE)


def read_long_csv(path: str | os.PathLike, *, h_unit: str | None = None,
                  b_unit: str | None = None, b_tol: float = 0.02) -> LoopSet:
    """Read a long CSV of B-H points (columns ``curve, kind, H, B``), cleaned, in Oe and G.

    The units come from the arguments or from a comment line ``# units: H=Oe, B=kG`` (H "Oe" or
    "A/m"; B "G", "kG" or "T"); either may give them, and where both do they must agree.
    ``nan``/``inf`` cells are read and then dropped by cleaning (and reported); any other
    non-numeric cell is an error. ``b_tol``: see :func:`clean_branch`.

    Raises:
        LoopFileError: empty file, missing column, unknown kind, non-numeric cell, a curve with
            two kinds, two curves of the same major kind, a curve with fewer than 3 points,
            units missing, unknown or in conflict.
    """
    name, text = _read_text(path)
    file_units: dict[str, tuple[str, int]] = {}
    header = None
    points: dict[str, list] = {}
    kinds: dict[str, str] = {}
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            m = _UNITS_LINE.match(stripped)
            if m:
                for item in m.group(1).split(","):
                    mi = _UNIT_ITEM.match(item)
                    if not mi:
                        raise LoopFileError(f"{name}: line {lineno}: cannot read units item "
                                            f"{item.strip()!r} (expected like 'H=Oe, B=kG')")
                    file_units[mi.group(1).upper()] = (mi.group(2), lineno)
            continue
        cells = [c.strip() for c in next(csv.reader([line]))]
        if header is None:
            lower = [c.lower() for c in cells]
            for col in ("curve", "kind", "h", "b"):
                if col not in lower:
                    raise LoopFileError(f"{name}: line {lineno}: missing column "
                                        f"{col if len(col) > 1 else col.upper()!r} in header "
                                        f"{line.strip()!r} (expected curve, kind, H, B)")
            header = {col: lower.index(col) for col in ("curve", "kind", "h", "b")}
            width = len(cells)
            continue
        if len(cells) < width:
            raise LoopFileError(f"{name}: line {lineno}: {len(cells)} cells, header has {width}")
        curve = cells[header["curve"]]
        kind = cells[header["kind"]].lower()
        if kind not in KINDS:
            raise LoopFileError(f"{name}: line {lineno}: unknown kind {cells[header['kind']]!r} "
                                f"(expected one of {', '.join(KINDS)})")
        if kinds.setdefault(curve, kind) != kind:
            raise LoopFileError(f"{name}: line {lineno}: curve {curve!r} is {kind} here but "
                                f"{kinds[curve]} earlier")
        h = _number(cells[header["h"]], name, f"line {lineno}, column H")
        b = _number(cells[header["b"]], name, f"line {lineno}, column B")
        points.setdefault(curve, []).append((h, b, lineno))
    if header is None:
        raise LoopFileError(f"{name}: empty file (no header row)")
    if not points:
        raise LoopFileError(f"{name}: empty file (a header but no data rows)")

    resolved = []
    for q, arg in (("H", h_unit), ("B", b_unit)):
        fu = file_units.get(q)
        if arg is None and fu is None:
            raise LoopFileError(f"{name}: units of {q} not given (pass {q.lower()}_unit= or add "
                                "a line '# units: H=Oe, B=G')")
        if arg is not None and fu is not None and arg != fu[0]:
            raise LoopFileError(f"{name}: line {fu[1]}: unit conflict: the file says {q}={fu[0]}"
                                f" but {q.lower()}_unit={arg!r} was passed")
        resolved.append(arg if arg is not None else fu[0])
    _check_units(name, *resolved)

    curves = []
    for curve, pts in points.items():
        arr = np.array([(p[0], p[1]) for p in pts])
        curves.append((curve, kinds[curve], arr[:, 0], arr[:, 1], [p[2] for p in pts]))
    return _loopset(curves, name, resolved[0], resolved[1], b_tol)


# --------------------------------------------------------------------------------------------
# 2. WebPlotDigitizer


def classify_name(dataset: str) -> str | None:
    """The kind a WebPlotDigitizer dataset name tells, or None when it tells none.

    Rule (case-insensitive; ``-`` and ``_`` count as spaces): the name's words must contain
    exactly one direction word, ``ascending``/``asc`` or ``descending``/``desc``. With the word
    ``major`` as well the kind is ``major-ascending``/``major-descending``; otherwise it is a
    reversal curve, ``ascending``/``descending``. Every other word (numbers, ``minor``,
    ``reversal``, ``curve``, ``branch``, ...) is a free label, except that ``major`` together with
    ``minor`` is contradictory (None). Examples: "major ascending", "Major-Descending",
    "ascending 3", "descending minor 1".
    """
    words = re.sub(r"[-_]", " ", dataset.lower()).split()
    up = sum(w in ("ascending", "asc") for w in words)
    down = sum(w in ("descending", "desc") for w in words)
    if up + down != 1 or ("major" in words and "minor" in words):
        return None
    direction = "ascending" if up else "descending"
    return f"major-{direction}" if "major" in words else direction


def read_wpd_csv(path: str | os.PathLike, *, h_unit: str, b_unit: str,
                 b_tol: float = 0.02) -> LoopSet:
    """Read WebPlotDigitizer's multi-dataset CSV export, cleaned, in Oe and G.

    Row 1: dataset names, one every two columns (the second cell of each pair blank); row 2:
    ``X,Y`` for every dataset; then the numbers, blank cells where a dataset is shorter. X is H
    (in ``h_unit``), Y is B (in ``b_unit``). The kind of each dataset is read from its name by
    :func:`classify_name`. The report's row numbers are the file's rows (1-based).

    Raises:
        LoopFileError: empty file, wrong second row, a name that cannot be classified, a
            non-numeric cell, an X without its Y, a dataset with fewer than 3 points, two major
            branches of the same kind, unknown units.
    """
    name, text = _read_text(path)
    _check_units(name, h_unit, b_unit)
    rows = list(csv.reader(io.StringIO(text)))
    rows = [[c.strip() for c in r] for r in rows]
    if len(rows) < 2:
        raise LoopFileError(f"{name}: row 2: missing (expected dataset names, then X,Y pairs)")
    width = max(len(r) for r in rows)
    while width > 0 and all(len(r) < width or not r[width - 1] for r in rows):
        width -= 1  # trailing empty columns
    rows = [r + [""] * (width - len(r)) for r in rows]
    if width == 0 or width % 2:
        raise LoopFileError(f"{name}: row 1: {width} columns, expected pairs of X,Y")
    n_sets = width // 2
    for k in range(n_sets):
        x, y = rows[1][2 * k], rows[1][2 * k + 1]
        if x.upper() != "X" or y.upper() != "Y":
            raise LoopFileError(f"{name}: row 2, columns {2 * k + 1}-{2 * k + 2}: expected "
                                f"'X,Y', found {x!r},{y!r}")
    curves = []
    for k in range(n_sets):
        ds = rows[0][2 * k]
        if not ds:
            raise LoopFileError(f"{name}: row 1, column {2 * k + 1}: dataset name is blank")
        kind = classify_name(ds)
        if kind is None:
            raise LoopFileError(f"{name}: row 1, column {2 * k + 1}: cannot tell the kind of "
                                f"dataset {ds!r} (name it like 'major ascending', "
                                "'ascending 3', 'descending minor 1')")
        hs, bs, rr = [], [], []
        for rowno, r in enumerate(rows[2:], start=3):
            x, y = r[2 * k], r[2 * k + 1]
            if not x and not y:
                continue
            if not x or not y:
                raise LoopFileError(f"{name}: row {rowno}, dataset {ds!r}: "
                                    f"{'X' if x else 'Y'} given but {'Y' if x else 'X'} blank")
            hs.append(_number(x, name, f"row {rowno}, dataset {ds!r}"))
            bs.append(_number(y, name, f"row {rowno}, dataset {ds!r}"))
            rr.append(rowno)
        if len(hs) < MIN_POINTS:
            raise LoopFileError(f"{name}: dataset {ds!r} has {len(hs)} points "
                                f"(fewer than {MIN_POINTS})")
        curves.append((ds, kind, hs, bs, rr))
    return _loopset(curves, name, h_unit, b_unit, b_tol)


# --------------------------------------------------------------------------------------------
# 3. Test-rig recordings


@dataclasses.dataclass(frozen=True)
class RigLoop:
    """One rig recording turned into a cycle-averaged B-H loop.

    ``h_oe``, ``b_g``: the folded cycle, one value per phase bin, starting at the phase where
    the drive's fundamental is at its minimum (the start of the ascending branch), so the cycle
    runs ascending, then descending. H in Oe. B in G is ``B_total - air_flux * mu0 H`` where
    B_total = (pickup flux) / (N2 pi r^2) is the flux density averaged over the area pi r^2
    (the rod's cross-section when r is the rod's radius), with the integration constant chosen
    so that B averages to zero over the cycle (a symmetric loop).

    Attributes beside the loop: the drive ``frequency_hz`` used, ``n_cycles`` whole cycles
    averaged, ``pickup_sign`` used, ``air_flux`` subtracted, the fitted integration drift
    ``drift_g_per_s`` (before its removal), and ``closure``: |B(end) - B(start)| of the folded
    cycle as a fraction of its B range.
    """

    source: str
    h_oe: np.ndarray
    b_g: np.ndarray
    i_max: int
    frequency_hz: float
    n_cycles: int
    pickup_sign: int
    air_flux: float
    drift_g_per_s: float
    closure: float

    @property
    def ascending_branch(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, B) from the minimum to the maximum of the drive."""
        s = slice(0, self.i_max + 1)
        return self.h_oe[s], self.b_g[s]

    @property
    def descending_branch(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, B) from the maximum back to the minimum of the drive (the first bin closes it)."""
        idx = np.r_[self.i_max:len(self.h_oe), 0]
        return self.h_oe[idx], self.b_g[idx]

    @property
    def h_amplitude_oe(self) -> float:
        return 0.5 * float(np.ptp(self.h_oe))

    def _zero(self, x, y) -> float:
        """x where y crosses zero along a branch (linear interpolation, first crossing)."""
        s = np.flatnonzero(np.sign(y[:-1]) != np.sign(y[1:]))
        if not len(s):
            return math.nan
        i = s[0]
        return float(x[i] - y[i] * (x[i + 1] - x[i]) / (y[i + 1] - y[i]))

    @property
    def coercivity_oe(self) -> float:
        """Half the H width of the loop at B = 0 (positive for a dissipative loop), Oe."""
        return 0.5 * (self._zero(*self.ascending_branch) - self._zero(*self.descending_branch))

    @property
    def remanence_g(self) -> float:
        """Half the B height of the loop at H = 0 (positive for a dissipative loop), G."""
        b_desc = self._zero(*self.descending_branch[::-1])
        b_asc = self._zero(*self.ascending_branch[::-1])
        return 0.5 * (b_desc - b_asc)

    @property
    def area_g_oe(self) -> float:
        """The loop integral of H dB over the cycle, G Oe (positive when dissipative; divide by
        4 pi for erg/cm^3, multiply by 1e-4 * 1000 / (4 pi) for J/m^3)."""
        h = np.r_[self.h_oe, self.h_oe[0]]
        b = np.r_[self.b_g, self.b_g[0]]
        return float(np.sum(0.5 * (h[1:] + h[:-1]) * np.diff(b)))

    def loopset(self, *, b_tol: float = 0.02, name: str = "rig") -> LoopSet:
        """The two branches as a cleaned :class:`LoopSet` (major-ascending, major-descending)."""
        (ha, ba), (hd, bd) = self.ascending_branch, self.descending_branch
        curves = [(f"{name} ascending", "major-ascending", ha, ba, None),
                  (f"{name} descending", "major-descending", hd, bd, None)]
        return _loopset(curves, self.source, "Oe", "G", b_tol)


def usst_rx_ohm(path: str | os.PathLike) -> float:
    """Rx of the USST-RADSAT recording at ``path``, by its folder's name (:data:`USST_RX_OHM`)."""
    folder = Path(path).parent.name
    try:
        return USST_RX_OHM[folder]
    except KeyError:
        raise LoopFileError(f"{path}: Rx of folder {folder!r} unknown: pass rx_ohm=") from None


def _sine_fit_residual(t, x, f):
    w = 2 * math.pi * f
    a = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(a, x, rcond=None)
    return float(np.sum((a @ coef - x) ** 2)), coef


def estimate_frequency(t: np.ndarray, x: np.ndarray) -> float:
    """The frequency (Hz) of the sinusoid in ``x(t)``: the peak of a zero-padded FFT, refined by
    a least-squares sine fit (golden-section search on the frequency). Works on records holding
    about one cycle, where FFT bins alone are too coarse."""
    dt = float(np.median(np.diff(t)))
    x = x - x.mean()
    n = len(x)
    nfft = 16 * int(2 ** math.ceil(math.log2(n)))
    spec = np.abs(np.fft.rfft(x * np.hanning(n), nfft))
    freqs = np.fft.rfftfreq(nfft, dt)
    f0 = freqs[1 + int(np.argmax(spec[1:]))]
    span = t[-1] - t[0] + dt
    lo, hi = max(f0 - 1.0 / span, 0.25 * f0), f0 + 1.0 / span
    g = (math.sqrt(5) - 1) / 2
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = _sine_fit_residual(t, x, c)[0], _sine_fit_residual(t, x, d)[0]
    for _ in range(60):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = _sine_fit_residual(t, x, c)[0]
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = _sine_fit_residual(t, x, d)[0]
    return 0.5 * (lo + hi)


def single_sample_outliers(v: np.ndarray, factor: float = OUTLIER_FACTOR) -> list[tuple[int, float]]:
    """Single-sample outliers of a uniformly sampled signal ``v`` (any unit): ``(index, score)``
    pairs, worst first.

    A sample's deviation is its distance from the line through its two neighbours (at the ends,
    from the line through the next two samples, extrapolated); its score is that deviation over
    a robust standard deviation of the sample-to-sample differences, 1.4826 times their median
    absolute deviation (at least the smallest non-zero difference, the quantisation step). A
    sample scoring above ``factor`` is an outlier; it is then replaced by its line and the search
    repeated (at most ``len(v) // 10`` outliers), so two outliers side by side are both found. A
    smooth signal's deviation is a fraction of its sample-to-sample difference, and noise scores
    a few; a value many times the signal's step (a cell cut from ``-5.0E-03`` to ``-5.0``)
    scores hundreds.
    """
    v = np.array(v, dtype=float)
    if v.size < 5:
        return []
    d = np.diff(v)
    step = np.abs(d[d != 0])
    if not step.size:
        return []
    scale = max(1.4826 * float(np.median(np.abs(d - np.median(d)))), float(step.min()))
    found: list[tuple[int, float]] = []
    for _ in range(v.size // 10):
        line = np.empty_like(v)
        line[1:-1] = 0.5 * (v[:-2] + v[2:])
        line[0] = 2.0 * v[1] - v[2]
        line[-1] = 2.0 * v[-2] - v[-3]
        dev = np.abs(v - line)
        i = int(np.argmax(dev))
        if not dev[i] > factor * scale:
            break
        found.append((i, float(dev[i] / scale)))
        v[i] = line[i]
    return found


def read_rig_recording(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read one oscilloscope CSV of the rig: ``(t [s], V1 [V], V2 [V])``.

    Two header lines, ``x-axis,1,2`` and ``second,Volt,Volt``, then three numbers a row. A
    recording that stops early (rows with blank cells to the end of the file, as some scope
    exports do) is cut at the first blank row.

    Single-sample outliers of V1 or V2 (:func:`single_sample_outliers`, e.g. a last row cut from
    ``-5.0E-03`` to ``-5.0``, a thousand times the signal) are dropped, each with a
    :class:`LoopDataWarning` naming the line, the channel and the value: a first or last row is
    removed (the record is one sample shorter), an interior sample is replaced by linear
    interpolation between the nearest good samples (so the time step stays uniform). More than
    1 % of a channel's samples outlying is refused: the record is not one clean recording.

    Raises:
        LoopFileError: wrong header, non-numeric cell, numbers after blank rows, fewer than 3
            rows, time not increasing with a uniform step, more than 1 % outliers in a channel.
    """
    name, text = _read_text(path)
    lines = text.splitlines()
    expect = (["x-axis", "1", "2"], ["second", "volt", "volt"])
    for k in range(2):
        got = [c.strip().lower() for c in lines[k].split(",")] if k < len(lines) else []
        if got != expect[k]:
            raise LoopFileError(f"{name}: line {k + 1}: wrong header {lines[k] if k < len(lines) else ''!r}"
                                f" (expected {','.join(expect[k])!r}, case-insensitive)")
    data = []
    stopped_at = None
    for lineno, line in enumerate(lines[2:], start=3):
        cells = [c.strip() for c in line.split(",")]
        if not line.strip() or any(not c for c in cells):
            stopped_at = stopped_at or lineno
            continue
        if stopped_at is not None:
            raise LoopFileError(f"{name}: line {lineno}: numbers after the blank row at line "
                                f"{stopped_at}")
        if len(cells) != 3:
            raise LoopFileError(f"{name}: line {lineno}: {len(cells)} cells, expected 3")
        data.append([_number(c, name, f"line {lineno}") for c in cells])
    if len(data) < 3:
        raise LoopFileError(f"{name}: only {len(data)} rows of numbers: too short to contain a "
                            "whole cycle")
    arr = np.array(data)
    dt = np.diff(arr[:, 0])
    step = float(np.median(dt))
    if not (step > 0 and np.all(np.abs(dt - step) <= 0.01 * step)):
        raise LoopFileError(f"{name}: time column is not increasing with a uniform step")
    n = len(arr)
    drop = set()
    for ch in (1, 2):
        found = single_sample_outliers(arr[:, ch])
        if len(found) > 0.01 * n:
            raise LoopFileError(f"{name}: CH{ch}: {len(found)} single-sample outliers (more than "
                                f"1 % of {n} samples), the first at line {min(found)[0] + 3}: not "
                                "one clean recording")
        bad = sorted(i for i, _ in found)
        for i, score in found:
            drop.update({i} & {0, n - 1})
            warnings.warn(f"{name}: line {i + 3}, CH{ch}: {arr[i, ch]:g} V lies {score:.0f} times "
                          "the channel's typical sample-to-sample change off its neighbours (a cut "
                          "or corrupted number?): "
                          + ("row dropped" if i in (0, n - 1) else "replaced by the line between "
                             "its neighbours"), LoopDataWarning, stacklevel=2)
        if bad:
            good = np.setdiff1d(np.arange(n), bad)
            arr[bad, ch] = np.interp(bad, good, arr[good, ch])
    if drop:
        arr = np.delete(arr, sorted(drop), axis=0)
    return arr[:, 0], arr[:, 1], arr[:, 2]


def rig_loop(t, v1, v2, *, rx_ohm: float, turns_per_m: float = 1.0e4,
             pickup_turns: float = 2929.0, pickup_radius_m: float = 0.5e-3,
             frequency_hz: float | None = None, air_flux: float = 0.0,
             pickup_sign: int | str = "auto", detrend: bool = True, n_bins: int | None = None,
             source: str = "recording") -> RigLoop:
    """Turn one rig recording (t [s], V1, V2 [V]) into a cycle-averaged B-H loop.

    Physics: H = n V1 / Rx (A/m); B_total = sign / (N2 pi r^2) * integral V2 dt (T), with
    ``sign`` = -1 by Lenz's law when the pickup is wired as the rig's readme describes.

    Steps: (1) the drive frequency is ``frequency_hz`` or estimated from V1
    (:func:`estimate_frequency`); (2) the record is cut to its K whole cycles (a shortfall of
    up to 2 % of a period is accepted for records that hold one cycle); (3) the means of V1
    and of V2 over those cycles are removed (offsets); (4) V2 is integrated (trapezoids);
    (5) integration drift: a straight line fitted to the means of B over each cycle is
    subtracted (with one cycle only its mean) -- unlike a least-squares line through B itself,
    this leaves a periodic signal untouched. After step (3) the integral already returns to
    its start over the K cycles, so (5) only acts on drift that is uneven in time (an offset
    that changes during the record); it removes no curvature, and ``detrend=False`` skips it;
    (6) ``pickup_sign="auto"`` picks the sign that
    makes B rise with H (mu > 0, true of air and of any rod), an int forces it; (7)
    ``air_flux * mu0 H`` is subtracted from B (0: B_total as measured; 1: B_total - mu0 H, the
    intrinsic induction mu0 M when the pickup hugs the rod; a no-rod run gives the rig's own
    factor, :func:`air_flux_factor`); (8) H and B are averaged in ``n_bins`` phase bins of the
    drive period (default: one bin per sample of a period, at most 200) and the cycle is
    started at the minimum of the drive's fundamental. The ascending branch is where the
    fundamental of the cycle-averaged H rises, the descending where it falls.

    Raises:
        LoopFileError: V1 or V2 constant; the record does not hold a whole cycle; the loop's B
            amplitude less its H amplitude (B - mu0 H, G - Oe) exceeds
            :data:`B_SATURATION_MAX_G` (2.45 T), which no soft magnetic material reaches:
            swapped channels or a wrong calibration.
    """
    t, v1, v2 = (np.asarray(a, dtype=float) for a in (t, v1, v2))
    for ch, v, what in ((1, v1, "drive resistor voltage: no drive field"),
                        (2, v2, "pickup EMF: no flux-density swing")):
        if not np.ptp(v) > 0:
            raise LoopFileError(f"{source}: CH{ch} is constant at {v[0]:g} V (the {what})")
    dt = float(np.median(np.diff(t)))
    f = float(frequency_hz) if frequency_hz is not None else estimate_frequency(t, v1)
    period = 1.0 / f
    span = t[-1] - t[0] + dt
    k = math.floor(span / period + 0.02)
    if k < 1 or period < 4 * dt:
        raise LoopFileError(f"{source}: too short to contain a whole cycle ({span:.4g} s "
                            f"recorded, drive period {period:.4g} s)")
    m = (t - t[0]) < k * period - 0.5 * dt
    t, v1, v2 = t[m], v1[m], v2[m]
    rel = t - t[0]

    h_am = turns_per_m * (v1 - v1.mean()) / rx_ohm
    e = v2 - v2.mean()
    flux = np.concatenate([[0.0], np.cumsum(0.5 * (e[1:] + e[:-1]) * np.diff(t))])
    b_t = flux / (pickup_turns * math.pi * pickup_radius_m**2)

    cyc = np.minimum((rel / period).astype(int), k - 1)
    means = np.array([b_t[cyc == j].mean() for j in range(k)])
    centres = np.array([rel[cyc == j].mean() for j in range(k)])
    slope = np.polyfit(centres, means, 1)[0] if k >= 2 else 0.0
    if detrend:
        b_t = b_t - slope * rel
    b_t = b_t - b_t.mean()

    if pickup_sign == "auto":
        sign = 1 if np.dot(h_am - h_am.mean(), b_t) >= 0 else -1
    elif pickup_sign in (1, -1):
        sign = int(pickup_sign)
    else:
        raise ValueError(f"pickup_sign must be 'auto', 1 or -1, not {pickup_sign!r}")
    b_t = sign * b_t - air_flux * MU0 * h_am
    # drift in G/s, as B reads after the sign choice (the drift removed when detrend is True)
    drift = float(units.b_to_g(sign * slope, "T"))

    per_cycle = round(period / dt)
    nb = n_bins or max(8, min(200, per_cycle))
    phase = (rel / period) % 1.0
    bins = np.minimum((phase * nb).astype(int), nb - 1)
    count = np.bincount(bins, minlength=nb)
    ok = count > 0
    h_f = np.bincount(bins, h_am, nb)[ok] / count[ok]
    b_f = np.bincount(bins, b_t, nb)[ok] / count[ok]
    ph = (np.arange(nb)[ok] + 0.5) / nb

    # fundamental of the folded H: H ~ c + a cos(2 pi ph) + b sin(2 pi ph) = c + R cos(2 pi (ph - ph0))
    a = 2 * np.mean(h_f * np.cos(2 * np.pi * ph))
    b = 2 * np.mean(h_f * np.sin(2 * np.pi * ph))
    ph0 = math.atan2(b, a) / (2 * math.pi)  # phase of the maximum
    ph_min = (ph0 + 0.5) % 1.0
    rot = (ph - ph_min) % 1.0
    order = np.argsort(rot, kind="stable")
    h_f, b_f, rot = h_f[order], b_f[order], rot[order]
    i_max = int(np.searchsorted(rot, 0.5))
    i_max = min(max(i_max, 1), len(rot) - 2)
    if abs(rot[i_max - 1] - 0.5) < abs(rot[i_max] - 0.5):
        i_max -= 1

    h_oe = units.h_to_oe(h_f, "A/m")
    b_g = units.b_to_g(b_f, "T")
    b_amp, h_amp = 0.5 * float(np.ptp(b_g)), 0.5 * float(np.ptp(h_oe))
    if b_amp - h_amp > B_SATURATION_MAX_G:
        raise LoopFileError(f"{source}: B swings by +-{b_amp / 1e4:.4g} T at an H amplitude of "
                            f"{h_amp:.4g} Oe, beyond the saturation of any soft magnetic material "
                            f"({B_SATURATION_MAX_G / 1e4:.2f} T, iron-cobalt): are CH1 (drive "
                            "resistor voltage) and CH2 (pickup EMF) swapped, or Rx, the pickup's "
                            "turns or radius wrong?")
    closure = float(abs(b_g[-1] - b_g[0]) / np.ptp(b_g)) if np.ptp(b_g) > 0 else 0.0
    return RigLoop(source, h_oe, b_g, i_max, f, k, sign, float(air_flux), drift, closure)


def read_rig_csv(path: str | os.PathLike, *, rx_ohm: float | None = None, **kwargs) -> RigLoop:
    """Read one USST-RADSAT rig recording and turn it into a loop (:func:`rig_loop`).

    ``rx_ohm`` defaults to the folder's series resistor (:func:`usst_rx_ohm`); the other
    defaults are the rig's readme: n = 1900 turns / 0.19 m = 1e4 /m, N2 = 2929, r = 0.5 mm. Use
    ``read_rig_csv(...).loopset()`` for the branches as a :class:`LoopSet`.
    """
    t, v1, v2 = read_rig_recording(path)
    if rx_ohm is None:
        rx_ohm = usst_rx_ohm(path)
    return rig_loop(t, v1, v2, rx_ohm=rx_ohm, source=str(path), **kwargs)


def air_flux_factor(no_rod: RigLoop) -> float:
    """The multiple of mu0 H that a no-rod loop's B is: its least-squares slope dB/d(mu0 H).
    1 when the pickup's area is pi r^2; larger when the pickup coil encloses air beside the rod.
    Pass it as ``air_flux=`` (built with ``air_flux=0``) to remove the air flux from rod runs."""
    h_t = MU0 * units.h_from_oe(no_rod.h_oe, "A/m")
    b_t = units.b_from_g(no_rod.b_g, "T")
    h_t = h_t - h_t.mean()
    return float(np.dot(h_t, b_t - b_t.mean()) / np.dot(h_t, h_t)) + no_rod.air_flux
