"""Execute notebooks/design.ipynb end to end (small size), twice in the same folder as a user's
"Run All" twice would, and check what it computed and that its charts show inline."""

from __future__ import annotations

import notebook_runner
import pytest


def test_notebook_is_nbformat_4():
    notebook_runner.assert_nbformat_4("design.ipynb")


@pytest.mark.slow
def test_notebook_runs_and_sizes_the_hardware(tmp_path, monkeypatch):
    namespace = notebook_runner.run("design.ipynb", tmp_path, monkeypatch)
    assert namespace["SMALL"] is True
    s = namespace["summary"]

    # rods: slender (l/d = 95) and shape-limited well below permalloy saturation; the pole
    # factor of an infinitely permeable 95:1 rod is near Bozorth & Chapin's "about 0.7"
    assert s["rod_l_over_d"] == pytest.approx(95.0)
    assert 0.69 < s["rod_shortening_ratio"] < 0.72
    assert s["rod_load_factor"] * 0.30 < 7000.0
    assert s["rod_peak_moment_a_m2"] == pytest.approx(
        s["rod_shortening_ratio"]
        * (3.14159265 * 0.05**2 * 9.5)
        / (4 * 3.14159265)
        * 1e-3
        * s["rod_load_factor"]
        * 0.30,
        rel=1e-6,
    )
    assert s["rod_eddy_ratio"] > 1e4  # eddy-current drag negligible, as in GE Appendix I

    # coil: NI = m / A exactly; for the same winding weight aluminium needs half copper's power
    # (Glass: "aluminum has a factor-of-two advantage over copper" in power x weight)
    assert s["coil_ampere_turns"] == pytest.approx(s["coil_ampere_turns_si"], rel=1e-9)
    assert s["coil_ampere_turns"] == pytest.approx(20.0, rel=1e-9)
    powers = s["coil_power_w"]
    al = powers["aluminium (Glass Table II)"]
    cu = powers["copper (Glass Table II, derived)"]
    assert al / cu == pytest.approx(0.5, abs=0.03)
    assert 0.0 < al < 1.0  # well under a watt for 20 ampere-turns in 30 g

    # array: a 5 ft Telstar array is uniform to 1 % over about two thirds of its radius, and a
    # Helmholtz pair would need "about 10 feet" (Glass section 7.1)
    assert s["array_uniform_radius_in"] == pytest.approx(2 / 3 * 30.0, rel=0.06)
    assert s["helmholtz_diameter_ft"] == pytest.approx(10.0, rel=0.05)

    for name in s["charts"]:
        png = tmp_path / name
        assert png.exists() and png.stat().st_size > 10_000
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the three charts show inline, below the cell that draws them
    shown = notebook_runner.figures(namespace)
    assert sum(len(f) for f in shown.values()) == 3
    titles = [ax.get_title() for figs in shown.values() for fig in figs for ax in fig.axes]
    assert "Torque-to-weight of cylindrical magnets (eq. 11)" in titles
