"""Execute notebooks/fitting.ipynb the way a user runs it, twice in one folder at small size
(tests/notebook_runner.py), and check what it computed, what it shows and what its prose says.

The rig section reads the USST-RADSAT recordings from ../shared through HYSTJAX_RIG_DATA; where
../shared is absent the variable names a missing folder and the section must say it is skipped.
"""

from __future__ import annotations

import ast
import math
import re

import notebook_runner
import pytest
from conftest import SHARED

pytestmark = pytest.mark.slow  # notebooks, fits, end-to-end runs

NAME = "fitting.ipynb"
RIG = SHARED / "data" / "usst-rod-loops" / "data-2021-11-29"

#: Every number the notebook's markdown may quote, with where it comes from: none is a result of
#: a run (those are printed by the code cells, in sentences).
SOURCED_NUMBERS = {
    "1964": "the GE report's year",
    "4.3.1": "the report's section", "4.3.1.2": "the report's section", "4-1": "the report's table",
    "1.15": "the report's stretch factor F", "9.2": "the report's flight rods' B_tip, kG",
    "8": "the report's (and the surrogate's) 8 kG loop", "11": "the report's 11-curve table",
    "0": "dB/dX >= 0, ... <= 0", "1": "eq. 1, curve 1, section numbers", "2": "2 H_tip, 2M + 1, k >= 2",
    "3": "eq. 3, curves 3, 2M + 3", "4": "eq. 4, section 4", "5": "curve 5, section 5",
    "6": "eq. 6, section 6", "7": "section 7", "180": "degrees of the turn of curve 1 into the descending branch",
}


def _index(cell_id: str) -> int:
    cells = notebook_runner.load(NAME)["cells"]
    return next(i for i, cell in enumerate(cells) if cell["id"] == cell_id)


def test_notebook_is_nbformat_4():
    notebook_runner.assert_nbformat_4(NAME)


def test_notebook_starts_with_the_settings_a_user_changes():
    cells = [c for c in notebook_runner.load(NAME)["cells"] if c["cell_type"] == "code"]
    tree = ast.parse("".join(cells[0]["source"]))
    assigned = []
    for node in tree.body:
        if isinstance(node, ast.Import | ast.ImportFrom) and any(
                alias.name.split(".")[0] in ("jax", "numpy", "hystjax", "fitting") for alias in node.names):
            break  # the settings come before the heavy imports
        if isinstance(node, ast.Assign):
            for target in node.targets:
                names = target.elts if isinstance(target, ast.Tuple) else [target]
                assigned += [n.id for n in names if isinstance(n, ast.Name)]
    assert {"DATA", "H_UNIT", "B_UNIT", "D_M", "STRETCH", "DEGREE", "SMALL", "RIG_FOLDER",
            "OUT"} <= set(assigned), assigned


def test_markdown_quotes_no_number_a_run_computes():
    text = "\n".join("".join(c["source"]) for c in notebook_runner.load(NAME)["cells"]
                     if c["cell_type"] == "markdown")
    numbers = set(re.findall(r"(?<![\w.])\d+(?:[.-]\d+)*", text))
    assert numbers <= set(SOURCED_NUMBERS), sorted(numbers - set(SOURCED_NUMBERS))


def test_notebook_runs_twice_fits_stretches_validates_and_shows_its_figures(tmp_path, monkeypatch,
                                                                            capsys):
    rig_present = RIG.is_dir()
    monkeypatch.setenv("HYSTJAX_RIG_DATA", str(RIG if rig_present else tmp_path / "no-rig-recordings"))
    namespace = notebook_runner.run(NAME, tmp_path, monkeypatch)
    assert namespace["SMALL"] is True
    s = namespace["summary"]

    # the surrogate is clean: nothing dropped; its 8 kG loop's tip is the model's 8027 G
    assert s["n_dropped"] == 0
    assert s["b_tip_g"] == pytest.approx(8027.0, abs=1.0)
    # the four ascending curves stand for table curves 3, 5, 7, 9 (the report's numbering)
    assert namespace["MEASURED_CURVES"] == (1, 3, 5, 7, 9)
    # section 6: the quick run compares the table with Flatley-Henretty on curves left out
    assert set(s["models"]) == {"ge1964", "preisach", "flatley-henretty"}
    assert all(0 < score < 0.1 for score in s["models"].values()), s["models"]
    # Appendix II residuals: measured 134 G worst (curve 1, constrained not to cross the
    # descending branch), 1.7 % of B_tip
    assert s["fit_max_error_g"] < 150.0
    # the report's plain least squares has both faults the prose explains: curves decreasing
    # after their start and a self-crossing major loop; each constraint removes its own fault
    # and the table with both has no finding
    assert s["n_findings_plain"] > 0 and s["n_findings"] == 0
    assert s["plain_decreasing"] and s["plain_crosses"]
    constraints = s["constraints"]
    assert constraints[True, False][2] == [] and constraints[False, True][3] is False
    assert constraints[True, True][1] == 0

    # curves.json: the stretched 11-curve table with the report's 9.2 kG tip (F = 1.15 of 8027 G)
    import hystjax

    table = hystjax.load_curves(tmp_path / s["curves_file"])
    assert table.num_curves == 11
    assert float(table.b_tip) == pytest.approx(9200.0, rel=0.01)
    assert float(table.b_tip) == pytest.approx(1.15 * s["b_tip_g"], rel=1e-9)
    # the unstretched tip H_e = 0.285 Oe (the surrogate file's H_i) + 1.5e-5 Oe/G * 8027 G
    assert float(table.h_tip) == pytest.approx((0.285 + 1.5e-5 * 8027.0) / s["stretch_c"], rel=1e-3)
    assert "SYNTHETIC" in hystjax.read_curves_file(tmp_path / s["curves_file"]).provenance

    # held-out minor branch traced through the fitted table: measured max 250 G, RMS 155 G
    assert s["held_out_max_g"] < 280.0
    assert s["held_out_rms_g"] < 180.0
    assert all(math.isfinite(v) for v in s["joint_held_out"])
    # held-out histories from the known model's rod response (small mode): FORCs and minor
    # branches within 5 % (pipeline) and 6 % (joint) of B_tip; random histories, whose reversals
    # near the tips the tracer follows least well, within 6.5 % (measured 488 and 489 G, 6.1 %)
    for group, pipe_limit, joint_limit in (("FORCs across the range", 0.05, 0.06),
                                           ("descending minor branches", 0.05, 0.06),
                                           ("random histories", 0.065, 0.065)):
        pipe_max, _, joint_max, _ = s["holdout"][group]
        assert pipe_max < pipe_limit * s["b_tip_g"], (group, pipe_max)
        assert joint_max < joint_limit * s["b_tip_g"], (group, joint_max)
    held = {g for g, row in s["holdout"].items() if g != "training"}
    # the sentence under the comparison sorts every held-out group once: lower, higher or the same
    verdicts = s["joint_better"] + s["joint_worse"] + s["joint_same"]
    assert sorted(verdicts) == sorted(held)
    for group in s["joint_better"]:
        assert s["holdout"][group][3] < s["holdout"][group][1]
    for group in s["joint_worse"]:
        assert s["holdout"][group][3] > s["holdout"][group][1]

    # every figure shows inline (the cell displays the Figure) and is also written as a PNG
    charts = ["curves.png", "fit.png"] + (["rig_loops.png"] if rig_present else [])
    assert s["charts"] == charts
    shown = notebook_runner.figures(namespace)
    figure_cells = {_index("fit-09"), _index("fit-15")} | ({_index("fit-17")} if rig_present else set())
    assert set(shown) == figure_cells, shown
    assert all(len(figs) == 1 for figs in shown.values())
    written = {str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file()}
    assert written == {f"output/fitting/{name}" for name in ["curves.json", *charts]}
    for name in charts:
        png = tmp_path / "output" / "fitting" / name
        assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    if rig_present:
        # the folder's README: scope_149..152 at ~250 A/m, scope_153..158 at ~300 A/m; the table
        # is fitted on the larger amplitude and predicts the smaller one
        (group,) = s["rig"]
        assert group["fitted_on"] == [f"scope_{n}.csv" for n in range(153, 159)]
        assert group["files"] == [f"scope_{n}.csv" for n in range(149, 153)]
        assert group["amplitude_oe"] == pytest.approx(250.0 * 4e-3 * math.pi, rel=0.1)
        assert group["coercivity_oe"] > 0 and group["remanence_g"] > 0
        # predicted: B within 2.5 % of its swing, the loop area within the recordings' own
        # scatter (measured 1735 against 1411 +- 690 G Oe)
        assert group["rms_fraction"] < 0.025
        mean, std = group["area_measured"]
        assert abs(group["area_traced"] - mean) < std
    else:
        assert s["rig"] is None
        assert "Section 6 skipped" in capsys.readouterr().out
