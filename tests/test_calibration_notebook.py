"""Execute notebooks/calibration.ipynb twice at small size, as a user would, and check what it
computed and what it says: known parameters recovered from noisy synthetic envelopes, the
Quetzal-1 flight set-up (the paper's table; the flight fit itself is not run at small size), the
known-answer check, every figure shown inline, and every number its text quotes."""

from __future__ import annotations

import io
import json
import math
import re

import notebook_runner
import numpy as np
import pytest
from matplotlib.figure import Figure

from fitting import calibrate as cal
from hystjax import design, presets

pytestmark = pytest.mark.slow  # notebooks, fits, end-to-end runs

NAME = "calibration.ipynb"
OUT = "output/calibration"


def test_notebook_is_nbformat_4():
    notebook_runner.assert_nbformat_4(NAME)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The notebook run twice in one folder; (the last run's namespace, the folder)."""
    ns = notebook_runner.run_once_per_module(NAME, tmp_path_factory)
    return ns, ns.folder


def test_identifiability(run):
    s = run[0]["summary"]
    assert s["small"] is True
    # the true scale within 3 Gauss-Newton sigma and within 5 %, the moment within 3 sigma
    true, fitted, sigma = 0.7, s["ident_values"]["rod_moment_scale"], s["ident_sigma"]["rod_moment_scale"]
    assert abs(fitted - true) < 3 * sigma and fitted == pytest.approx(true, rel=0.05)
    assert abs(s["ident_values"]["residual_moment_x_A_m2"] - 0.5) < 3 * s["ident_sigma"]["residual_moment_x_A_m2"]
    assert 0.1 < s["ident_rms_deg"] < 0.3  # the residuals are the 0.2 deg noise


def test_known_answer_check(run):
    ns = run[0]
    s = ns["summary"]
    # the known answer comes back within the notebook's criterion (2 sigma) and within 5 %
    assert s["known_answer"] == 2.2
    assert abs(s["known_scale"] - 2.2) <= 2.0 * s["known_sigma"]
    assert s["known_scale"] == pytest.approx(2.2, rel=0.05)
    # six targets (X, Y, Z in the first and the last hour); the last row is the model's own
    # envelope at the known answer
    obs = ns["check_obs"]
    assert obs.interval_s == 3600.0 and list(obs.segment) == [0, 5]
    assert np.isfinite(obs.values).sum() == 6
    np.testing.assert_array_equal(obs.values[1], ns["truth_env"][-1])
    first, last = s["known_envelope_first"], s["known_envelope_last"]
    assert all(20.0 < v < 30.0 for v in first)  # released at +/-25 deg/s per axis
    assert last[2] < first[2]  # the rods have started to damp the tumble


def test_flight_case_is_set_up_from_the_paper_and_not_run_at_small_size(run):
    ns = run[0]
    assert ns["flight_fit"] is None and ns["summary"]["flight_fitted"] is None
    obs = ns["flight_obs"]  # read back from the CSV the notebook wrote
    # Alvarez et al. 2023: about 25 deg/s per axis after deployment, 3.5 deg/s a week later
    assert obs.quantity == "rates" and obs.interval_s == 12 * 3600.0
    np.testing.assert_array_equal(obs.values[0], [25.0, 25.0, 25.0])
    np.testing.assert_array_equal(obs.values[1, :2], [3.5, 3.5])
    assert math.isnan(obs.values[1, 2])  # Z at the end of the week is not fitted
    assert obs.segment[-1] + 1 == obs.num_segments and obs.num_segments * obs.interval_s == 7 * 86400.0
    assert ns["flight_observed"] == 5
    # the release: the transverse rate (turning between X and Y) and Z both 25 deg/s
    x, y, z = ns["preset"]["initial"]["rates_orbital_deg_s"]
    assert math.hypot(x, y) == pytest.approx(25.0) and z == 25.0
    # a week at the flight step, one parameter, secant: three runs per evaluation
    assert ns["flight_steps"] == round(7 * 86400.0 / ns["config"].dt)
    assert ns["flight_runs"] == 3
    # the notebook's spacecraft is the quetzal1 preset apart from the release
    edited = dict(ns["preset"], initial=presets.get("quetzal1")["initial"])
    assert edited == presets.get("quetzal1")


def _figure_cells(nb) -> set[int]:
    return {i for i, c in enumerate(nb["cells"])
            if c["cell_type"] == "code" and re.search(r"\bnew_figure\(", "".join(c["source"]))}


def test_every_figure_shows_inline(run):
    ns, folder = run
    shown = notebook_runner.figures(ns)
    cells = _figure_cells(notebook_runner.load(NAME))
    assert len(cells) == 3 and set(shown) == cells
    titles = {}
    for i in cells:
        (fig,) = shown[i]
        assert isinstance(fig, Figure)
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"
        ax = fig.axes[0]
        assert ax.get_ylim()[0] == 0.0  # envelopes drawn from zero
        titles[i] = (ax.get_title(), ax.get_legend_handles_labels()[1])
    flight_title, flight_labels = next(t for t in titles.values() if "flight observations" in t[0])
    assert "not run" in flight_title
    assert {"observed X", "observed Y", "observed Z"} <= set(flight_labels)
    check_title, check_labels = next(t for t in titles.values() if "Known-answer" in t[0])
    assert "NOT flight data" in check_title and "observed Z" in check_labels
    for name in ("identifiability.png", "quetzal1-flight.png", "known-answer-check.png"):
        assert (folder / OUT / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_files_under_output(run):
    ns, folder = run
    out = folder / OUT
    assert {p.name for p in out.iterdir()} == {
        "synthetic-observations.csv", "identifiability.png", "quetzal1-observations.csv",
        "quetzal1-flight.png", "known-answer-check.json", "known-answer-check.png"}
    assert cal.read_observations(out / "synthetic-observations.csv").values.shape == (24, 1)
    saved = json.loads((out / "known-answer-check.json").read_text())
    assert saved["values"]["rod_moment_scale"] == pytest.approx(ns["summary"]["known_scale"])


def _markdown() -> str:
    """The markdown cells' text: code spans, heading and list numbers, section references and
    names with digits taken out, whitespace collapsed."""
    parts = []
    for c in notebook_runner.load(NAME)["cells"]:
        if c["cell_type"] == "markdown":
            text = "".join(c["source"])
            text = re.sub(r"`[^`]*`", "`", text)
            text = re.sub(r"(?m)^(#+ )\d+[a-d]?\.", r"\1", text)
            text = re.sub(r"(?m)^\d+\. ", "", text)
            parts.append(text)
    text = " ".join(" ".join(parts).split())
    text = re.sub(r"\b(in|section) [1-3][a-d]\b", "", text)
    for name in ("Quetzal-1", "HyMu-80", "1-sigma", "J. Small Satellites 12(2), 2023", "the 1964"):
        text = text.replace(name, "")
    return text


def test_every_number_in_the_text_is_checked(run):
    """Each number the markdown quotes, with the check that backs it; no other number may appear."""
    ns = run[0]
    obs, rod = ns["flight_obs"], ns["preset"]["spacecraft"]["rods"][0]
    inch_mm = presets.INCH * 1e3
    readme = (notebook_runner.NOTEBOOKS.parent / "README.md").read_text()

    def rod_formula():  # M / B = pole factor x V / (4 pi) emu per gauss, 1 emu = 1e-3 A m^2
        length_cm, diameter_cm = rod["length_in"] * 2.54, rod["diameter_in"] * 2.54
        volume_cm3 = math.pi * diameter_cm**2 / 4 * length_cm
        assert design.rod_moment_per_gauss(length_cm / 100, diameter_cm / 100, 0.73) == pytest.approx(
            0.73 * volume_cm3 / (4 * math.pi) * 1e-3)

    nwl_rod = presets.get("nwl")["spacecraft"]["rods"][0]
    quoted = {
        # the paper (Alvarez et al. 2023), as the notebook's observation table holds it
        "about ±25 °/s to ±3.5 °/s per axis within one week of deployment":
            lambda: (obs.values[0].tolist() == [25.0] * 3 and obs.values[1, :2].tolist() == [3.5] * 2
                     and obs.num_segments * obs.interval_s == 7 * 86400.0),
        "The 1U CubeSat": lambda: "1U CubeSat" in ns["preset"]["description"],
        # the README's measurement of the same computation
        "about 50 minutes on 2 CPU cores": lambda: "about 50 min on 2" in " ".join(readme.split()),
        "the whole week three times per evaluation": lambda: ns["flight_runs"] == 3,
        # measured on 2 cores (a first run: compiling included); the bound catches a regression
        "about a minute each on 2 CPU cores": lambda: max(ns["ident"].seconds, ns["known"].seconds) < 120,
        "the paper's ±25 °/s envelope": lambda: math.hypot(*ns["preset"]["initial"]["rates_orbital_deg_s"][:2])
            == pytest.approx(25.0) and ns["preset"]["initial"]["rates_orbital_deg_s"][2] == 25.0,
        "pole factor × volume / 4π": rod_formula,
        # the GE report's pole factor, for its 60 in x 0.11 in rods (the nwl preset's)
        "the GE report's 0.73": lambda: rod["pole_factor"] == design.GE_POLE_FACTOR == 0.73,
        "l/d = 545 rods": lambda: round(nwl_rod["length_in"] / nwl_rod["diameter_in"]) == 545,
        "\"about 0.7\"": lambda: "about 0.7 of the" in design.rods.__doc__,
        "(25 °/s, from the paper)": lambda: obs.values[0].tolist() == [25.0] * 3,
        "the paper's 3.5 °/s": lambda: obs.values[1, :2].tolist() == [3.5] * 2 and math.isnan(obs.values[1, 2]),
        "2n + 1 vmapped runs": lambda: ns["flight_runs"] == 2 * len(ns["flight_specs"]) + 1,
        # scale 1 is the preset's rods as they are
        "A scale above 1": lambda: cal.parameter(ns["params"], "rod_moment_scale").initial == 1.0,
        "two 95 × 1 mm": lambda: (len(ns["preset"]["spacecraft"]["rods"]) == 2
                                  and round(rod["length_in"] * inch_mm, 9) == 95.0
                                  and round(rod["diameter_in"] * inch_mm, 9) == 1.0),
        "the release's 25 °/s on each axis": lambda: ns["check_obs"].values[0].tolist() == [25.0] * 3,
        "the model's own first hour lies within that row's sigma of it":
            lambda: bool(np.all(np.abs(ns["truth_env"][0] - 25.0) < ns["check_obs"].sigma[0])),
        "starts from 1": lambda: [p.initial for p in ns["check_specs"]] == [1.0],
        "within 2 sigma": lambda: ns["known_z"] <= 2.0,
    }
    text = _markdown()
    for phrase, check in quoted.items():
        assert phrase in text, f"the notebook no longer says {phrase!r}: update this test"
        assert check() is not False, phrase
        text = text.replace(phrase, "")
    assert not re.findall(r"\S*\d\S*", text), "a number in the text that this test does not check"
