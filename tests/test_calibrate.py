"""fitting.calibrate and ``hystjax calibrate``: identifiability (known parameters plus noise are
recovered within the stated tolerance), the parameter maps against the tracer, the observation
files' one-line errors, and the command line."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import scenario

import hystjax
from fitting import calibrate as cal
from fitting._programs import _PROGRAMS
from fitting.calibrate.fit import _scan_offsets
from fitting.cases import quetzal1 as q1
from hystjax import presets
from hystjax.cli import main

ROOT = Path(__file__).resolve().parent.parent


def _nwl_problem():
    """nwl at dt 20 s, the off-vertical envelope in quarter-orbit intervals over 6 orbits."""
    nwl = scenario("nwl")
    params, initial = nwl.params, nwl.initial
    config = dataclasses.replace(nwl.config, dt=20.0)
    interval = round(float(params.orbit.period) / 4 / 20.0) * 20.0
    return params, config, initial, interval


@pytest.mark.slow
def test_calibration_recovers_known_rod_scale_and_residual_moment():
    """Identifiability: observations simulated with rod_moment_scale 0.7 and a residual moment
    of 0.5 A m^2 along the boom, plus 0.2 deg Gaussian noise, are fitted from (1, 0).
    Tolerance: within 3 Gauss-Newton sigma, and the scale within 5 % (measured: 0.6987 +/-
    0.024 and 0.528 +/- 0.19 A m^2, correlation +0.55; the optimum lies 5e-8 from a kink, so the
    sigma are those of central differences)."""
    params, config, initial, interval = _nwl_problem()
    truth = {"rod_moment_scale": 0.7, "residual_moment_x_A_m2": 0.5}
    probe = cal.Observations("off_vertical", interval, np.arange(24), np.ones((24, 1)))
    setup = cal.make_setup(config, probe, sample_s=60.0)
    clean = np.asarray(jax.jit(lambda v: cal.predict(v, params, initial, setup, probe.segment))(truth))
    noisy = clean + np.random.default_rng(0).normal(0.0, 0.2, clean.shape)
    obs = cal.Observations("off_vertical", interval, probe.segment, noisy, 0.2, "synthetic")
    specs = [cal.parameter(params, "rod_moment_scale"),
             cal.parameter(params, "residual_moment_x_A_m2", initial=0.0, scale=1.0)]
    res = cal.calibrate(params, config, initial, obs, specs, adam_steps=5, learning_rate=0.1,
                        lbfgs_steps=15, sample_s=60.0, tol=1e-7)
    print("\n" + res.report())
    assert res.stages == ("adam", "lbfgs") and res.derivative == "forward"
    assert res.cost[-1] < 0.2 * res.cost[0]
    for name, true in truth.items():
        assert abs(res.values[name] - true) < 3.0 * res.sigma[name], name
    assert res.values["rod_moment_scale"] == pytest.approx(0.7, rel=0.05)
    assert 0.005 < res.sigma["rod_moment_scale"] < 0.05
    # the residuals are at the noise level (0.2 deg), not below, not far above
    assert 0.1 < res.rms < 0.3
    assert abs(res.correlation[0, 1]) < 0.9 and res.correlation[0, 0] == pytest.approx(1.0)


@pytest.mark.slow
def test_an_optimum_on_a_kink_takes_its_uncertainty_from_central_differences():
    """The README's calibrate example (nwl at dt 20 s, examples/nwl-envelope.csv) ends at
    rod_moment_scale 0.6897629935347467, 1e-12 from where a rod's field turns one step earlier
    (at step 125 on one side): the exact derivative there is one side's, and the 1-sigma would
    depend on the side rounding picks. Expected: the Gauss-Newton sigma of central differences
    of the simulated envelope (step 1e-6 of the value, which straddles the kink), computed here
    from ``predict``, whose forward and backward differences differ by over 1 % there."""
    params, config, initial, _ = _nwl_problem()
    obs = cal.read_observations(ROOT / "examples" / "nwl-envelope.csv")
    setup = cal.make_setup(config, obs, sample_s=60.0)
    x = 0.6897629935347467
    f = jax.jit(lambda v: cal.predict({"rod_moment_scale": v}, params, initial, setup, obs.segment))
    step = 1e-6 * x
    below, at, above = (np.asarray(f(v)).ravel() for v in (x - step, x, x + step))
    forward, backward = (above - at) / step, (at - below) / step
    assert np.max(np.abs(forward - backward)) > 0.01 * np.max(np.abs(forward))  # the kink
    central = 0.5 * (forward + backward)
    r = (at - obs.values.ravel()) / obs.sigma.ravel()
    expected = math.sqrt(np.sum(r**2) / (r.size - 1) / np.sum((central / obs.sigma.ravel())**2))

    spec = cal.parameter(params, "rod_moment_scale", initial=x)
    res = cal.calibrate(params, config, initial, obs, [spec], adam_steps=0, lbfgs_steps=0,
                        sample_s=60.0)
    assert res.values["rod_moment_scale"] == x
    assert res.sigma["rod_moment_scale"] == pytest.approx(expected, rel=1e-6)
    assert any("has a kink at the optimum" in note for note in res.notes), res.notes


@pytest.mark.slow
def test_scan_escapes_the_local_minimum_a_plain_fit_stops_in():
    """nwl over 3 orbits only (12 quarter-orbit maxima, 0.2 deg noise, truth 0.7): the misfit of
    rod_moment_scale has local minima (measured on a 0.02 grid: 0.70, 0.82, 0.86, 1.24, 1.28).
    Adam + L-BFGS from 1.2 stops in the one near 0.86; a 7-point scan (factor e either way) with
    the optimisers run from its two best points finds 0.70."""
    params, config, initial, interval = _nwl_problem()
    truth = {"rod_moment_scale": 0.7}
    probe = cal.Observations("off_vertical", interval, np.arange(12), np.ones((12, 1)))
    setup = cal.make_setup(config, probe, sample_s=60.0)
    clean = np.asarray(jax.jit(lambda v: cal.predict(v, params, initial, setup, probe.segment))(truth))
    noisy = clean + np.random.default_rng(0).normal(0.0, 0.2, clean.shape)
    obs = cal.Observations("off_vertical", interval, probe.segment, noisy, 0.2, "synthetic")
    specs = [cal.parameter(params, "rod_moment_scale", initial=1.2)]
    kw = {"adam_steps": 5, "learning_rate": 0.1, "lbfgs_steps": 15, "sample_s": 60.0, "tol": 1e-7}
    plain = cal.calibrate(params, config, initial, obs, specs, **kw)
    assert plain.values["rod_moment_scale"] > 0.78  # a local minimum, near 0.86
    res = cal.calibrate(params, config, initial, obs, specs, scan=7, scan_starts=2, **kw)
    print("\n" + res.report())
    assert res.stages == ("scan", "adam", "lbfgs")
    assert len(res.scan) == 7 and res.scan[3][0]["rod_moment_scale"] == pytest.approx(1.2)  # the initial
    scanned = sorted(v["rod_moment_scale"] for v, _ in res.scan)
    assert scanned[0] == pytest.approx(1.2 * math.exp(-1.0))
    assert scanned[-1] == pytest.approx(1.2 * math.exp(1.0))
    assert res.values["rod_moment_scale"] == pytest.approx(0.7, rel=0.02)
    assert res.cost.min() < plain.cost.min()
    assert any("2 local fits" in n for n in res.notes)
    assert res.to_dict()["scan"][3]["cost"] == pytest.approx(res.scan[3][1])


@pytest.mark.slow
def test_repeated_calibration_reuses_its_programs_and_new_data_do_not(tmp_path):
    """A calibration repeated with the same set-up and data (a notebook cell run again) runs the
    programs compiled the first time and gives the same numbers bit for bit; other observed
    values get programs of their own, not the stale ones. simulated_envelope is predict's
    envelope of every interval, one compiled program for any values."""
    params, config, initial, interval = _nwl_problem()
    probe = cal.Observations("off_vertical", interval, np.arange(2), np.ones((2, 1)))
    setup = cal.make_setup(config, probe, sample_s=60.0)
    direct = jax.jit(lambda v: cal.predict(v, params, initial, setup, probe.segment))
    env = cal.simulated_envelope({"rod_moment_scale": 0.7}, params, config, initial, "off_vertical",
                                 interval, 2, sample_s=60.0)
    np.testing.assert_array_equal(env, np.asarray(direct({"rod_moment_scale": 0.7})))
    other = cal.simulated_envelope({"rod_moment_scale": 1.3}, params, config, initial, "off_vertical",
                                   interval, 2, sample_s=60.0)
    np.testing.assert_array_equal(other, np.asarray(direct({"rod_moment_scale": 1.3})))
    envelopes = [v for k, v in _PROGRAMS.items() if k[0] == "envelope" and k[1] == setup]
    assert len(envelopes) == 1 and envelopes[0]._cache_size() == 1

    obs = cal.Observations("off_vertical", interval, probe.segment, env, 0.2, "synthetic")
    spec = [cal.parameter(params, "rod_moment_scale")]
    kw = {"adam_steps": 2, "learning_rate": 0.1, "lbfgs_steps": 0, "derivative": "secant",
          "sample_s": 60.0}
    first = cal.calibrate(params, config, initial, obs, spec, **kw)
    kept = dict(_PROGRAMS)
    again = cal.calibrate(params, config, initial, obs, spec, **kw)
    assert dict(_PROGRAMS) == kept  # nothing new was built
    (programs,) = [v for k, v in kept.items() if k[0] == "calibrate" and k[2] == setup]
    assert programs.residuals_and_jacobian._cache_size() == 1  # compiled once, run by both
    assert again.values == first.values and np.array_equal(again.cost, first.cost)
    shifted = dataclasses.replace(obs, values=obs.values + 1.0)
    moved = cal.calibrate(params, config, initial, shifted, spec, **kw)
    assert moved.cost[0] != first.cost[0]
    assert np.array_equal(moved.observed, shifted.values)

    # a finished calibration written as JSON reads back as the same result (a notebook reuses
    # its week-long flight fit this way)
    back = cal.CalibrationResult.from_dict(json.loads(json.dumps(first.to_dict())))
    assert back.report() == first.report()
    for field in dataclasses.fields(first):
        a, b = getattr(first, field.name), getattr(back, field.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(b, a)
        else:
            assert b == a, field.name
    with pytest.raises(ValueError, match="not a calibration result.*'sigma_obs'"):
        cal.CalibrationResult.from_dict({k: v for k, v in first.to_dict().items() if k != "sigma_obs"})
    path = tmp_path / "fit.json"
    inputs = {"observations": obs.values, "kw": kw, "dt_s": (config.dt,)}
    assert cal.load_result(path, inputs) is None  # nothing saved yet
    cal.save_result(path, first, inputs)
    assert cal.load_result(path, inputs).report() == first.report()
    assert cal.load_result(path, {**inputs, "dt_s": (2 * config.dt,)}) is None  # other inputs: fit again
    path.write_text('{"inputs": null}')
    with pytest.raises(ValueError, match=r"fit\.json: not a calibration result.*delete it"):
        cal.load_result(path, inputs)
    path.write_text("{")
    with pytest.raises(ValueError, match=r"fit\.json: .*delete it"):
        cal.load_result(path, inputs)


def test_scan_offsets_cover_the_box(nwl):
    one = _scan_offsets(5, 1)
    np.testing.assert_allclose(one[:, 0], [-1.0, -0.5, 0.0, 0.5, 1.0])
    many = _scan_offsets(33, 3)
    assert many.shape == (33, 3) and np.all(many[0] == 0) and np.all(np.abs(many) < 1)
    # a low-discrepancy fill: every octant of the box holds some of the 32 Halton points
    octants = {tuple(row) for row in (many[1:] > 0).astype(int)}
    assert len(octants) == 8
    with pytest.raises(ValueError, match="scan_starts"):
        cal.calibrate(nwl.params, nwl.config, nwl.initial,
                      cal.Observations("off_vertical", 600.0, np.arange(2), np.ones((2, 1))),
                      [cal.parameter(nwl.params, "rod_moment_scale")], scan=3, scan_starts=0)


def test_parameter_maps_act_on_the_traced_loop(nwl, quetzal1):
    params = quetzal1.params  # whatever table the preset names
    table = params.spacecraft.rod_model
    h = 0.5 * float(table.h_tip) * jnp.sin(jnp.linspace(0.0, 12.0, 200))
    base = hystjax.trace(table, h).b

    def traced(name, v, fields):
        curves = cal.apply_parameters(params, {name: v}).spacecraft.rod_model
        return hystjax.trace(curves, fields).b

    # flux stretch F: B_S(H) = F B(H), the same torque as a factor F on the rod constant
    np.testing.assert_allclose(traced("flux_stretch", 1.3, h), 1.3 * base, rtol=1e-10)
    # field stretch S: B_S(H) = B(H / S): the loop S times wider
    np.testing.assert_allclose(traced("field_stretch", 1.5, 1.5 * h), base, rtol=1e-9, atol=1e-6)
    p = cal.apply_parameters(params, {"rod_moment_scale": 0.5, "inertia_xy_kg_m2": 1e-5, "residual_moment_z_A_m2": 0.3})
    np.testing.assert_allclose(p.spacecraft.rod_moment_per_gauss, 0.5 * params.spacecraft.rod_moment_per_gauss)
    assert float(p.spacecraft.inertia[0, 1]) == float(p.spacecraft.inertia[1, 0]) == 1e-5
    assert float(p.spacecraft.residual_moment[2]) == 0.3
    with pytest.raises(ValueError, match="their product"):
        cal.calibrate(params, nwl.config, nwl.initial, cal.Observations("rates", 600.0, [0], [[1.0, 1.0, 1.0]]),
                      [cal.parameter(params, "rod_moment_scale"), cal.parameter(params, "flux_stretch")])


@pytest.mark.parametrize("lower,upper,initial", [(0.0, None, 0.3), (0.1, 2.0, 1.7), (None, 5.0, -2.0),
                                                 (None, None, 0.74)])
def test_bounds_by_reparametrisation(lower, upper, initial):
    p = cal.Parameter("residual_moment_z_A_m2", initial, lower, upper)
    u = p.to_free(initial)
    assert float(p.to_value(u)) == pytest.approx(initial, rel=1e-12)
    for far in (-40.0, 40.0):  # anywhere in free space stays inside the bounds
        v = float(p.to_value(far))
        assert (lower is None or v >= lower) and (upper is None or v <= upper)
    with pytest.raises(ValueError, match="strictly inside"):
        cal.Parameter("rod_moment_scale", 3.0, 0.0, 2.0)
    with pytest.raises(ValueError, match="unknown parameter"):
        cal.Parameter("rod_volume", 1.0)


def test_quetzal1_pieces_are_the_papers_case():
    """The worked case's table is Alvarez et al. 2023 (about 25 deg/s per axis after deployment,
    3.5 deg/s a week later) in 12-h intervals, Z left out at the end; its release gives every
    axis a 25 deg/s envelope; its preset is quetzal1 apart from the release."""
    obs = q1.quetzal1_observations()
    assert obs.quantity == "rates" and obs.interval_s == 12 * 3600.0
    t0, t1 = obs.times_s()
    assert t0.tolist() == [0.0, 156 * 3600.0] and t1[-1] == 7 * 86400.0
    np.testing.assert_array_equal(obs.values, [[25.0, 25.0, 25.0], [3.5, 3.5, np.nan]])
    assert np.isfinite(obs.values).sum() == 5 and obs.sigma[:, 0].tolist() == [2.0, 0.5]
    x, y, z = q1.QUETZAL1_RELEASE_DEG_S
    assert math.hypot(x, y) == pytest.approx(25.0) and z == 25.0 and x == -y
    preset = q1.quetzal1_preset()
    assert preset["initial"]["rates_orbital_deg_s"] == list(q1.QUETZAL1_RELEASE_DEG_S)
    assert dict(preset, initial=presets.get("quetzal1")["initial"]) == presets.get("quetzal1")
    check = q1.quetzal1_settings(small=True)
    assert check["truth"] == {"rod_moment_scale": 2.2}
    assert check["interval_s"] * check["intervals"] == 6 * 3600.0
    small = q1.quetzal1_observations(small=True, final_deg_s=[24.0, 24.5, 23.0])
    np.testing.assert_array_equal(small.values, [[25.0, 25.0, 25.0], [24.0, 24.5, 23.0]])
    assert small.segment.tolist() == [0, 5] and small.interval_s == 3600.0
    with pytest.raises(ValueError, match="final_deg_s"):
        q1.quetzal1_observations(small=True)


GOOD = """# a comment
t_start [h],t_end [h],omega_x_max [deg/s],omega_y_max [deg/s],omega_z_max [deg/s],sigma [deg/s]
0,12,25,25,25,2
156,168,3.5,3.5,,0.5
"""


def test_observation_file_round_trip(tmp_path):
    path = tmp_path / "obs.csv"
    path.write_text(GOOD)
    obs = cal.read_observations(path)
    assert obs.quantity == "rates" and obs.interval_s == 12 * 3600.0
    np.testing.assert_array_equal(obs.segment, [0, 13])
    assert math.isnan(obs.values[1, 2]) and obs.values[1, 0] == 3.5
    np.testing.assert_allclose(obs.sigma[:, 0], [2.0, 0.5])
    cal.write_observations(tmp_path / "again.csv", obs, time_unit="d")
    again = cal.read_observations(tmp_path / "again.csv")
    np.testing.assert_allclose(again.values, obs.values)
    np.testing.assert_array_equal(again.segment, obs.segment)
    assert again.interval_s == pytest.approx(obs.interval_s, rel=1e-12)
    rad = tmp_path / "rad.csv"
    rad.write_text("t_start [min],t_end [min],off_vertical_max [rad]\n0,30,0.5\n30,60,0.25\n")
    r = cal.read_observations(rad)
    assert r.quantity == "off_vertical" and r.interval_s == 1800.0
    np.testing.assert_allclose(r.values[:, 0], np.rad2deg([0.5, 0.25]))


@pytest.mark.parametrize("text,match", [
    ("", "empty file"),
    ("t_start,t_end,omega_x_max\n", r"row 1, field 1: header 't_start' must be 'name \[unit\]'"),
    ("t_start [h],t_end [h],off_vertical_max [deg]\n", "no data rows"),
    ("t_start [yr],t_end [h],off_vertical_max [deg]\n0,1,2\n", "row 1, field t_start: unknown time unit"),
    ("t_start [h],t_end [h],omega_x_max [deg/s]\n0,1,2\n", "need either the three columns"),
    ("t_start [h],t_end [h],off_vertical_max [arcmin]\n0,1,2\n", "field off_vertical_max: unknown unit"),
    ("t_start [h],t_end [h],off_vertical_max [deg]\n0,1,2\n1,2,abc\n", "row 3, field off_vertical_max: 'abc' is not a number"),
    ("t_start [h],t_end [h],off_vertical_max [deg]\n0,1,2\n1,3,2\n", "row 3, field t_end: every interval must be"),
    ("t_start [h],t_end [h],off_vertical_max [deg]\n0,2,2\n3,5,2\n", "row 3, field t_start: 10800 s is not a multiple"),
    ("t_start [h],t_end [h],off_vertical_max [deg]\n2,4,2\n0,2,2\n", "row 3, field t_start: intervals must increase"),
    ("t_start [h],t_end [h],off_vertical_max [deg]\n0,1,-2\n", "row 2, field off_vertical_max: an envelope cannot be negative"),
    ("t_start [h],t_end [h],off_vertical_max [deg],sigma [deg]\n0,1,2,0\n", "row 2, field sigma: must be a positive"),
    ("t_start [h],t_end [h],off_vertical_max [deg],pitch [deg]\n0,1,2,0\n", "row 1, field pitch: unknown column"),
])
def test_bad_observation_files_give_one_line_errors(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(cal.ObservationFileError, match=match) as info:
        cal.read_observations(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(path))


@pytest.mark.slow
def test_cli_calibrate_runs_and_reports(tmp_path, capsys, nwl):
    params = nwl.params
    interval = round(float(params.orbit.period) / 2 / 60.0) * 60.0
    obs = tmp_path / "obs.csv"
    obs.write_text(f"t_start [s],t_end [s],off_vertical_max [deg]\n0,{interval},38\n{interval},"
                   f"{2 * interval},36\n{2 * interval},{3 * interval},35\n")
    out = tmp_path / "out"
    code = main(["calibrate", str(obs), "--preset", "nwl", "--dt", "60", "--sample", "120",
                 "--fit", "rod_moment_scale=0.8", "--adam-steps", "2", "--lbfgs-steps", "2",
                 "--scan", "3", "--scan-starts", "2", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "rod_moment_scale" in captured.out and "1-sigma" in captured.out
    assert "scan of 3 starting points" in captured.out and "2 local fits" in captured.out
    summary = json.loads((out / "calibration.json").read_text())
    assert summary["names"] == ["rod_moment_scale"] and summary["values"]["rod_moment_scale"] > 0
    assert len(json.loads((out / "calibration-log.json").read_text())["history"]) >= 2
    assert cal.read_observations(out / "predicted.csv").values.shape == (3, 1)


@pytest.mark.parametrize("args,match", [
    (["--fit", "rod_volume"], "--fit 'rod_volume': unknown parameter"),
    (["--fit", "rod_moment_scale=abc"], "initial value 'abc' is not a number"),
    (["--fit", "rod_moment_scale=2,0,1"], "not strictly inside"),
    (["--fit", "rod_moment_scale", "--fit", "flux_stretch"], "their product"),
    (["--fit", "rod_moment_scale", "--preset", "tiny"], "--preset 'tiny': unknown"),
    (["--fit", "rod_moment_scale", "--dt", "7"], "not a whole number of steps"),
    (["--fit", "rod_moment_scale", "--dt", "-1"], "--dt -1.0: must be a positive number"),
    (["--fit", "rod_moment_scale", "--rates", "1,2"], "--rates '1,2': expected three"),
    (["--fit", "rod_moment_scale", "--scan", "-3"], "--scan -3: must not be negative"),
    (["--fit", "rod_moment_scale", "--scan-starts", "0"], "--scan-starts 0: must be at least 1"),
    (["--fit", "rod_moment_scale", "--scan-span", "0"], "--scan-span 0.0: must be a positive number"),
])
def test_cli_calibrate_bad_input_exits_2_with_one_line(tmp_path, capsys, args, match):
    obs = tmp_path / "obs.csv"
    obs.write_text("t_start [s],t_end [s],off_vertical_max [deg]\n0,600,30\n600,1200,29\n")
    code = main(["calibrate", str(obs), "--out", str(tmp_path / "o"), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("hystjax: error: ") and match in err


def test_cli_calibrate_bad_file_exits_2(tmp_path, capsys):
    obs = tmp_path / "obs.csv"
    obs.write_text("t_start [s],t_end [s],off_vertical_max [deg]\n0,600,x\n")
    assert main(["calibrate", str(obs), "--fit", "rod_moment_scale"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "row 2, field off_vertical_max" in err


def test_calibrate_writes_apart_from_simulate_by_default():
    """`hystjax simulate` writes ./out; a calibration must not land in (or clear) the same folder."""
    from hystjax.cli import _build_parser

    sim = _build_parser().parse_args(["simulate"])
    fit = _build_parser().parse_args(["calibrate", "obs.csv", "--fit", "rod_moment_scale"])
    assert fit.out == "calibration" and fit.out != sim.out


@pytest.mark.slow
def test_example_observations_are_what_the_tool_makes(tmp_path, monkeypatch):
    """examples/nwl-envelope.csv (the README's OBS.csv) is tools/make_example_observations.py's
    output for the embedded table: the simulator at the known rod_moment_scale 0.7 plus the
    seeded noise; regenerate it when the table changes."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_obs", ROOT / "tools" / "make_example_observations.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    monkeypatch.setattr(tool, "PATH", str(tmp_path / "obs.csv"))
    tool.main()
    fresh = cal.read_observations(tmp_path / "obs.csv")
    shipped = cal.read_observations(ROOT / "examples" / "nwl-envelope.csv")
    np.testing.assert_allclose(shipped.values, fresh.values, rtol=1e-9)
    assert shipped.interval_s == fresh.interval_s and shipped.quantity == "off_vertical"
    assert "Known answer: rod_moment_scale = 0.7" in (ROOT / "examples" / "nwl-envelope.csv").read_text()
