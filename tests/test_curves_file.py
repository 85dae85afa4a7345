"""The reference-curve file format ``hystjax-reference-curves/1``: unit conversion on reading and
writing, round trips, validation with one-line errors, ``check_curves`` findings, and atomic
saving."""

import errno
import importlib
import itertools
import json
import math
import os

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import hystjax  # noqa: E402
from analytic_loop import PROVENANCE, make_curves  # noqa: E402

curves_module = importlib.import_module("hystjax.curves")

FORMAT = "hystjax-reference-curves/1"
#: A/m in one oersted and gauss in one of each B unit, written out here by hand (not taken from
#: hystjax.units) so that the conversions are checked against the definitions.
A_PER_M = 1000.0 / (4.0 * math.pi)
H_FACTOR = {"Oe": 1.0, "A/m": A_PER_M}  # file units per Oe
B_FACTOR = {"G": 1.0, "kG": 1.0e3, "T": 1.0e4}  # G per file unit
UNIT_PAIRS = list(itertools.product(["Oe", "A/m"], ["G", "kG", "T"]))


@pytest.fixture(scope="module")
def table():
    """The analytic 11-curve test table (Oe, G), built once for this module."""
    return make_curves()


def simple_rows(h0, b0, curve3=(0.5, 1.2, -0.5), curve1_slope=1.0):
    """A small, fine 4-curve degree-2 table in G/Oe**j, with tip (h0 Oe, b0 G).

    In scaled units u = X/h0, b = B/b0: curve 1 = -1 + u (reaches the tip at u = 2), curve 2 = u
    (reaches B_tip at u = 1, so curve 3 is used on 0 <= u <= 1), curve 3 = c0 + c1 u + c2 u^2
    (by default peaking at u = 1.2, outside its usable range), curve 4 = 1.1 (horizontal)."""
    scaled = [
        [-1.0, curve1_slope, 0.0],
        [0.0, 1.0, 0.0],
        list(curve3),
        [1.1, 0.0, 0.0],
    ]
    return [[b0 * c / h0**j for j, c in enumerate(row)] for row in scaled]


def base_document():
    """A valid document (Oe, G) used as the starting point for the validation tests."""
    return {
        "format": FORMAT,
        "units": {"H": "Oe", "B": "G"},
        "tip": {"H": 0.5, "B": 9000.0},
        "coefficients": simple_rows(0.5, 9000.0),
        "provenance": "hand-made test table",
    }


def write_json(path, doc):
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def polyval(coeffs, x):
    return np.polynomial.polynomial.polyval(np.asarray(x, dtype=float), np.asarray(coeffs, dtype=float))


# ---------------------------------------------------------------------------------------------
# Round trips and unit conversion


@pytest.mark.parametrize("h_unit,b_unit", UNIT_PAIRS)
def test_round_trip_gives_back_the_table(tmp_path, table, h_unit, b_unit):
    path = tmp_path / "table.json"
    hystjax.save_curves(path, table, provenance=PROVENANCE, h_unit=h_unit, b_unit=b_unit)
    doc = json.loads(path.read_text(encoding="utf-8"))
    assert doc["format"] == FORMAT
    assert doc["units"] == {"H": h_unit, "B": b_unit}
    assert doc["provenance"] == PROVENANCE

    loaded_file = hystjax.read_curves_file(path)
    assert (loaded_file.h_unit, loaded_file.b_unit) == (h_unit, b_unit)
    assert loaded_file.provenance == PROVENANCE
    loaded = hystjax.load_curves(path)
    assert loaded.coefficients.shape == table.coefficients.shape == (11, 8)
    np.testing.assert_allclose(
        np.asarray(loaded.coefficients), np.asarray(table.coefficients), rtol=1e-12, atol=0
    )
    assert float(loaded.h_tip) == pytest.approx(float(table.h_tip), rel=1e-12, abs=0)
    assert float(loaded.b_tip) == pytest.approx(float(table.b_tip), rel=1e-12, abs=0)
    assert np.asarray(loaded.coefficients).dtype == np.float64


@pytest.mark.parametrize("h_unit,b_unit", UNIT_PAIRS)
def test_file_coefficients_are_in_the_file_units(tmp_path, table, h_unit, b_unit):
    """The polynomial in the file, evaluated in the file's units at the same physical X, gives the
    same physical B as the table; and the loaded table evaluates like the original."""
    path = tmp_path / "table.json"
    hystjax.save_curves(path, table, provenance=PROVENANCE, h_unit=h_unit, b_unit=b_unit)
    doc = json.loads(path.read_text(encoding="utf-8"))
    fh, fb = H_FACTOR[h_unit], B_FACTOR[b_unit]
    b_tip = float(table.b_tip)
    assert doc["tip"]["H"] == pytest.approx(0.5924 * fh, rel=1e-12)
    assert doc["tip"]["B"] == pytest.approx(9200.0 / fb, rel=1e-12)
    assert doc["coefficients"][0][0] == pytest.approx(-9200.0 / fb, rel=1e-12)

    loaded = hystjax.load_curves(path)
    x_oe = np.linspace(0.0, 2.0 * 0.5924, 57)
    for k in range(table.num_curves):
        expected_g = np.asarray(table.evaluate(k, x_oe))
        from_file_g = polyval(doc["coefficients"][k], x_oe * fh) * fb
        np.testing.assert_allclose(from_file_g, expected_g, rtol=1e-10, atol=1e-10 * b_tip)
        np.testing.assert_allclose(
            np.asarray(loaded.evaluate(k, x_oe)), expected_g, rtol=1e-12, atol=1e-12 * b_tip
        )


def test_si_table_evaluates_like_the_oe_g_table(tmp_path, table):
    hystjax.save_curves(tmp_path / "cgs.json", table, provenance="p")
    hystjax.save_curves(tmp_path / "si.json", table, provenance="p", h_unit="A/m", b_unit="T")
    cgs = hystjax.load_curves(tmp_path / "cgs.json")
    si = hystjax.load_curves(tmp_path / "si.json")
    x_oe = np.linspace(0.0, 1.1848, 41)
    for k in range(11):
        np.testing.assert_allclose(
            np.asarray(si.evaluate(k, x_oe)), np.asarray(cgs.evaluate(k, x_oe)),
            rtol=1e-12, atol=1e-12 * 9200.0,
        )


@pytest.mark.parametrize("b_unit", ["T", "kG"])
def test_hand_written_si_file_loads_to_hand_computed_values(tmp_path, b_unit):
    fb = B_FACTOR[b_unit]
    b_tip_file = 15000.0 / fb  # 1.5 T or 15 kG
    rows = [
        [-b_tip_file, 0.03, 1.0e-4],
        [0.2, 0.025, -5.0e-5],
        [1.1 * b_tip_file, 0.0, 0.0],
    ]
    doc = {
        "format": FORMAT,
        "units": {"H": "A/m", "B": b_unit},
        "tip": {"H": 40.0, "B": b_tip_file},
        "coefficients": rows,
        "provenance": "hand-written",
    }
    loaded = hystjax.load_curves(write_json(tmp_path / "si.json", doc))
    # 40 A/m = 40 * 4 pi / 1000 Oe; 1 T = 1e4 G, 1 kG = 1e3 G;
    # a_j [G/Oe^j] = a_j [B_unit/(A/m)^j] * (G per B_unit) * (A/m per Oe)^j
    assert float(loaded.h_tip) == pytest.approx(0.16 * math.pi, rel=1e-13)
    assert float(loaded.b_tip) == pytest.approx(15000.0, rel=1e-13)
    a = 1000.0 / (4.0 * math.pi)
    expected = [[row[0] * fb, row[1] * fb * a, row[2] * fb * a * a] for row in rows]
    np.testing.assert_allclose(np.asarray(loaded.coefficients), expected, rtol=1e-13, atol=0)
    assert expected[0][0] == pytest.approx(-15000.0)
    assert expected[1][1] == pytest.approx(0.025 * fb * 79.57747154594767, rel=1e-12)


def test_hand_made_table_is_written_in_hand_computed_units(tmp_path):
    rows = [[-1000.0, 2000.0, 300.0], [10.0, 1500.0, -40.0], [1200.0, 0.0, 0.0]]
    table = hystjax.ReferenceCurves.create(rows, 0.4, 1000.0)
    path = tmp_path / "out.json"
    hystjax.save_curves(path, table, provenance="hand", h_unit="A/m", b_unit="kG")
    doc = json.loads(path.read_text(encoding="utf-8"))
    a = 1000.0 / (4.0 * math.pi)
    assert doc["tip"]["H"] == pytest.approx(0.4 * a, rel=1e-13)
    assert doc["tip"]["B"] == pytest.approx(1.0, rel=1e-13)
    expected = [[r[0] / 1e3, r[1] / a / 1e3, r[2] / a**2 / 1e3] for r in rows]
    np.testing.assert_allclose(doc["coefficients"], expected, rtol=1e-13, atol=0)


@pytest.mark.parametrize("degree", [1, 3, 9])
def test_other_degrees_load(tmp_path, degree):
    b0, h0 = 9000.0, 0.5
    rows = []
    for k, a0 in enumerate([-b0, 0.3 * b0, 1.2 * b0]):
        row = [a0] + [0.0] * degree
        if k < 2:
            row[1] = b0 / h0
            row[degree] += 1e-3 * (k + 1)  # a distinct top coefficient to check its place
        rows.append(row)
    doc = dict(base_document(), coefficients=rows)
    loaded = hystjax.load_curves(write_json(tmp_path / f"deg{degree}.json", doc))
    assert loaded.degree == degree
    assert loaded.num_curves == 3
    np.testing.assert_allclose(np.asarray(loaded.coefficients), rows, rtol=1e-15, atol=0)


@pytest.mark.parametrize("degree", [3, 9])
@pytest.mark.parametrize("h_unit,b_unit", [("Oe", "G"), ("A/m", "T")])
def test_other_degrees_round_trip(tmp_path, degree, h_unit, b_unit):
    table = make_curves(degree=degree)
    path = tmp_path / "t.json"
    hystjax.save_curves(path, table, provenance="p", h_unit=h_unit, b_unit=b_unit)
    assert len(json.loads(path.read_text())["coefficients"][0]) == degree + 1
    loaded = hystjax.load_curves(path)
    assert loaded.degree == degree
    np.testing.assert_allclose(
        np.asarray(loaded.coefficients), np.asarray(table.coefficients), rtol=1e-12, atol=0
    )


def test_saved_file_is_strict_json(tmp_path, table):
    path = tmp_path / "strict.json"
    hystjax.save_curves(path, table, provenance=PROVENANCE, h_unit="A/m", b_unit="T")
    text = path.read_text(encoding="utf-8")

    def refuse(token):
        raise AssertionError(f"non-standard JSON token {token}")

    json.loads(text, parse_constant=refuse)


def test_save_refuses_unknown_units_and_writes_nothing(tmp_path, table):
    for kwargs in ({"h_unit": "mOe"}, {"b_unit": "mT"}):
        with pytest.raises(hystjax.CurvesFileError):
            hystjax.save_curves(tmp_path / "x.json", table, provenance="p", **kwargs)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# Validation on loading: one-line errors naming the file and the problem


def _set(path, value):
    def mutate(doc):
        target = doc
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return mutate


def _delete(path):
    def mutate(doc):
        target = doc
        for key in path[:-1]:
            target = target[key]
        del target[path[-1]]
    return mutate


def _row(k, row):
    def mutate(doc):
        doc["coefficients"][k] = row
    return mutate


def _drop_rows(n):
    def mutate(doc):
        doc["coefficients"] = doc["coefficients"][:n]
    return mutate


def _text(text):
    """A raw file text (for tokens json.dumps would not write, and for broken JSON)."""
    return text


_BASE_TEXT = json.dumps(base_document())
_ROW2 = json.dumps(base_document()["coefficients"][1])
_ROW2_LAST = str(base_document()["coefficients"][1][-1])

INVALID = [
    # (id, mutation of the base document or raw text, words the message must contain)
    ("format-wrong", _set(["format"], "hystjax-reference-curves/2"), ["format"]),
    ("format-missing", _delete(["format"]), ["format"]),
    ("units-missing", _delete(["units"]), ["units"]),
    ("units-not-object", _set(["units"], "Oe/G"), ["units"]),
    ("h-unit-unknown", _set(["units", "H"], "oersted"), ["units.H"]),
    ("h-unit-missing", _delete(["units", "H"]), ["units.H"]),
    ("b-unit-unknown", _set(["units", "B"], "mT"), ["units.B"]),
    ("b-unit-missing", _delete(["units", "B"]), ["units.B"]),
    ("tip-missing", _delete(["tip"]), ["tip"]),
    ("tip-h-missing", _delete(["tip", "H"]), ["tip.H"]),
    ("tip-b-missing", _delete(["tip", "B"]), ["tip.B"]),
    ("tip-h-zero", _set(["tip", "H"], 0.0), ["tip.H"]),
    ("tip-h-negative", _set(["tip", "H"], -0.5), ["tip.H"]),
    ("tip-b-negative", _set(["tip", "B"], -9000.0), ["tip.B"]),
    ("tip-h-string", _set(["tip", "H"], "0.5"), ["tip.H"]),
    ("tip-b-boolean", _set(["tip", "B"], True), ["tip.B"]),
    ("coefficients-missing", _delete(["coefficients"]), ["coefficients"]),
    ("coefficients-not-list", _set(["coefficients"], "none"), ["coefficients"]),
    ("row-not-list", _row(1, 5.0), ["row 2"]),
    ("rows-unequal-short", _row(1, [0.0, 18000.0]), ["row 2"]),
    ("rows-unequal-long", _row(2, [9900.0, 0.0, 0.0, 0.0]), ["row 3"]),
    ("rows-not-ordered", _row(2, [-100.0, 0.0, 0.0]), ["row 3", "order"]),
    ("rows-tied", _row(1, [-9000.0, 18000.0, 0.0]), ["row 2", "order"]),
    ("entry-string", _row(1, [0.0, "18000", 0.0]), ["row 2"]),
    ("entry-boolean", _row(1, [0.0, True, 0.0]), ["row 2"]),
    ("entry-null", _row(1, [0.0, None, 0.0]), ["row 2"]),
    ("entry-nan", _text(_BASE_TEXT.replace(_ROW2, "[0.0, NaN, 0.0]")), ["row 2", "finite"]),
    ("entry-infinity", _text(_BASE_TEXT.replace(_ROW2, "[0.0, 18000.0, Infinity]")), ["row 2", "finite"]),
    ("entry-minus-infinity", _text(_BASE_TEXT.replace(_ROW2, "[-Infinity, 18000.0, 0.0]")), ["row 2"]),
    ("entry-overflow", _text(_BASE_TEXT.replace(_ROW2, "[0.0, 18000.0, 1e400]")), ["row 2", "finite"]),
    ("tip-nan", _text(_BASE_TEXT.replace('"B": 9000.0', '"B": NaN')), ["tip.B"]),
    ("tip-infinity", _text(_BASE_TEXT.replace('"H": 0.5', '"H": Infinity')), ["tip.H"]),
    ("too-few-curves", _drop_rows(2), ["coefficients", "3"]),
    ("no-curves", _drop_rows(0), ["coefficients"]),
    ("curve1-not-at-minus-tip", _row(0, [-8900.0, 18000.0, 0.0]), ["curve 1"]),
    ("curve1-at-plus-tip", _set(["tip", "B"], 8999.0), ["curve 1"]),
    ("provenance-not-string", _set(["provenance"], 42), ["provenance"]),
    ("top-level-array", _text("[1, 2, 3]"), ["object"]),
    ("invalid-json", _text(_BASE_TEXT[:-10]), ["JSON"]),
    ("empty-file", _text(""), ["JSON"]),
]


@pytest.mark.parametrize("case_id,change,words", INVALID, ids=[c[0] for c in INVALID])
def test_invalid_file_raises_one_line_error(tmp_path, case_id, change, words):
    path = tmp_path / f"bad_{case_id}.json"
    if isinstance(change, str):
        assert change != _BASE_TEXT, "the replacement did not apply"
        path.write_text(change, encoding="utf-8")
    else:
        doc = base_document()
        change(doc)
        write_json(path, doc)
    with pytest.raises(hystjax.CurvesFileError) as info:
        hystjax.load_curves(path)
    assert isinstance(info.value, ValueError)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"


def test_base_document_is_valid(tmp_path):
    """Control for the validation tests: the unmodified document loads."""
    loaded = hystjax.load_curves(write_json(tmp_path / "good.json", base_document()))
    assert loaded.num_curves == 4 and loaded.degree == 2
    assert float(loaded.b_tip) == 9000.0


def test_missing_file_raises_one_line_error(tmp_path):
    path = tmp_path / "no_such_table.json"
    with pytest.raises(hystjax.CurvesFileError) as info:
        hystjax.load_curves(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    assert "read" in message


def test_folder_instead_of_file_raises_one_line_error(tmp_path):
    with pytest.raises(hystjax.CurvesFileError) as info:
        hystjax.load_curves(tmp_path)
    assert "\n" not in str(info.value) and str(tmp_path) in str(info.value)


def test_validation_happens_in_file_units(tmp_path):
    """A file in A/m and T whose curve 1 starts at -B_tip in tesla is accepted."""
    doc = {
        "format": FORMAT,
        "units": {"H": "A/m", "B": "T"},
        "tip": {"H": 47.14, "B": 0.92},
        "coefficients": [[-0.92, 0.02, 0.0], [0.1, 0.03, 0.0], [1.0, 0.0, 0.0]],
        "provenance": "hand-written",
    }
    loaded = hystjax.load_curves(write_json(tmp_path / "si.json", doc))
    assert float(loaded.coefficients[0, 0]) == pytest.approx(-9200.0, rel=1e-12)
    assert float(loaded.b_tip) == pytest.approx(9200.0, rel=1e-12)


# Regressions: inputs that once escaped as tracebacks (the reasons say how).

BUGGY = [
    (
        "h-unit-list",
        lambda text: text.replace('"H": "Oe"', '"H": ["Oe"]'),
        ["units.H"],
        "units.H given as a JSON array (an unhashable value) raises TypeError from "
        "`h_unit not in units.H_UNITS_TO_OE` instead of CurvesFileError",
    ),
    (
        "b-unit-object",
        lambda text: text.replace('"B": "G"', '"B": {"unit": "G"}'),
        ["units.B"],
        "units.B given as a JSON object raises TypeError (unhashable dict) instead of "
        "CurvesFileError",
    ),
    (
        "entry-huge-integer",
        lambda text: text.replace(_ROW2, "[0.0, 1" + "0" * 400 + ", 0.0]"),
        ["row 2"],
        "a 401-digit integer literal as a coefficient raises OverflowError from float(c) in "
        "_rows_as_floats instead of CurvesFileError",
    ),
    (
        "tip-huge-integer",
        lambda text: text.replace('"H": 0.5', '"H": 1' + "0" * 400),
        ["tip.H"],
        "a 401-digit integer literal as tip.H raises OverflowError from float(value) in "
        "_positive_float instead of CurvesFileError",
    ),
]


@pytest.mark.parametrize(
    "case_id,edit,words",
    [pytest.param(c, e, w, id=c) for c, e, w, _ in BUGGY],
)
def test_invalid_file_regressions(tmp_path, case_id, edit, words):
    text = edit(_BASE_TEXT)
    assert text != _BASE_TEXT
    path = tmp_path / f"bad_{case_id}.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(hystjax.CurvesFileError) as info:
        hystjax.load_curves(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    for word in words:
        assert word in message


def test_non_utf8_file_raises_one_line_error(tmp_path):
    path = tmp_path / "binary.json"
    path.write_bytes(b"\xff\xfe\x00\x01 not text")
    with pytest.raises(hystjax.CurvesFileError) as info:
        hystjax.load_curves(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


# ---------------------------------------------------------------------------------------------
# check_curves: reports, does not refuse


def test_check_finds_nothing_in_the_analytic_table(table):
    findings = hystjax.check_curves(table)
    assert findings == []


def test_check_finds_nothing_in_a_round_tripped_si_table(tmp_path, table):
    path = tmp_path / "si.json"
    hystjax.save_curves(path, table, provenance=PROVENANCE, h_unit="A/m", b_unit="T")
    assert hystjax.check_curves(hystjax.load_curves(path)) == []


def test_check_finds_nothing_in_a_fine_hand_made_table():
    """Curve 3 of this table peaks (and then decreases) at u = 1.2, beyond the end of curve 2
    (u = 1) where it stops being used: not a finding."""
    h0, b0 = 0.5, 9000.0
    table = hystjax.ReferenceCurves.create(simple_rows(h0, b0), h0, b0)
    x = np.linspace(1.2 * h0, 2.0 * h0, 50)
    assert np.all(np.diff(polyval(np.asarray(table.coefficients[2]), x)) < 0)  # really decreases
    assert hystjax.check_curves(table) == []


def test_check_reports_a_curve_that_never_reaches_the_tip():
    """Curve 2 rising to only 0.8 B_tip at X = 2 H_tip: curve 3 is used wherever curve 2 lies
    below, so it is checked over the whole range X <= 2 H_tip = 1 Oe (and found decreasing
    beyond its peak at u = 1.2)."""
    h0, b0 = 0.5, 9000.0
    rows = simple_rows(h0, b0)
    rows[1] = [0.0, 0.4 * b0 / h0, 0.0]
    findings = hystjax.check_curves(hystjax.ReferenceCurves.create(rows, h0, b0))
    assert "curve 2 never reaches B_tip = 9000 G within X <= 2 H_tip; curve 3 is checked up to X = 1 Oe" in findings
    assert any(f.startswith("curve 3 ") and "decreas" in f for f in findings), findings


def test_check_reports_a_decrease_inside_the_usable_range():
    """The same table with curve 3 peaking at u = 0.9, inside its usable range."""
    h0, b0 = 0.5, 9000.0
    table = hystjax.ReferenceCurves.create(simple_rows(h0, b0, curve3=(0.5, 1.8, -1.0)), h0, b0)
    findings = hystjax.check_curves(table)
    assert findings and all(isinstance(f, str) for f in findings)
    assert any(f.startswith("curve 3 ") and "decreas" in f for f in findings), findings
    assert not any(f.startswith(("curve 1 ", "curve 2 ", "curve 4 ")) for f in findings), findings


def dipped_coefficients(table, k=3):
    """The table's coefficients with a negative cubic bump -A X (u - X)^2 added to curve k+1,
    u being that curve's usable range (the end abscissa of the curve below it). The bump is zero
    at X = 0 and X = u, and its slope at X = 0 is three times the curve's own slope there, so the
    curve decreases just after its beginning."""
    coeffs = np.array(table.coefficients, dtype=np.float64)
    u = float(hystjax.curve_end_abscissae(table)[k - 1])
    assert 0.0 < u <= 2.0 * float(table.h_tip)
    slope0 = coeffs[k, 1]
    assert slope0 > 0
    amplitude = 3.0 * slope0 / u**2
    coeffs[k, 1:4] -= amplitude * np.array([u * u, -2.0 * u, 1.0])
    x = np.linspace(0.0, u, 500)
    assert np.diff(polyval(coeffs[k], x)).min() < 0  # the dip is really there
    return coeffs


def test_check_reports_a_dip_in_curve_4(table):
    coeffs = dipped_coefficients(table)
    dipped = hystjax.ReferenceCurves.create(coeffs, table.h_tip, table.b_tip)
    findings = hystjax.check_curves(dipped)
    assert any(f.startswith("curve 4 ") and "decreas" in f for f in findings), findings
    # nothing changed below curve 4: no finding may be about curves 1..3 alone
    assert not any(f.startswith(("curve 1 ", "curve 2 ", "curve 3 ")) for f in findings), findings


def test_check_reports_curve_1_missing_the_tip(table):
    coeffs = np.array(table.coefficients, dtype=np.float64)
    coeffs[0, 1:] *= 0.98  # still begins at -B_tip, ends about 370 G below the tip
    findings = hystjax.check_curves(hystjax.ReferenceCurves.create(coeffs, table.h_tip, table.b_tip))
    assert any(f.startswith("curve 1 ") and "tip" in f for f in findings), findings


def test_check_reports_curve_1_missing_the_tip_in_a_hand_made_table():
    h0, b0 = 0.5, 9000.0
    rows = simple_rows(h0, b0, curve1_slope=0.9)  # ends at 0.8 B_tip at X = 2 H_tip
    findings = hystjax.check_curves(hystjax.ReferenceCurves.create(rows, h0, b0))
    assert any(f.startswith("curve 1 ") and "tip" in f for f in findings), findings


def test_check_does_not_report_a_rounding_sized_tip_miss(table):
    coeffs = np.array(table.coefficients, dtype=np.float64)
    coeffs[0, 1] += 1e-9 * 9200.0 / (2.0 * 0.5924)  # curve 1 ends 1e-9 B_tip off the tip
    assert hystjax.check_curves(hystjax.ReferenceCurves.create(coeffs, table.h_tip, table.b_tip)) == []


# ---------------------------------------------------------------------------------------------
# save_curves is atomic


OLD_CONTENT = b'{"old": "file that must survive"}\n'


class _FailingFile:
    """Wraps a text file: the first write writes half the text, then fails."""

    def __init__(self, inner, exc):
        self._inner, self._exc = inner, exc

    def write(self, text):
        self._inner.write(text[: len(text) // 2])
        self._inner.flush()
        raise self._exc

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self._inner.close()
        return False

    def __getattr__(self, name):
        return getattr(self._inner, name)


def _fail_midway(monkeypatch, exc):
    real_fdopen = os.fdopen
    monkeypatch.setattr(os, "fdopen", lambda fd, *a, **k: _FailingFile(real_fdopen(fd, *a, **k), exc))


def _fail_replace(monkeypatch, exc):
    def replace(src, dst, *args, **kwargs):
        raise exc
    monkeypatch.setattr(os, "replace", replace)


def _fail_dumps(monkeypatch, exc):
    def dumps(*args, **kwargs):
        raise exc
    monkeypatch.setattr(curves_module.json, "dumps", dumps)


FAILURES = [
    ("write-disk-full", _fail_midway, OSError(errno.ENOSPC, "No space left on device"), OSError),
    ("write-interrupted", _fail_midway, KeyboardInterrupt(), KeyboardInterrupt),
    ("replace-fails", _fail_replace, PermissionError(errno.EACCES, "Permission denied"), OSError),
    ("serialise-fails", _fail_dumps, TypeError("not serialisable"), TypeError),
]


@pytest.mark.parametrize("pre_existing", [True, False], ids=["over-old-file", "new-file"])
@pytest.mark.parametrize("case_id,install,exc,expected", FAILURES, ids=[f[0] for f in FAILURES])
def test_failed_save_leaves_no_partial_file(tmp_path, monkeypatch, table, case_id, install, exc,
                                            expected, pre_existing):
    dest = tmp_path / "table.json"
    if pre_existing:
        dest.write_bytes(OLD_CONTENT)
    install(monkeypatch, exc)
    with pytest.raises(expected):
        hystjax.save_curves(dest, table, provenance=PROVENANCE, h_unit="A/m", b_unit="T")
    monkeypatch.undo()
    if pre_existing:
        assert dest.read_bytes() == OLD_CONTENT
        assert sorted(p.name for p in tmp_path.iterdir()) == ["table.json"]
    else:
        assert not dest.exists()
        assert list(tmp_path.iterdir()) == []


def test_the_failing_write_is_really_exercised(tmp_path, monkeypatch, table):
    """Control for the midway failure: the patched writer is what save_curves writes through, so
    without the cleanup a half-written temporary file would be left behind."""
    seen = []
    real_fdopen = os.fdopen

    def spy(fd, *args, **kwargs):
        seen.append(fd)
        return real_fdopen(fd, *args, **kwargs)

    monkeypatch.setattr(os, "fdopen", spy)
    hystjax.save_curves(tmp_path / "t.json", table, provenance="p")
    assert seen, "save_curves does not write through os.fdopen; the midway-failure test is moot"


def test_successful_save_replaces_old_file_and_leaves_no_temporary(tmp_path, table):
    dest = tmp_path / "table.json"
    dest.write_bytes(OLD_CONTENT)
    hystjax.save_curves(dest, table, provenance=PROVENANCE)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.json"]
    assert json.loads(dest.read_text(encoding="utf-8"))["format"] == FORMAT
    np.testing.assert_array_equal(
        np.asarray(hystjax.load_curves(dest).coefficients), np.asarray(table.coefficients)
    )
