"""The README's main command runs on the shipped examples, and the example table is exactly the
synthetic test table (so it cannot drift from what the tests check)."""

import csv
from pathlib import Path

import numpy as np

import hystjax
from hystjax.cli import main

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def test_example_table_is_the_synthetic_test_table(curves):
    doc = hystjax.read_curves_file(EXAMPLES / "synthetic-curves.json")
    # The fixture refits the table: its least-squares solve rounds differently on different
    # CPUs and BLAS kernels (3.0e-13 relative measured on an AMD EPYC against the file written
    # on another machine), far below any drift of the data or the fit (1e-3 and more).
    np.testing.assert_allclose(doc.curves.coefficients, curves.coefficients, rtol=1e-11)
    assert float(doc.curves.h_tip) == float(curves.h_tip)
    assert "SYNTHETIC" in doc.provenance
    assert hystjax.check_curves(doc.curves) == []


def test_readme_main_command_on_examples(tmp_path, capsys):
    out, png = tmp_path / "trace.csv", tmp_path / "trace.png"
    rc = main(["trace", str(EXAMPLES / "synthetic-curves.json"), str(EXAMPLES / "orbit-field.csv"),
               "-o", str(out), "--plot", str(png)])
    assert rc == 0
    rows = list(csv.DictReader(line for line in out.open() if not line.startswith("#")))
    field = [float(r["H"]) for r in csv.DictReader((EXAMPLES / "orbit-field.csv").open())]
    assert len(rows) == len(field) == 4000
    b = np.array([float(r["B"]) for r in rows])
    assert np.all(np.abs(b) < 9200.0) and np.ptp(b) > 5000.0  # loops of a useful size
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "warning" not in capsys.readouterr().err


def test_readme_commands_match_ci():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert ci in readme
    first_screen = readme[: readme.index("---")]
    assert ".venv/bin/hystjax simulate\n" in first_screen
    assert ci in first_screen
