"""Execute notebooks/fitting.ipynb end to end (small size) and check what it computed.

The code cells are run in order with ``exec`` in one fresh namespace, in a temporary folder,
with the matplotlib Agg backend; no Jupyter needed.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import notebook_runner

SHARED_RIG = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "usst-rod-loops"


def test_notebook_is_nbformat_4():
    notebook_runner.assert_nbformat_4("fitting.ipynb")


def test_notebook_fits_stretches_and_validates(tmp_path, monkeypatch):
    namespace = notebook_runner.run("fitting.ipynb", tmp_path, monkeypatch)
    assert namespace["SMALL"] is True
    s = namespace["summary"]

    # the surrogate is clean: nothing dropped; its 8 kG loop's tip is the model's 8027 G
    assert s["n_dropped"] == 0
    assert s["b_tip_g"] == pytest.approx(8027.0, abs=1.0)
    # Appendix II residuals: measured 134 G worst (curve 1, constrained not to cross the
    # descending branch), 1.7 % of B_tip
    assert s["fit_max_error_g"] < 150.0
    # the plain degree-7 fit dips after the curves' start (check_curves finds it); the
    # monotonic fit does not
    assert s["n_findings_plain"] > 0 and s["n_findings"] == 0

    # curves.json: the stretched 11-curve table with the report's 9.2 kG tip (F = 1.15 of 8027 G)
    import hystjax

    table = hystjax.load_curves(tmp_path / s["curves_file"])
    assert table.num_curves == 11
    assert float(table.b_tip) == pytest.approx(9200.0, rel=0.01)
    assert float(table.b_tip) == pytest.approx(1.15 * s["b_tip_g"], rel=1e-9)
    assert float(table.h_tip) == pytest.approx(0.4054 / s["stretch_c"], rel=1e-3)

    # held-out minor branch traced through the fitted table: measured max 249 G, RMS 153 G
    assert s["held_out_max_g"] < 280.0
    assert s["held_out_rms_g"] < 180.0
    assert all(math.isfinite(v) for v in s["joint_held_out"])
    # held-out histories from the known model's rod response (small mode): FORCs and minor
    # branches within 5 % (pipeline) and 6 % (joint) of B_tip; random histories, whose reversals
    # near the tips the tracer follows least well, within 6.5 % (measured 488 and 489 G, 6.1 %)
    for group, pipe_limit, joint_limit in (("FORCs across the range", 0.05, 0.06),
                                           ("descending minor branches", 0.05, 0.06),
                                           ("random histories", 0.065, 0.065)):
        pipe_max, pipe_rms, joint_max, joint_rms = s["holdout"][group]
        assert pipe_max < pipe_limit * s["b_tip_g"], (group, pipe_max)
        assert joint_max < joint_limit * s["b_tip_g"], (group, joint_max)

    for name in s["charts"]:
        png = tmp_path / name
        assert png.exists() and png.stat().st_size > 10_000
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "fit.png" in s["charts"]
    if SHARED_RIG.is_dir():
        assert "rig_loop.png" in s["charts"]
        assert s["rig"]["coercivity_oe"] > 0 and s["rig"]["remanence_g"] > 0
        # the other amplitude, predicted: B within 2.5 % of its swing, the loop area within the
        # recordings' own scatter (measured 1734 against 1411 +- 690 G Oe)
        assert s["rig"]["rms_fraction"] < 0.025
        mean, std = s["rig"]["area_measured"]
        assert abs(s["rig"]["area_traced"] - mean) < std
    else:
        assert s["rig"] is None
