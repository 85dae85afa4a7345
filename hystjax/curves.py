"""Reference B-H curves: the table that drives the HYSTOR curve tracing, and its JSON file format.

GE report (1964), section 4.3.1.2: every reference curve is a polynomial in the *translated*
field X = H - H_begin >= 0 (eq. 2 of section 4.3.1, written there as B = sum_j A_j H^(j-1)),
written as an ascending curve; its constant term a0 is the curve's beginning flux density. The
table is ordered by a0. Curve 1 is the ascending branch of the major loop, which begins at the
negative tip (-H_tip, -B_tip); the last curve is a horizontal line above all others.

Inside hystjax a table is always held in oersted and gauss: ``coefficients[k, j]`` is in
G / Oe**j, ``h_tip`` in Oe, ``b_tip`` in G. Files may be written in other units ("Oe" or "A/m"
for H; "G", "kG" or "T" for B) and are converted on reading and writing.

The file format, ``hystjax-reference-curves/1``::

    {"format": "hystjax-reference-curves/1",
     "units": {"H": "Oe", "B": "G"},
     "tip": {"H": 0.5924, "B": 9200.0},
     "coefficients": [[a0, a1, a2, a3, a4, a5, a6, a7], ...],
     "provenance": "free text: where these numbers came from"}

The argument X of every polynomial is in the file's H unit, B in the file's B unit.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _pytree, units
from .textfiles import InputFileError, read_text_file, write_text_atomic  # noqa: F401  (write_text_atomic: public here)

FORMAT_TAG = "hystjax-reference-curves/1"
MIN_CURVES = 3


class CurvesFileError(InputFileError):
    """A reference-curve file or table that cannot be used; the message is one line that names
    the file and the field at fault."""


@_pytree.dataclass
class ReferenceCurves:
    """A table of reference curves (GE report section 4.3.1), in oersted and gauss.

    All three fields are arrays, so a table can be differentiated, vmapped and fitted.

    Attributes:
        coefficients: shape (K, D+1). Row k holds the ascending polynomial coefficients
            a0..aD of reference curve k+1 in the translated field X (Oe); ``a0`` in G,
            ``a_j`` in G/Oe**j. Rows ordered by a0 (strictly increasing).
        h_tip: field at the positive tip of the major loop, Oe (> 0).
        b_tip: flux density at the positive tip of the major loop, G (> 0).
    """

    coefficients: jax.Array
    h_tip: jax.Array
    b_tip: jax.Array

    @classmethod
    def create(cls, coefficients, h_tip, b_tip, *, source: str = "table") -> "ReferenceCurves":
        """Validate plain numbers and build a table.

        Args:
            coefficients: (K, D+1) nested sequence or array; row k is curve k+1, a0 in G and
                a_j in G/Oe**j.
            h_tip: tip field, Oe.
            b_tip: tip flux density, G.
            source: name used in error messages (a file name, say).

        Raises:
            CurvesFileError: one-line message naming what is wrong.
        """
        rows = _rows_as_floats(coefficients, source)
        h_tip_f = _positive_float(h_tip, source, "tip.H")
        b_tip_f = _positive_float(b_tip, source, "tip.B")
        _validate_rows(rows, b_tip_f, source)
        return cls(
            coefficients=jnp.asarray(np.asarray(rows, dtype=np.float64)),
            h_tip=jnp.asarray(np.float64(h_tip_f)),
            b_tip=jnp.asarray(np.float64(b_tip_f)),
        )

    @property
    def num_curves(self) -> int:
        """Number of reference curves K (static)."""
        return self.coefficients.shape[-2]

    @property
    def degree(self) -> int:
        """Polynomial degree D (static; 7 in the report)."""
        return self.coefficients.shape[-1] - 1

    def evaluate(self, curve_index, x_oe):
        """Flux density (G) of reference curve ``curve_index`` (0-based) at translated field
        ``x_oe`` (Oe), eq. (2) of section 4.3.1."""
        return polyval(self.coefficients[curve_index], x_oe)


def polyval(coefficients, x):
    """Evaluate sum_j coefficients[..., j] * x**j by Horner's rule (ascending coefficients)."""
    coefficients = jnp.asarray(coefficients)
    result = coefficients[..., -1] * jnp.ones_like(x)
    for j in range(coefficients.shape[-1] - 2, -1, -1):
        result = result * x + coefficients[..., j]
    return result


class CurvesFile(NamedTuple):
    """What a reference-curve file holds: the table (converted to Oe and G), the units the file
    was written in, and its provenance text."""

    curves: ReferenceCurves
    h_unit: str
    b_unit: str
    provenance: str


# ----------------------------------------------------------------------------------------------
# Reading and writing


def read_curves_file(path: str | os.PathLike) -> CurvesFile:
    """Read and validate a ``hystjax-reference-curves/1`` JSON file.

    Returns the table in Oe and G with the file's own units and provenance.

    Raises:
        CurvesFileError: one-line message naming the file and the field at fault (wrong format
            tag, unknown units, rows of unequal length, rows not ordered by a0, non-finite
            numbers, fewer than 3 curves, curve 1 not starting at -B_tip, ...).
    """
    name = str(path)
    text = read_text_file(path, CurvesFileError, bom=False)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CurvesFileError(
            f"{name}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from None
    return curves_from_document(doc, source=name)


def load_curves(path: str | os.PathLike) -> ReferenceCurves:
    """Read a reference-curve JSON file and return the table in Oe and G (see
    :func:`read_curves_file`)."""
    return read_curves_file(path).curves


def curves_from_document(doc: Any, *, source: str = "document") -> CurvesFile:
    """Validate an already-parsed JSON document (a dict) and convert it to Oe and G."""
    if not isinstance(doc, dict):
        raise CurvesFileError(f"{source}: expected a JSON object at the top level")
    fmt = doc.get("format")
    if fmt != FORMAT_TAG:
        raise CurvesFileError(f"{source}: field 'format' is {fmt!r}, expected {FORMAT_TAG!r}")
    unit_doc = doc.get("units")
    if not isinstance(unit_doc, dict):
        raise CurvesFileError(f"{source}: field 'units' must be an object like {{\"H\": \"Oe\", \"B\": \"G\"}}")
    h_unit, b_unit = unit_doc.get("H"), unit_doc.get("B")
    if not isinstance(h_unit, str) or h_unit not in units.H_UNITS_TO_OE:
        raise CurvesFileError(
            f"{source}: field 'units.H' is {h_unit!r}: expected one of "
            + ", ".join(repr(u) for u in units.H_UNITS_TO_OE)
        )
    if not isinstance(b_unit, str) or b_unit not in units.B_UNITS_TO_G:
        raise CurvesFileError(
            f"{source}: field 'units.B' is {b_unit!r}: expected one of "
            + ", ".join(repr(u) for u in units.B_UNITS_TO_G)
        )
    tip = doc.get("tip")
    if not isinstance(tip, dict):
        raise CurvesFileError(f"{source}: field 'tip' must be an object like {{\"H\": 0.5924, \"B\": 9200.0}}")
    h_tip = _positive_float(tip.get("H"), source, "tip.H")
    b_tip = _positive_float(tip.get("B"), source, "tip.B")
    if "coefficients" not in doc:
        raise CurvesFileError(f"{source}: field 'coefficients' is missing")
    rows = _rows_as_floats(doc["coefficients"], source)
    _validate_rows(rows, b_tip, source)
    provenance = doc.get("provenance", "")
    if not isinstance(provenance, str):
        raise CurvesFileError(f"{source}: field 'provenance' must be a string")

    # Convert to Oe and G: B_G = fb * sum_j c_j (X_Oe / fh)^j, so c_j[G/Oe^j] = fb * c_j / fh^j.
    fh = units.H_UNITS_TO_OE[h_unit]
    fb = units.B_UNITS_TO_G[b_unit]
    powers = np.arange(len(rows[0]))
    coeffs = np.asarray(rows, dtype=np.float64) * fb / fh**powers
    curves = ReferenceCurves(
        coefficients=jnp.asarray(coeffs),
        h_tip=jnp.asarray(np.float64(h_tip * fh)),
        b_tip=jnp.asarray(np.float64(b_tip * fb)),
    )
    return CurvesFile(curves, h_unit, b_unit, provenance)


def curves_to_document(
    curves: ReferenceCurves, *, provenance: str, h_unit: str = "Oe", b_unit: str = "G"
) -> dict:
    """The JSON document (a dict) for a table, written in the given units."""
    if h_unit not in units.H_UNITS_TO_OE:
        raise CurvesFileError(f"unknown H unit {h_unit!r}: expected 'Oe' or 'A/m'")
    if b_unit not in units.B_UNITS_TO_G:
        raise CurvesFileError(f"unknown B unit {b_unit!r}: expected 'G', 'kG' or 'T'")
    fh, fb = units.H_UNITS_TO_OE[h_unit], units.B_UNITS_TO_G[b_unit]
    coeffs = np.asarray(curves.coefficients, dtype=np.float64)
    powers = np.arange(coeffs.shape[-1])
    coeffs_file = coeffs * fh**powers / fb
    return {
        "format": FORMAT_TAG,
        "units": {"H": h_unit, "B": b_unit},
        "tip": {"H": float(curves.h_tip) / fh, "B": float(curves.b_tip) / fb},
        "coefficients": [[float(c) for c in row] for row in coeffs_file],
        "provenance": provenance,
    }


def save_curves(
    path: str | os.PathLike,
    curves: ReferenceCurves,
    *,
    provenance: str,
    h_unit: str = "Oe",
    b_unit: str = "G",
) -> None:
    """Write a table as a ``hystjax-reference-curves/1`` JSON file, atomically (a temporary file
    in the same folder, then a rename), so a failure never leaves a half-written file.

    Args:
        path: destination file.
        curves: the table (Oe, G).
        provenance: free text saying where the numbers came from.
        h_unit: unit of H (and of the polynomial argument X) in the file: "Oe" or "A/m".
        b_unit: unit of B in the file: "G", "kG" or "T".
    """
    doc = curves_to_document(curves, provenance=provenance, h_unit=h_unit, b_unit=b_unit)
    rows = ",\n  ".join(json.dumps(row) for row in doc["coefficients"])
    text = (
        "{\n"
        f' "format": {json.dumps(doc["format"])},\n'
        f' "units": {json.dumps(doc["units"])},\n'
        f' "tip": {json.dumps(doc["tip"])},\n'
        f' "coefficients": [\n  {rows}\n ],\n'
        f' "provenance": {json.dumps(doc["provenance"])}\n'
        "}\n"
    )
    write_text_atomic(path, text)


# ----------------------------------------------------------------------------------------------
# Validation (refuses) and checking (reports)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _as_float(value) -> float:
    """float(value), with integers too large for a float mapped to infinity (reported as not
    finite) instead of raising OverflowError."""
    try:
        return float(value)
    except OverflowError:
        return math.inf


def _positive_float(value, source: str, field: str) -> float:
    if not _is_number(value) and not (isinstance(value, (np.ndarray, jax.Array)) and np.ndim(value) == 0):
        raise CurvesFileError(f"{source}: field '{field}' must be a number, got {value!r}")
    value = _as_float(value)
    if not math.isfinite(value) or value <= 0:
        raise CurvesFileError(f"{source}: field '{field}' must be a positive finite number, got {value!r}")
    return value


def _rows_as_floats(coefficients, source: str) -> list[list[float]]:
    if isinstance(coefficients, (np.ndarray, jax.Array)):
        coefficients = np.asarray(coefficients).tolist()
    if not isinstance(coefficients, (list, tuple)):
        raise CurvesFileError(f"{source}: field 'coefficients' must be a list of rows")
    rows = []
    for k, row in enumerate(coefficients):
        if not isinstance(row, (list, tuple)):
            raise CurvesFileError(f"{source}: field 'coefficients' row {k + 1} is not a list of numbers")
        out = []
        for j, c in enumerate(row):
            if not _is_number(c):
                raise CurvesFileError(
                    f"{source}: field 'coefficients' row {k + 1} entry {j} is {c!r}, not a number"
                )
            c = _as_float(c)
            if not math.isfinite(c):
                raise CurvesFileError(
                    f"{source}: field 'coefficients' row {k + 1} entry {j} is {c!r}, not finite"
                )
            out.append(c)
        rows.append(out)
    return rows


def _validate_rows(rows: list[list[float]], b_tip: float, source: str) -> None:
    if len(rows) < MIN_CURVES:
        raise CurvesFileError(
            f"{source}: field 'coefficients' has {len(rows)} curves; at least {MIN_CURVES} are "
            "needed (the major loop, one more curve, and the horizontal top curve)"
        )
    n = len(rows[0])
    if n < 2:
        raise CurvesFileError(
            f"{source}: field 'coefficients' row 1 has {n} numbers; a curve needs at least a0 and a1"
        )
    for k, row in enumerate(rows):
        if len(row) != n:
            raise CurvesFileError(
                f"{source}: field 'coefficients' row {k + 1} has {len(row)} numbers but row 1 has "
                f"{n}: all rows must be of one degree"
            )
    for k in range(1, len(rows)):
        if not rows[k][0] > rows[k - 1][0]:
            raise CurvesFileError(
                f"{source}: field 'coefficients' rows not ordered by a0: row {k + 1} begins at "
                f"{rows[k][0]!r}, not above row {k} at {rows[k - 1][0]!r}"
            )
    if abs(rows[0][0] + b_tip) > 1e-9 * b_tip:
        raise CurvesFileError(
            f"{source}: curve 1 (the major loop's ascending branch) must begin at -B_tip = "
            f"{-b_tip!r}, but its a0 is {rows[0][0]!r}"
        )


def curve_end_abscissae(curves: ReferenceCurves, samples: int = 4001) -> np.ndarray:
    """Translated field X (Oe) at which each reference curve first reaches the tip flux density
    B_tip, searching X in [0, 2 H_tip]; curve 1's end is 2 H_tip by definition, a curve that
    begins at or above B_tip (the top curve, usually) ends at 0, and NaN marks a curve that never
    reaches B_tip in that range."""
    coeffs = np.asarray(curves.coefficients, dtype=np.float64)
    h_tip, b_tip = float(curves.h_tip), float(curves.b_tip)
    x = np.linspace(0.0, 2.0 * h_tip, samples)
    ends = np.full(coeffs.shape[0], np.nan)
    ends[0] = 2.0 * h_tip
    for k in range(1, coeffs.shape[0]):
        b = np.polynomial.polynomial.polyval(x, coeffs[k])
        hit = np.nonzero(b >= b_tip)[0]
        if hit.size:
            ends[k] = x[hit[0]]
    return ends


def _bisect(fn, lo: float, hi: float, steps: int = 60) -> float:
    """The point in [lo, hi] where ``fn`` changes sign (fn(lo) <= 0 < fn(hi) or the reverse),
    by bisection."""
    f_lo = fn(lo) > 0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if (fn(mid) > 0) == f_lo:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _loop_crossings(c1: np.ndarray, h_tip: float, tol: float, samples: int):
    """Where the major loop's ascending branch lies above its descending branch by more than
    ``tol`` (G): a list of (h_from, h_to, excess, h_at) in Oe and G, |H| in [h_from, h_to],
    largest excess B_up - B_down at |H| = h_at. The excess g(H) = B_1(H_tip + H) + B_1(H_tip - H)
    is even in H, so only H in [0, H_tip] is searched."""

    def excess(h):
        polyval = np.polynomial.polynomial.polyval
        return polyval(h_tip + h, c1) + polyval(h_tip - h, c1)

    h = np.linspace(0.0, h_tip, samples)
    bad = excess(h) > tol
    out = []
    i = 0
    while i < samples:
        if not bad[i]:
            i += 1
            continue
        j = i
        while j + 1 < samples and bad[j + 1]:
            j += 1
        def over(x):
            return excess(x) - tol

        h_from = 0.0 if i == 0 else _bisect(over, h[i - 1], h[i])
        h_to = h_tip if j == samples - 1 else _bisect(over, h[j], h[j + 1])
        k = i + int(np.argmax(excess(h[i:j + 1])))
        fine = np.linspace(h[max(k - 1, 0)], h[min(k + 1, samples - 1)], 201)
        g = excess(fine)
        out.append((h_from, h_to, float(np.max(g)), float(fine[int(np.argmax(g))])))
        i = j + 1
    return out


def _begin_fields(c1: np.ndarray, a0: np.ndarray, h_tip: float, samples: int) -> np.ndarray:
    """Field H_begin (Oe) at which the descending major branch B_down(H) = -B_1(H_tip - H)
    first (from the tip down) reaches each flux density in ``a0`` (G): H_tip - X with X the
    smallest translated field at which curve 1 reaches -a0; NaN where it never does."""
    x = np.linspace(0.0, 2.0 * h_tip, samples)
    b1 = np.polynomial.polynomial.polyval(x, c1)
    out = np.full(a0.shape, np.nan)
    for n, level in enumerate(-a0):
        hit = np.nonzero(b1 >= level)[0]
        if not hit.size:
            continue
        i = hit[0]
        xe = 0.0 if i == 0 else _bisect(
            lambda v, level=level: np.polynomial.polynomial.polyval(v, c1) - level, x[i - 1], x[i])
        out[n] = h_tip - xe
    return out


def check_curves(curves: ReferenceCurves, samples: int = 4001) -> list[str]:
    """Report (do not refuse) the features of a table that will make traced curves unphysical.

    Each reference curve k >= 2 is used as an interpolation curve up to the end abscissa of the
    curve below it (section 4.3.1.2: "extrapolating each of the curves numbered 2 through 10 to
    reach the abscissa of the end point of the unextrapolated curve immediately below"); curve 1
    up to 2 H_tip. Over that usable range each branch should be non-decreasing, and the curve
    above should stay above the curve below.

    The major loop itself must not cross itself. Its ascending branch is curve 1,
    B_up(H) = B_1(H + H_tip), and its descending branch is, as the tracer takes it (the D-A index
    flips the signs of H and B), the ascending branch turned through 180 degrees,
    B_down(H) = -B_1(H_tip - H); the ascending branch lies above the descending one where
    B_1(H_tip + H) + B_1(H_tip - H) > 0 (even in H, so such a crossing shows at H and at -H).
    There the loop's area is negative and a curve that begins on the descending branch begins
    outside the loop, below the ascending branch. Both branches meet at the tips by construction
    (curve 1 runs from -B_tip to B_tip), so the tolerance is that of rounding: 1e-9 B_tip, the
    same as for the slope and order checks (evaluating a degree-7 curve of the shipped tables in
    float64 errs by at most 7 eps sum_j |a_j| X^j, about 1e-7 G or 1e-11 B_tip; a crossing left
    by a fit is of the order of its residuals, tens of G), plus the amounts by which curve 1
    misses the two tips (a miss over 1e-6 B_tip is a finding of its own). A finding names the
    range of |H| (Oe), the largest excess B_up - B_down (G) and the reference curves that begin
    there. A reference curve 2..K-1 that begins at or above B_tip begins outside the loop too
    (only the top curve may: it is used above the highest curve that begins inside).

    Returns:
        One line per finding; an empty list when nothing was found.
    """
    coeffs = np.asarray(curves.coefficients, dtype=np.float64)
    h_tip, b_tip = float(curves.h_tip), float(curves.b_tip)
    K = coeffs.shape[0]
    findings = []
    ends = curve_end_abscissae(curves, samples)
    end1 = np.polynomial.polynomial.polyval(2.0 * h_tip, coeffs[0])
    if abs(end1 - b_tip) > 1e-6 * b_tip:
        findings.append(
            f"curve 1 ends at B = {end1:.6g} G at X = 2 H_tip = {2 * h_tip:.6g} Oe, not on the tip "
            f"B_tip = {b_tip:.6g} G: traced curves that end at the tip will be bent by eq. 73"
        )
    if np.any(coeffs[-1, 1:] != 0.0):
        findings.append(f"curve {K} (the top curve) is not a horizontal line")
    tol = 1e-9 * b_tip + abs(end1 - b_tip) + abs(coeffs[0, 0] + b_tip)
    crossings = _loop_crossings(coeffs[0], h_tip, tol, samples)
    if crossings:
        begins = _begin_fields(coeffs[0], coeffs[1:-1, 0], h_tip, samples)
        ranges = " and ".join(f"[{a:.4g}, {b:.4g}]" for a, b, _, _ in crossings)
        worst = max(crossings, key=lambda c: c[2])
        outside = [f"curve {n + 2} (at H = {hb:.4g} Oe)" for n, hb in enumerate(begins)
                   if np.isfinite(hb) and any(a <= abs(hb) <= b for a, b, _, _ in crossings)]
        findings.append(
            f"the major loop crosses itself: its ascending branch B_1(H_tip + H) lies above its "
            f"descending branch -B_1(H_tip - H) for |H| in {ranges} Oe, by up to {worst[2]:.4g} G "
            f"(at |H| = {worst[3]:.4g} Oe)"
            + (f"; {', '.join(outside)} begin{'s' if len(outside) == 1 else ''} on the descending "
               "branch there, outside the loop" if outside else "")
        )
    for k in range(1, K - 1):
        if coeffs[k, 0] >= b_tip:
            findings.append(
                f"curve {k + 1} begins at B = {coeffs[k, 0]:.6g} G, at or above the tip B_tip = "
                f"{b_tip:.6g} G: outside the major loop (only the top curve {K} may)"
            )
    usable = np.empty(K)
    usable[0] = 2.0 * h_tip
    for k in range(1, K):
        below = ends[k - 1]
        if not np.isfinite(below):
            below = 2.0 * h_tip
            findings.append(
                f"curve {k} never reaches B_tip = {b_tip:.6g} G within X <= 2 H_tip; "
                f"curve {k + 1} is checked up to X = {below:.6g} Oe"
            )
        usable[k] = below
    for k in range(K):
        x = np.linspace(0.0, usable[k], samples)
        b = np.polynomial.polynomial.polyval(x, coeffs[k])
        slope = np.diff(b)
        bad = np.nonzero(slope < -1e-9 * b_tip)[0]
        if bad.size:
            findings.append(
                f"curve {k + 1} decreases on X in [{x[bad[0]]:.4g}, {x[bad[-1] + 1]:.4g}] Oe "
                f"(usable range 0..{usable[k]:.4g} Oe)"
            )
        if k + 1 < K:
            x = np.linspace(0.0, usable[k + 1], samples)
            lower = np.polynomial.polynomial.polyval(x, coeffs[k])
            upper = np.polynomial.polynomial.polyval(x, coeffs[k + 1])
            cross = np.nonzero(upper - lower < -1e-9 * b_tip)[0]
            if cross.size:
                findings.append(
                    f"curve {k + 2} is not above curve {k + 1} at X = {x[cross[0]]:.4g} Oe "
                    "(eq. 73 divides by their difference)"
                )
    return findings
