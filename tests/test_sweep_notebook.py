"""Execute notebooks/sweep.ipynb end to end (small size) and check what it computed.

The code cells are run in order with ``exec`` in one fresh namespace, in a temporary folder,
with the matplotlib Agg backend; no Jupyter needed.
"""

from __future__ import annotations

import notebook_runner
import numpy as np


def test_notebook_is_nbformat_4():
    notebook_runner.assert_nbformat_4("sweep.ipynb")


def test_notebook_sweeps_nwl_and_quetzal1(tmp_path, monkeypatch):
    ns = notebook_runner.run("sweep.ipynb", tmp_path, monkeypatch)
    assert ns["SMALL"] is True
    s = ns["summary"]

    # releases within 20 deg of the vertical never turn over and keep a smaller libration than
    # releases at random attitudes (gravity gradient holds the boom near the vertical)
    assert s["vertical"]["fraction_inverted"] == 0.0
    assert s["vertical_max_envelope_deg"] < 60.0
    assert np.median(s["vertical_final_amplitude_deg"]) < np.median(s["so3_final_amplitude_deg"])
    # random attitudes: a good share of the members swing through large angles
    assert np.max(s["so3_final_amplitude_deg"]) > 90.0
    assert s["rod_scale"]["nonfinite"] == 0

    # quetzal1 is judged by its rate. The same releases with and without rods: the rods take
    # energy out, so every fast tumble (above 20 deg/s) loses peak rate faster with them; without
    # them the magnet only exchanges energy with the field and the peak rate stays within 1 %
    assert s["quetzal_metric"] == "rate" and s["quetzal_nonfinite"] == 0
    fast = np.asarray(s["quetzal_fast"])
    rods, no_rods = np.asarray(s["quetzal_ratio_rods"]), np.asarray(s["quetzal_ratio_no_rods"])
    assert fast.sum() >= 2
    assert np.all(rods[fast] < no_rods[fast] - 0.002)
    assert np.all(np.abs(no_rods[fast] - 1.0) < 0.01)
    assert np.all(np.asarray(s["quetzal_envelope_max_rate_deg_s"]) < 50.0)

    assert s["resume_identical"] is True
    for folder in ("sweep-nwl-so3", "sweep-nwl-vertical", "sweep-quetzal1"):
        for name in (
            "manifest.json",
            "summary.json",
            "results.npz",
            "settling.png",
            "envelopes.png",
            "outcomes.png",
        ):
            assert (tmp_path / folder / name).exists(), (folder, name)
    assert (tmp_path / "rod_scale.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
