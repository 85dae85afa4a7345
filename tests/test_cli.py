"""The ``hystjax`` command line: ``trace`` and ``check``, their output against the Python API, unit
handling, and one-line errors (never a traceback) for bad input."""

import csv
import math
import os
import subprocess
import sys
import traceback
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import hystjax  # noqa: E402
from hystjax import cli  # noqa: E402
from analytic_loop import PROVENANCE, make_curves  # noqa: E402

A_PER_M = 1000.0 / (4.0 * math.pi)  # A/m in one oersted
G_PER_T = 1.0e4
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

#: A field history (Oe) with reversals and nested minor loops, inside the tips.
FIELD_OE = np.array([0.0, 0.3, -0.2, 0.25, -0.1, 0.15, 0.5, -0.55, 0.1, 0.05, 0.2])
#: Decaying oscillation: every sample is a reversal inside the previous one, so the stack deepens.
NESTED_OE = np.array([0.5 * (-1) ** i * (1.0 - 0.07 * i) for i in range(12)])


@pytest.fixture(scope="module")
def table():
    """The analytic 11-curve test table (Oe, G), built once for this module."""
    return make_curves()


@pytest.fixture(scope="module")
def files(tmp_path_factory, table):
    """Curves files written once: Oe/G, A/m/T, and one with a dip in curve 4."""
    root = tmp_path_factory.mktemp("cli_curves")
    paths = {"cgs": root / "curves_cgs.json", "si": root / "curves_si.json",
             "dipped": root / "curves_dipped.json"}
    hystjax.save_curves(paths["cgs"], table, provenance=PROVENANCE)
    hystjax.save_curves(paths["si"], table, provenance=PROVENANCE, h_unit="A/m", b_unit="T")
    coeffs = np.array(table.coefficients, dtype=np.float64)
    u = float(hystjax.curve_end_abscissae(table)[2])  # curve 4 is used up to the end of curve 3
    coeffs[3, 1:4] -= 3.0 * coeffs[3, 1] / u**2 * np.array([u * u, -2.0 * u, 1.0])
    dipped = hystjax.ReferenceCurves.create(coeffs, table.h_tip, table.b_tip)
    hystjax.save_curves(paths["dipped"], dipped, provenance="curve 4 dipped on purpose")
    return paths


def write_field(path, values, header="H"):
    path.write_text(header + "\n" + "".join(f"{float(v)!r}\n" for v in values), encoding="utf-8")
    return path


def run_main(argv, capsys):
    """Run cli.main in-process the way the console script would, returning (code, out, err).

    argparse usage errors leave main() through SystemExit(2); that is taken as the exit code. Any
    other exception is what a user would see as a traceback, so it is appended to err."""
    tb = ""
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    except Exception:  # noqa: BLE001 - a traceback is a test failure, reported via err
        code, tb = "exception", traceback.format_exc()
    out, err = capsys.readouterr()
    return code, out, err + tb


def parse_output(text):
    lines = text.splitlines()
    # the provenance comes first, as "# key: value" lines that the project's readers skip
    comments = [line for line in lines if line.startswith("#")]
    assert lines[: len(comments)] == comments
    assert f"# curves_provenance: {' '.join(PROVENANCE.split())}" in comments, comments
    rows = list(csv.reader(lines[len(comments):]))
    assert rows[0] == ["H", "B", "depth"]
    body = rows[1:]
    h = np.array([float(r[0]) for r in body])
    b = np.array([float(r[1]) for r in body])
    depth = np.array([int(r[2]) for r in body])
    return h, b, depth


def python_trace(table, h_oe, **kwargs):
    result = hystjax.trace(table, jnp.asarray(h_oe), **kwargs)
    return np.asarray(result.b), np.asarray(result.depth)


# ---------------------------------------------------------------------------------------------
# trace


def test_trace_to_stdout_matches_python(tmp_path, capsys, table, files):
    field = write_field(tmp_path / "field.csv", FIELD_OE)
    code, out, err = run_main(["trace", files["cgs"], field], capsys)
    assert code == 0, err
    assert err == ""
    h, b, depth = parse_output(out)
    b_ref, depth_ref = python_trace(table, FIELD_OE)
    np.testing.assert_array_equal(h, FIELD_OE)
    np.testing.assert_allclose(b, b_ref, rtol=1e-9, atol=1e-9 * 9200.0)
    np.testing.assert_array_equal(depth, depth_ref)
    assert depth.max() >= 3  # the history really has minor loops
    assert list(tmp_path.iterdir()) == [field]  # nothing written beside the input


def test_trace_to_file_matches_python(tmp_path, capsys, table, files):
    field = write_field(tmp_path / "field.csv", FIELD_OE)
    out_path = tmp_path / "traced.csv"
    code, out, err = run_main(["trace", files["cgs"], field, "-o", out_path], capsys)
    assert code == 0, err
    assert out == "" and err == ""
    h, b, depth = parse_output(out_path.read_text(encoding="utf-8"))
    b_ref, depth_ref = python_trace(table, FIELD_OE)
    np.testing.assert_array_equal(h, FIELD_OE)
    np.testing.assert_allclose(b, b_ref, rtol=1e-9, atol=1e-9 * 9200.0)
    np.testing.assert_array_equal(depth, depth_ref)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["field.csv", "traced.csv"]


def test_trace_in_si_units(tmp_path, capsys, table, files):
    """Curves in A/m and T, field in A/m: B comes out in T, equal to the Oe/G result converted."""
    field_am = FIELD_OE * A_PER_M
    field = write_field(tmp_path / "field_am.csv", field_am)
    code, out, err = run_main(["trace", files["si"], field], capsys)
    assert code == 0, err
    h, b_t, depth = parse_output(out)
    np.testing.assert_array_equal(h, field_am)  # H is echoed in the file's unit
    b_ref_g, depth_ref = python_trace(table, FIELD_OE)
    np.testing.assert_allclose(b_t * G_PER_T, b_ref_g, rtol=1e-9, atol=1e-9 * 9200.0)
    np.testing.assert_array_equal(depth, depth_ref)
    assert np.max(np.abs(b_t)) < 1.0  # tesla, not gauss


@pytest.mark.slow
def test_initial_direction(tmp_path, capsys, table, files):
    """On a field starting at 0.0, --initial-direction up starts on the ascending major branch
    (curve 1 at X = H + H_tip) and down on the descending one (its mirror image)."""
    field_values = np.array([0.0, 0.2, 0.4])
    field = write_field(tmp_path / "field.csv", field_values)
    results = {}
    for direction in ("up", "down"):
        code, out, err = run_main(
            ["trace", files["cgs"], field, "--initial-direction", direction], capsys)
        assert code == 0, err
        results[direction] = parse_output(out)
        b_ref, depth_ref = python_trace(
            table, field_values, initial_increment=1.0 if direction == "up" else -1.0)
        np.testing.assert_allclose(results[direction][1], b_ref, rtol=1e-9, atol=1e-9 * 9200.0)
        np.testing.assert_array_equal(results[direction][2], depth_ref)
    ascending = float(table.evaluate(0, 0.0 + 0.5924))
    assert ascending < -100.0  # below zero at H = 0: the loop has a coercive field
    assert results["up"][1][0] == pytest.approx(ascending, rel=1e-6)
    assert results["down"][1][0] == pytest.approx(-ascending, rel=1e-6)
    # without the option, the first change in H (upward here) decides
    code, out, err = run_main(["trace", files["cgs"], field], capsys)
    assert code == 0
    np.testing.assert_array_equal(parse_output(out)[1], results["up"][1])


@pytest.mark.slow
def test_capacity_is_passed_through(tmp_path, capsys, table, files):
    field = write_field(tmp_path / "nested.csv", NESTED_OE)
    code, out, err = run_main(["trace", files["cgs"], field, "--capacity", "4"], capsys)
    assert code == 0, err
    _, b, depth = parse_output(out)
    b_ref, depth_ref = python_trace(table, NESTED_OE, capacity=4)
    np.testing.assert_allclose(b, b_ref, rtol=1e-9, atol=1e-9 * 9200.0)
    np.testing.assert_array_equal(depth, depth_ref)
    assert depth.max() <= 4
    assert "overflow" in err and str(field) in err  # the health warning names the field file
    assert all(line.startswith("hystjax: warning:") for line in err.splitlines())
    # the default capacity keeps the whole nest: deeper stack, different B
    code, out, err = run_main(["trace", files["cgs"], field], capsys)
    assert code == 0 and err == ""
    _, b_big, depth_big = parse_output(out)
    assert depth_big.max() > 4
    assert not np.allclose(b_big, b)


def test_plot_writes_a_png(tmp_path, capsys, files):
    field = write_field(tmp_path / "field.csv", FIELD_OE)
    png = tmp_path / "loop.png"
    out_csv = tmp_path / "out.csv"
    code, out, err = run_main(["trace", files["cgs"], field, "-o", out_csv, "--plot", png], capsys)
    assert code == 0, err
    data = png.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert len(data) > 1000
    assert out_csv.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["field.csv", "loop.png", "out.csv"]


@pytest.mark.slow
def test_console_script_end_to_end(tmp_path, table, files):
    script = Path(sys.executable).parent / "hystjax"
    if not script.exists():
        pytest.skip(f"console script {script} is not installed")
    field = write_field(tmp_path / "field.csv", FIELD_OE)
    out_path = tmp_path / "out.csv"
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    proc = subprocess.run([str(script), "trace", str(files["cgs"]), str(field), "-o", str(out_path)],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    h, b, depth = parse_output(out_path.read_text(encoding="utf-8"))
    b_ref, depth_ref = python_trace(table, FIELD_OE)
    np.testing.assert_array_equal(h, FIELD_OE)
    np.testing.assert_allclose(b, b_ref, rtol=1e-9, atol=1e-9 * 9200.0)
    np.testing.assert_array_equal(depth, depth_ref)


# ---------------------------------------------------------------------------------------------
# check


def test_check_a_fine_table(capsys, files):
    code, out, err = run_main(["check", files["cgs"]], capsys)
    assert code == 0, err
    assert err == ""
    assert str(files["cgs"]) in out
    assert "11 curves of degree 7" in out
    assert "decreases" not in out and "not above" not in out


def test_check_reports_the_dip(capsys, files):
    code, out, err = run_main(["check", files["dipped"]], capsys)
    assert code == 0, err
    lines = out.splitlines()
    findings = hystjax.check_curves(hystjax.load_curves(files["dipped"]))
    assert findings
    for finding in findings:
        assert any(finding in line for line in lines)
    assert any("curve 4" in line and "decreas" in line for line in lines), out


# ---------------------------------------------------------------------------------------------
# Bad input: exit status 2, one line on stderr naming the file, never a traceback


def _field(text):
    def make(tmp_path, files):
        path = tmp_path / "field_bad.csv"
        path.write_text(text, encoding="utf-8")
        return ["trace", files["cgs"], path], [str(path)]
    return make


def _bad_curves(text, command="trace"):
    def make(tmp_path, files):
        path = tmp_path / "curves_bad.json"
        path.write_text(text, encoding="utf-8")
        field = write_field(tmp_path / "field.csv", FIELD_OE)
        argv = ["trace", path, field] if command == "trace" else ["check", path]
        return argv, [str(path)]
    return make


def _args(*extra, names=()):
    def make(tmp_path, files):
        field = write_field(tmp_path / "field.csv", FIELD_OE)
        resolved = [str(tmp_path / e) if isinstance(e, Path) else e for e in extra]
        return ["trace", files["cgs"], field, *resolved], [str(tmp_path / n) for n in names]
    return make


def _missing(which):
    def make(tmp_path, files):
        missing = tmp_path / "does_not_exist.xyz"
        field = write_field(tmp_path / "field.csv", FIELD_OE)
        argv = {"field": ["trace", files["cgs"], missing], "curves": ["trace", missing, field],
                "check": ["check", missing]}[which]
        return argv, [str(missing)]
    return make


def _raw(*argv):
    def make(tmp_path, files):
        return list(argv), []
    return make


BAD_INPUT = [
    ("missing-column-H", _field("X,Y\n0.0,1\n0.1,2\n"), ["'H'"]),
    ("non-numeric-value", _field("H\n0.0\n0.1\nabc\n"), ["line 4"]),
    ("nan-value", _field("H\n0.0\nnan\n0.2\n"), ["line 3"]),
    ("infinite-value", _field("H\n0.0\n-inf\n"), ["line 3"]),
    ("empty-value", _field("H,t\n0.0,0\n,1\n"), ["line 3"]),
    ("empty-file", _field(""), ["empty"]),
    ("header-only", _field("H\n"), ["rows"]),
    ("one-row-only", _field("H\n0.1\n"), ["rows"]),
    ("missing-field-file", _missing("field"), []),
    ("missing-curves-file", _missing("curves"), []),
    ("check-missing-curves-file", _missing("check"), []),
    ("bad-curves-format-tag",
     _bad_curves('{"format": "other", "units": {"H": "Oe", "B": "G"}, "tip": {"H": 1, "B": 1}, '
                 '"coefficients": [[-1, 1], [0, 1], [2, 0]]}'), ["format"]),
    ("bad-curves-ordering",
     _bad_curves('{"format": "hystjax-reference-curves/1", "units": {"H": "Oe", "B": "G"}, '
                 '"tip": {"H": 1, "B": 1}, "coefficients": [[-1, 1], [3, 1], [2, 0]]}'),
     ["row 3"]),
    ("bad-curves-json", _bad_curves('{"format": '), ["JSON"]),
    ("check-bad-curves-unit",
     _bad_curves('{"format": "hystjax-reference-curves/1", "units": {"H": "Oe", "B": "mT"}, '
                 '"tip": {"H": 1, "B": 1}, "coefficients": [[-1, 1], [0, 1], [2, 0]]}', "check"),
     ["units.B"]),
    ("output-folder-missing", _args("-o", Path("no_such_folder/out.csv"),
                                    names=["no_such_folder/out.csv"]), []),
    ("plot-folder-missing", _args("--plot", Path("no_such_folder/p.png"),
                                  names=["no_such_folder/p.png"]), []),
    ("unknown-option", _args("--frobnicate"), ["--frobnicate"]),
    ("capacity-2", _args("--capacity", "2"), ["capacity", "2"]),
    ("capacity-not-int", _args("--capacity", "four"), ["capacity"]),
    ("bad-direction", _args("--initial-direction", "sideways"), ["initial-direction"]),
    ("no-command", _raw(), []),
    ("unknown-command", _raw("fly"), ["fly"]),
    ("trace-without-field", _raw("trace", "curves.json"), ["FIELD.csv"]),
]


@pytest.mark.parametrize("case_id,make,words", BAD_INPUT, ids=[c[0] for c in BAD_INPUT])
def test_bad_input_gives_one_line_error(tmp_path, capsys, files, case_id, make, words):
    argv, names = make(tmp_path, files)
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run_main(argv, capsys)
    assert "Traceback" not in out + err, err
    assert code == 2, (code, err)
    assert out == ""
    assert err.count("\n") == 1 and err.endswith("\n"), repr(err)
    assert err.startswith("hystjax: error:"), err
    for name in names:
        assert name in err, (name, err)
    for word in words:
        assert word in err, (word, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no output was written


@pytest.mark.slow
def test_bad_input_via_subprocess(tmp_path, files):
    """`python -m hystjax.cli` with a non-numeric field value and with a missing curves file."""
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    field = tmp_path / "field.csv"
    field.write_text("H\n0.0\n0.1x\n", encoding="utf-8")
    missing = tmp_path / "missing.json"
    for argv, name in (
        (["trace", str(files["cgs"]), str(field)], str(field)),
        (["check", str(missing)], str(missing)),
    ):
        proc = subprocess.run([sys.executable, "-m", "hystjax.cli", *argv],
                              capture_output=True, text=True, timeout=120, env=env)
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stdout + proc.stderr
        assert proc.stdout == ""
        lines = proc.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("hystjax: error:"), proc.stderr
        assert name in lines[0]


# Regressions: inputs that once escaped as tracebacks (the reasons say how).


def test_non_utf8_curves_file(tmp_path, capsys):
    path = tmp_path / "binary.json"
    path.write_bytes(b"\xff\xfe\x00\x01")
    code, out, err = run_main(["check", path], capsys)
    assert "Traceback" not in err
    assert code == 2 and err.count("\n") == 1 and str(path) in err


def test_plot_with_unsupported_suffix(tmp_path, capsys, files):
    field = write_field(tmp_path / "field.csv", FIELD_OE)
    plot = tmp_path / "plot.txt"
    code, out, err = run_main(["trace", files["cgs"], field, "-o", tmp_path / "o.csv",
                               "--plot", plot], capsys)
    assert "Traceback" not in err
    assert code == 2 and err.startswith("hystjax: error:") and str(plot) in err


def test_output_is_an_existing_folder(tmp_path, capsys, files):
    field = write_field(tmp_path / "field.csv", FIELD_OE)
    target = tmp_path / "a_folder"
    target.mkdir()
    code, out, err = run_main(["trace", files["cgs"], field, "-o", target], capsys)
    assert "Traceback" not in err
    assert code == 2 and err.count("\n") == 1 and err.startswith("hystjax: error:")
    assert str(target) in err
