"""Presets (plain data, every assumption labelled), the embedded placeholder tables, and the
`hystjax simulate` command."""

import csv
import json
import math

import jax
import numpy as np
import pytest

import hystjax
from hystjax import design, presets, simulator
from hystjax.cli import main

PNG = b"\x89PNG\r\n\x1a\n"


def test_embedded_tables_are_what_the_fitting_tools_make():
    """The shipped tables equal a fresh run of fitting.defaults (the surrogate through the GE
    pipeline and eq. 6 stretch; the HyMu-80 datasheet path), pass check_curves, and say so."""
    from fitting import defaults

    assert set(presets.EMBEDDED_CURVES) == set(defaults.EMBEDDED)
    for name, make in defaults.EMBEDDED.items():
        fresh, provenance = make()
        shipped = presets.embedded_curves_file(name)
        # The curves' values over their range, not the raw coefficients: a degree-7 fit's
        # coefficients cancel each other, so the least-squares solve's rounding (which differs
        # between CPUs and BLAS kernels: 1.7e-9 relative in one coefficient on an AMD EPYC)
        # moves them far more than the curves (1e-8 G; tolerance 1e-9 B_tip, or 1e-9 relative
        # where a curve runs far beyond B_tip past its usable range).
        x = np.linspace(0.0, 2.0 * float(fresh.h_tip), 401)
        values = lambda c: np.asarray(hystjax.curves.polyval(c[:, None, :], x[None, :]))  # noqa: E731
        np.testing.assert_allclose(values(shipped.curves.coefficients), values(fresh.coefficients),
                                   rtol=1e-9, atol=1e-9 * float(fresh.b_tip))
        assert float(shipped.curves.h_tip) == pytest.approx(float(fresh.h_tip), rel=1e-12)
        assert float(shipped.curves.b_tip) == pytest.approx(float(fresh.b_tip), rel=1e-12)
        assert shipped.provenance == provenance and "SYNTHETIC" in provenance
        assert hystjax.check_curves(shipped.curves) == []
    aem = presets.embedded_curves("surrogate-aem4750")
    # the report's stretch: 8 kG x 1.15, tip field near the report's 0.5924 Oe
    assert float(aem.b_tip) == pytest.approx(1.15 * 8000.0, rel=0.01)
    assert float(aem.h_tip) == pytest.approx(0.5924, rel=0.02)
    hymu = presets.embedded_curves("datasheet-hymu80-rod-95x1mm")
    # a 95 x 1 mm rod: sheared almost to B = H_e / D_M (D_M = 4.71e-4 Oe/G)
    assert float(hymu.h_tip) == pytest.approx(0.6, rel=1e-12) and 0.9 * 0.6 / 4.71e-4 < float(hymu.b_tip) < 0.6 / 4.71e-4


def test_presets_are_plain_data_with_labelled_assumptions():
    for name, preset in presets.PRESETS.items():
        assert preset["name"] == name
        assert json.loads(json.dumps(preset)) == preset  # plain data
        assert preset["assumed"], name
        copy = presets.get(name)
        copy["orbit"]["perigee_km"] += 1.0
        assert presets.PRESETS[name]["orbit"]["perigee_km"] != copy["orbit"]["perigee_km"]


def test_nwl_preset_matches_the_report():
    params, config, initial, run = presets.build(presets.get("nwl"))
    sc = params.spacecraft
    # section 3.3: two 60 in x 0.11 in rods per axis, 0.5428 dyne cm / (Oe G) each,
    # 80.067e-6 ft lb / (Oe kG) per pair
    np.testing.assert_allclose(sc.rod_moment_per_gauss, 5.428e-4, rtol=2e-4)
    pair = 2 * float(sc.rod_moment_per_gauss[0])
    assert design.a_m2_per_gauss_to_ft_lb_per_oe_kg(pair) == pytest.approx(80.067e-6, rel=2e-4)
    np.testing.assert_allclose(sc.rod_axes, [[0, 1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1]])
    inertia = np.asarray(sc.inertia)
    assert inertia[0, 0] < inertia[1, 1] / 100  # boom along X: the minimum-inertia axis
    # the field at perigee reaches about 0.55 Oe (section 4.3.1.2), with the dipole of 1964
    config = simulator.SimConfig(dt=30.0, steps_per_save=2, magnetic=False)
    s0 = simulator.initial_state(params, config, **initial)
    n = int(3 * float(params.orbit.period) / 60)
    _, obs = jax.jit(simulator.simulate, static_argnums=(1, 3))(params, config, s0, n)
    b_max_oe = np.max(np.linalg.norm(np.asarray(obs["field_body"]), axis=1)) * 1e-5  # 1 Oe = 1e5 nT
    assert 0.53 < b_max_oe < 0.56


def test_simulator_defaults_are_the_main_jobs_settings():
    """SimConfig() runs what `hystjax simulate` runs on the nwl preset (README: dt 10 s, a save
    every minute, the dipole field, the stage coupling), so library and command agree."""
    run = presets.get("nwl")["run"]
    config = simulator.SimConfig()
    assert (config.dt, config.steps_per_save, config.field, config.rod_update) == (10.0, 6, "dipole", "stage")
    assert (run["dt_s"], run["steps_per_save"], run["field"], run["rod_update"]) == (10.0, 6, "dipole", "stage")
    assert config.gravity_gradient and config.magnetic


def test_quetzal1_preset_builds_the_papers_spacecraft():
    """The preset's magnet, rod constant and release rates; its motion is checked against an
    independent integrator in test_oracles.test_quetzal1_tumble_matches_an_independent_integrator."""
    params, config, initial, run = presets.build(presets.get("quetzal1"))
    np.testing.assert_allclose(params.spacecraft.residual_moment, [0, 0, 0.74])
    # 95 mm x 1 mm rod: 0.73 V / (4 pi) emu per G
    v_cm3 = math.pi * 0.05**2 * 9.5
    np.testing.assert_allclose(params.spacecraft.rod_moment_per_gauss, 0.73 * v_cm3 / (4 * math.pi) * 1e-3, rtol=1e-9)
    s0 = simulator.initial_state(params, config, **initial)
    np.testing.assert_allclose(np.linalg.norm(s0.omega), math.radians(25.0) * math.sqrt(3), rtol=1e-2)


@pytest.mark.slow
def test_simulate_command_writes_documented_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["simulate", "--orbits", "0.5", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 0, err
    with (out / "trajectory.csv").open() as fh:
        rows = [row for row in csv.reader(fh) if not row[0].startswith("#")]
    header = rows[0]
    assert header[0] == "t [s]" and "off_vertical [deg]" in header and "rod4_B [G]" in header
    assert all("[" in h and h.endswith("]") for h in header)
    data = np.array(rows[1:], dtype=float)
    t = data[:, 0]
    summary = json.loads((out / "summary.json").read_text())
    period = summary["orbit_period_s"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(0.5 * period, abs=5.0)  # within half a 10 s step
    assert summary["health"] == {"overflow_count": [0, 0, 0, 0], "beyond_tip_count": [0, 0, 0, 0],
                                 "nonfinite_state": False}
    assert summary["whole_orbits"] == 0 and summary["off_vertical_max_deg_per_orbit"] == []
    ov = data[:, header.index("off_vertical [deg]")]
    assert summary["off_vertical_max_deg_run"] == pytest.approx(np.max(ov), abs=1e-9)
    assert summary["preset"]["name"] == "nwl" and "SYNTHETIC" in summary["curves_provenance"]
    for png in ("angles.png", "envelope.png", "rods_bh.png"):
        assert (out / png).read_bytes()[:8] == PNG
    assert not list(out.glob("*.partial"))


@pytest.mark.parametrize(
    "argv,word",
    [
        (["--orbits", "-1"], "--orbits"),
        (["--orbits", "nan"], "--orbits"),
        (["--dt", "0"], "--dt"),
        (["--preset", "apollo"], "apollo"),
        (["--field", "quadrupole"], "quadrupole"),
        (["--steps-per-save", "0"], "--steps-per-save"),
        (["--curves", "missing.json"], "missing.json"),
    ],
)
def test_simulate_bad_arguments_give_one_line_errors(tmp_path, capsys, argv, word):
    rc = main(["simulate", "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("hystjax: error:") and word in err
    assert "Traceback" not in err


def test_simulate_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["simulate", "--out", str(f)]) == 2
    assert "not a folder" in capsys.readouterr().err
