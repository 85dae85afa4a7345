"""Readers of measured B-H loops: a long CSV and WebPlotDigitizer's multi-dataset export,
with deterministic cleaning and a report of what was dropped (rig recordings: :mod:`fitting.rig`).

Every reader returns H in **oersted** and B in **gauss** (the units hystjax works in); files may
use other units, converted with :mod:`hystjax.units`. Nothing is written by the readers.

Branch kinds (the ``kind`` of a :class:`Branch`):

- ``major-ascending``: the major loop's branch traced with H increasing (-H_tip to +H_tip);
- ``major-descending``: the major loop's branch traced with H decreasing;
- ``ascending``: a reversal curve that leaves the major *descending* branch with H increasing
  (GE 1964, section 4.3.1: the reference curves 2..K);
- ``descending``: a reversal curve that leaves the major *ascending* branch with H decreasing;
- ``cycle``: one period of a steady loop under a periodic drive (a minor or major loop measured
  after the drive has cycled long enough to repeat itself), its points in time order.

Along every branch B must not fall as it is traversed: ascending kinds are sorted by
increasing H, descending kinds by decreasing H (see :func:`clean_branch`). A cycle keeps its
time order, starting at its smallest H: it must rise once to its largest H and fall once back.

File formats:

1. Long CSV (:func:`read_long_csv`): a header row naming the columns ``curve, kind, H, B`` (in
   any order, case-insensitive; other columns are ignored), one point per row. Lines starting
   with ``#`` are comments; one of them may give the units, ``# units: H=Oe, B=kG``.
2. WebPlotDigitizer "export all datasets" CSV (:func:`read_wpd_csv`): row 1 the dataset names,
   each spanning two columns (the second cell blank), row 2 ``X,Y`` for every dataset, then
   numbers, with blank cells where a dataset is shorter. The kind is read from the dataset's
   name (see :func:`classify_name`).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import os
import re

import numpy as np

from hystjax import units
from hystjax.textfiles import InputFileError, read_text_file

#: The branch kinds, in the order a LoopSet lists them.
KINDS = ("major-ascending", "major-descending", "ascending", "descending", "cycle")
#: Kinds traversed with H increasing.
ASCENDING_KINDS = ("major-ascending", "ascending")
#: Fewest points a branch may have (after cleaning).
MIN_POINTS = 3
#: Largest intrinsic induction B - mu0 H (G) of any soft magnetic material: the saturation of
#: iron-cobalt (about 35 % Co, Permendur-type alloys), 2.45 T; every other soft magnetic material
#: saturates lower (iron 2.15 T, 48 % Ni-Fe 1.6 T, 80 % Ni-Fe 0.8 T). Measured loops whose tip
#: lies above it are refused: the units, the calibration or the channel assignment is wrong.
B_SATURATION_MAX_G = 24500.0


class LoopFileError(InputFileError):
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
    increasing H, descending kinds by decreasing H, a cycle in time order from its smallest
    H)."""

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

    def cycles(self) -> tuple[Branch, ...]:
        """The steady loops (one period each, in time order)."""
        return self.of_kind("cycle")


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

    A ``cycle`` is cleaned by :func:`_clean_cycle` instead.

    Raises:
        LoopFileError: fewer than :data:`MIN_POINTS` points remain.
    """
    if kind == "cycle":
        return _clean_cycle(name, h, b, rows, h_tol=b_tol, source=source)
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


def _clean_cycle(name, h, b, rows=None, *, h_tol=0.02, source="data"):
    """Clean one period of a steady loop, deterministically; returns ``(Branch, CurveReport)``.

    Steps: drop non-finite points; merge consecutive exact duplicates (the first row is kept);
    start the period at its first point of smallest H, keeping the time order. The drive must
    then rise once to its largest H and fall once back: an H that turns back by more than
    ``h_tol`` times the cycle's H range on the way up or down is refused, since the model
    replays the path as given and every turn is a reversal of the drive.

    Raises:
        LoopFileError: fewer than :data:`MIN_POINTS` points remain, or H turns more than twice.
    """
    h = np.asarray(h, dtype=float)
    b = np.asarray(b, dtype=float)
    rows = [None] * len(h) if rows is None else list(rows)
    n_in = len(h)
    dropped: list[Dropped] = []
    keep = []
    for i in range(n_in):
        if not (np.isfinite(h[i]) and np.isfinite(b[i])):
            dropped.append(Dropped(rows[i], float(h[i]), float(b[i]), "non-finite"))
        elif keep and h[i] == h[keep[-1]] and b[i] == b[keep[-1]]:
            dropped.append(Dropped(rows[i], float(h[i]), float(b[i]),
                                   f"duplicate: of row {rows[keep[-1]]}"))
        else:
            keep.append(i)
    if len(keep) < MIN_POINTS:
        raise LoopFileError(f"{source}: curve {name!r} has {len(keep)} usable points "
                            f"(fewer than {MIN_POINTS}) after cleaning")
    idx = np.asarray(keep, dtype=int)
    idx = np.roll(idx, -int(np.argmin(h[idx])))
    hc = h[idx]
    top = int(np.argmax(hc))
    tol = h_tol * float(np.ptp(hc))
    for part, sign in ((np.arange(top + 1), 1.0), (np.arange(top, hc.size), -1.0)):
        y = sign * hc[part]
        off = np.abs(y - _isotonic(y))
        j = int(np.argmax(off))
        if off[j] > tol:
            i = idx[part[j]]
            where = f"row {rows[i]}" if rows[i] is not None else f"H {h[i]:.4g}"
            raise LoopFileError(
                f"{source}: curve {name!r} (cycle): H turns back at {where} by {off[j]:.4g} "
                f"(tolerance {tol:.4g}); a cycle must rise once from its smallest H to its "
                "largest and fall once back, in time order")
    branch = Branch(name, "cycle", h[idx].copy(), b[idx].copy())
    return branch, CurveReport(name, "cycle", n_in, len(idx), tuple(dropped))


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
    ``minor`` is contradictory (None). A name with the word ``cycle`` and no direction word (nor
    ``major``) is a steady loop, ``cycle``. Examples: "major ascending", "Major-Descending",
    "ascending 3", "descending minor 1", "cycle 0.1 Oe".
    """
    words = re.sub(r"[-_]", " ", dataset.lower()).split()
    up = sum(w in ("ascending", "asc") for w in words)
    down = sum(w in ("descending", "desc") for w in words)
    if "cycle" in words and up + down == 0 and "major" not in words:
        return "cycle"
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
                                "'ascending 3', 'descending minor 1', 'cycle 1')")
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
