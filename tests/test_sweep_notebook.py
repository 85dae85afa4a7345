"""Execute notebooks/sweep.ipynb (small size) twice in the same folder, as a user who runs it
again, and check what it computed, what it displayed and the numbers its prose quotes.

``notebook_runner`` runs the code cells in order in a fresh namespace per run, in a temporary
folder, with the matplotlib Agg backend, and records what each cell displays; no Jupyter needed.
"""

from __future__ import annotations

import re

import notebook_runner
import numpy as np
import pytest
from matplotlib.figure import Figure

from hystjax import presets, sweep

pytestmark = pytest.mark.slow  # notebooks, fits, end-to-end runs

NAME = "sweep.ipynb"


def test_notebook_is_nbformat_4():
    notebook_runner.assert_nbformat_4(NAME)


@pytest.fixture(scope="module")
def ns(tmp_path_factory):
    """The namespace of the notebook's second run (the first ran in the same folder)."""
    return notebook_runner.run_once_per_module(NAME, tmp_path_factory)


def _cells(kind):
    return {
        i: "".join(c["source"])
        for i, c in enumerate(notebook_runner.load(NAME)["cells"])
        if c["cell_type"] == kind
    }


def test_the_second_run_resumes_every_sweep(ns):
    assert ns["SMALL"] is True
    # the second run computed no chunk of any sweep: each was read back from its folder
    ran = ns["CHUNKS_RUN"]
    assert ran and all(chunks == [] for chunks in ran.values()), ran
    # section 5 deleted one chunk file and resumed: that chunk alone ran, with the same numbers
    assert ns["summary"]["resume_ran"] == [0] and ns["summary"]["resume_identical"] is True
    assert str(ns["OUT"]) == "output/sweep"
    out = ns.folder / ns["OUT"]
    for label in ran:
        for name in (
            "manifest.json",
            "summary.json",
            "results.npz",
            "members.csv",
            "settling.png",
            "envelopes.png",
            "outcomes.png",
        ):
            assert (out / label / name).is_file(), (label, name)
    for png in (
        out / "nwl-rod-scale" / "rod_scale.png",
        out / "quetzal1-release" / "rods_on_off.png",
    ):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_figure_shows_inline(ns):
    shown = notebook_runner.figures(ns)
    makers = {
        i for i, src in _cells("code").items() if "new_figure(" in src or "sweep_figures(" in src
    }
    assert makers and set(shown) == makers, (sorted(shown), sorted(makers))
    for figs in shown.values():
        for fig in figs:
            assert isinstance(fig, Figure)
            assert all(ax.has_data() for ax in fig.axes if ax.get_label() != "<colorbar>")


def test_boom_releases(ns):
    s = ns["summary"]
    # releases within 20 deg of the vertical never turn over and never cross the horizon, and
    # keep a smaller libration than releases at random attitudes (gravity gradient holds them)
    assert s["vertical"]["fraction_inverted"] == 0.0
    assert s["vertical_max_envelope_deg"] < 60.0
    assert np.median(s["vertical_final_amplitude_deg"]) < np.median(s["so3_final_amplitude_deg"])
    # random attitudes: a good share of the members swing through large angles
    assert np.max(s["so3_final_amplitude_deg"]) > 90.0
    assert s["rod_scale"]["nonfinite"] == 0
    # the medians printed are summary.json's p50 (numpy's "lower" method: a member's own value)
    so3 = ns["so3"]
    p50 = so3.summary["final_amplitude_deg"]["p50"]
    assert p50 in so3.members["final_amplitude_deg"]
    assert p50 == np.sort(so3.members["final_amplitude_deg"])[(so3.summary["n"] - 1) // 2]


def test_magnet_vehicle_with_and_without_rods(ns):
    s = ns["summary"]
    q, q0 = ns["q"], ns["q0"]
    # the rods-off run has the same releases: the same attitude and rate draws, the rods at 0
    for key in ("q_bo", "rates_deg_s"):
        np.testing.assert_array_equal(q.members[key], q0.members[key])
    assert np.all(q0.members["rod_moment_scale"] == 0) and np.all(q.members["rod_moment_scale"] > 0)
    # quetzal1 is judged by its rate. With rods every fast tumble (the faster half) loses peak
    # rate faster than without them; without them the magnet only exchanges energy with the
    # field and the peak rate stays within 1 %
    assert s["quetzal_metric"] == "rate" and s["quetzal_nonfinite"] == 0
    fast = np.asarray(s["quetzal_fast"])
    rods, no_rods = np.asarray(s["quetzal_ratio_rods"]), np.asarray(s["quetzal_ratio_no_rods"])
    assert fast.sum() >= 2
    assert np.all(rods[fast] < no_rods[fast] - 0.002)
    assert np.all(np.abs(no_rods[fast] - 1.0) < 0.01)
    assert np.all(np.asarray(s["quetzal_envelope_max_rate_deg_s"]) < 50.0)


def test_stack_overflows_are_measured(ns):
    # small mode gives quetzal1 short stacks, so some overflow; the notebook reruns those members
    # with four times the capacity, where none overflows, and reports how much the results moved
    health = ns["HEALTH"]
    q = ns["q"]
    over = np.flatnonzero(q.members["overflow_count"].sum(-1) > 0)
    assert over.size and q.summary["health"]["members_with_overflow"] == over.size
    check = health["quetzal1-release"]
    np.testing.assert_array_equal(check["members"], over)
    redo = check["rerun"]
    assert np.all(redo["overflow_count"] == 0)
    assert redo["max_stack_depth"].max() > ns["spec_q"].capacity  # it needed the room
    assert 0 < check["max_relative_envelope_difference"] < 0.05
    assert check["matters"] is False  # what the notebook prints about them
    assert health["nwl-release"] is None  # the boom sweeps did not overflow: nothing to rerun


def _crossing_is_above_90():
    # max / min off-vertical in one orbit: librating upright, crossing the horizon (twice),
    # librating upside-down
    emax = np.array([[40.0], [120.0], [100.0], [175.0]])
    emin = np.array([[5.0], [30.0], [80.0], [150.0]])
    crossed = (emax >= 90) & (emin <= 90)
    near = sweep.nearer_vertical_envelope_deg(
        {"envelope_max_off_vertical_deg": emax, "envelope_min_off_vertical_deg": emin}
    )
    return bool(np.array_equal(near > 90, crossed)) and np.array_equal(
        near[:, 0], [40, 120, 100, 30]
    )


def test_the_numbers_in_the_prose_hold(ns):
    """Every number in the markdown is a section or equation number, a citation, or a value
    checked here against the code or the source it quotes."""
    from fitting.cases.quetzal1 import QUETZAL1_FLIGHT

    text = " ".join(" ".join(_cells("markdown").values()).split())
    quetzal = presets.get("quetzal1")
    quoted = {
        "0.74 A m^2": quetzal["spacecraft"]["residual_moment_A_m2"] == [0.0, 0.0, 0.74],
        "from about 25 to 3.5 deg/s per axis within a week": QUETZAL1_FLIGHT
        == {"initial_deg_s": 25.0, "final_deg_s": 3.5, "days": 7.0},
        "a 60 s step": ns["DT_S"] == 60.0 and ns["SMALL"],
        "eqs. 40-44": True,  # the report's equations of the conversion constant H_DC
        # the angle from the nearer vertical: above 90 deg exactly when the boom crossed the horizon
        "a value above 90 deg means that the boom crossed the horizon": _crossing_is_above_90(),
        "Alvarez et al. 2023": True,  # the citation of the flight record
    }
    for phrase, holds in quoted.items():
        assert phrase in text, phrase
        assert holds, phrase
    rest = text
    for phrase in quoted:
        rest = rest.replace(phrase, "")
    numbers = set(re.findall(r"\d+(?:\.\d+)?", rest))
    sections = {str(i) for i in range(1, 6)}  # "## 1." ... "## 5." (and the 1 of quetzal1, 1U)
    assert numbers <= sections, f"numbers in the prose that no test checks: {numbers - sections}"
    assert ns["PRESET"] == "nwl" and ns["PRESET_Q"] == "quetzal1"  # the vehicles the prose names
    assert sweep.DEFAULT_ANGLE_THRESHOLD_DEG == ns["spec_so3"].angle_threshold_deg
