"""Execute notebooks/calibration.ipynb end to end (small size) and check what it computed:
a known rod scale recovered from noisy synthetic envelopes, and the Quetzal-1 check case."""

from __future__ import annotations

import json

import notebook_runner
import pytest

from fitting import calibrate as cal


def test_notebook_is_nbformat_4():
    notebook_runner.assert_nbformat_4("calibration.ipynb")


def test_notebook_recovers_known_parameters(tmp_path, monkeypatch):
    namespace = notebook_runner.run("calibration.ipynb", tmp_path, monkeypatch)
    s = namespace["summary"]
    assert s["small"] is True
    # identifiability: the true scale within 3 Gauss-Newton sigma and within 5 %
    true, fitted, sigma = 0.7, s["ident_values"]["rod_moment_scale"], s["ident_sigma"]["rod_moment_scale"]
    assert abs(fitted - true) < 3 * sigma and fitted == pytest.approx(true, rel=0.05)
    assert 0.1 < s["ident_rms_deg"] < 0.3  # the residuals are the 0.2 deg noise
    # Quetzal-1 small case: the known answer, and the tumble slows down over the 6 h
    assert s["quetzal_scale"] == pytest.approx(cal.SMALL_TRUE_SCALE, rel=0.15)
    assert abs(s["quetzal_scale"] - cal.SMALL_TRUE_SCALE) < 3 * s["quetzal_sigma"]
    first, last = s["quetzal_envelope_first"], s["quetzal_envelope_last"]
    assert all(20.0 < v < 30.0 for v in first)  # released at +/-25 deg/s per axis
    assert last[2] < first[2]  # the rods have started to damp the tumble
    for name in s["charts"]:
        png = tmp_path / name
        assert png.exists() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for name in s["files"]:
        assert (tmp_path / name).exists()
    saved = json.loads((tmp_path / "quetzal1" / "quetzal1-calibration.json").read_text())
    assert saved["rod_moment_scale"] == pytest.approx(s["quetzal_scale"])
    assert cal.read_observations(tmp_path / "synthetic-observations.csv").values.shape == (24, 1)
