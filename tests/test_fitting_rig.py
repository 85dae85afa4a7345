"""fitting.rig and `hystjax fit --format rig`: a table from measured major loops only.

A synthetic round trip against a known Preisach rod (always runs), then the USST-RADSAT rig's
1 Hz recordings from ../shared (skipped when it is absent): fitted on the six 3.92 Oe runs, the
table predicts the four 3.31 Oe runs."""

import numpy as np
import pytest
from conftest import shared_path

import hystjax
from fitting import rig, surrogate
from fitting.readers import LoopDataWarning
from hystjax import cli

#: a sheared, nearly linear rod loop like the rig's (B range ~12 kG over +-3.9 Oe)
TRUE = surrogate.PreisachParams(w_irr_g=1500.0, hc_median_oe=0.2, sigma_ln=0.8, sigma_u_oe=0.6,
                                mu_i=1400.0, b_s_g=12000.0)


def _loop(model, amp, n=200, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    phase = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    h = -amp * np.cos(phase)  # starts at the negative peak, like a folded rig cycle
    i_max = n // 2
    b = np.empty(n)
    b[: i_max + 1] = model.major_ascending(h[: i_max + 1], amp)
    b[i_max + 1:] = model.major_descending(h[i_max + 1:], amp)
    b = b + noise * rng.standard_normal(n)
    return rig.RigLoop(source=f"synthetic {amp} Oe", h_oe=h, b_g=b, i_max=i_max, frequency_hz=1.0,
                           n_cycles=1, pickup_sign=1, air_flux=0.0, drift_g_per_s=0.0, closure=0.0)


def test_round_trip_predicts_a_smaller_loop_of_the_known_rod():
    """Fitted on a noisy 3.9 Oe loop of a known rod, the model's parameters come back, and the
    table's traced steady loops at other amplitudes follow the true ones within 2 % of the B
    swing. Their *areas* (the energy per cycle) are far less certain: this loop is thin (its
    B gap is ~1 % of its swing), so a 1 % error in B is a large error in area. Measured traced /
    true area at 1.0, 2.0, 2.5, 3.0, 3.3, 3.6, 3.9 Oe: 0.96, 0.95, 1.36, 0.85, 0.48, 0.81, 1.23
    (the table's major loop constrained not to cross itself); the 3.3 Oe loop turns at 0.90
    B_tip, between curves 3 and 4, where the degree-7 table is least accurate for loops that end
    at an earlier reversal. The small loops, inside the region the table fits well, are within
    6 %."""
    model = surrogate.PreisachModel(TRUE)
    fitted_on = _loop(model, 3.9, noise=20.0)
    table, fit = rig.rig_table(fitted_on)
    assert fit.rms_g < 25.0  # the noise level: the model family contains the truth
    assert fit.params.hc_median_oe == pytest.approx(TRUE.hc_median_oe, rel=0.05)
    assert fit.params.w_irr_g == pytest.approx(TRUE.w_irr_g, rel=0.05)
    ratios = []
    for amp in (1.0, 2.0, 3.0, 3.3, 3.6):
        pred = rig.predict_loop(table, _loop(model, amp))
        assert pred.rms_g < 0.02 * pred.b_range_g, amp
        ratios.append(pred.area_ratio)
    assert all(0.4 < r < 1.5 for r in ratios)
    assert abs(ratios[0] - 1.0) < 0.06 and abs(ratios[1] - 1.0) < 0.06  # 1.0 and 2.0 Oe
    with pytest.raises(ValueError, match="exceeds the table's tip"):
        rig.predict_loop(table, _loop(model, 4.5))


@pytest.mark.slow
def test_rod_models_fitted_to_rig_loops_predict_a_loop_left_out():
    """Every rod model fitted to steady loops (fitting.models.fit_rig_model) of the known rod at
    3.9 and 2.0 Oe, each loop left out in turn and traced from the other: the Preisach table,
    whose grid spans the larger loop, predicts the 3.0 Oe loop of the same rod within 2 % of
    its swing when fitted on both."""
    from fitting import models

    model = surrogate.PreisachModel(TRUE)
    loops = [_loop(model, 3.9, n=120), _loop(model, 2.0, n=120)]
    fit = models.fit_rig_model("preisach", loops)
    assert fit.rms_g < 0.005 * np.ptp(loops[0].b_g)
    third = _loop(model, 3.0, n=120)
    ex = models.rig_experiments([third])
    b = np.asarray(ex.compare(models.traced(fit.model, ex.fields, ex.direction)))
    err = (b - ex.measured)[ex.compared > 0]
    assert np.sqrt(np.mean(err**2)) < 0.02 * np.ptp(third.b_g)
    cv = models.cross_validate_rig("flatley-henretty", loops, steps=10)
    assert [n for n, _ in cv.held_out] == ["synthetic 3.9 Oe", "synthetic 2.0 Oe"]
    assert all(np.isfinite(e) for _, e in cv.held_out)


def _rig_loops(numbers):
    folder = shared_path("data", "usst-rod-loops", "data-2021-11-29")
    return [rig.read_rig_csv(folder / f"scope_{n}.csv") for n in numbers]


def test_rig_table_predicts_the_other_amplitude_within_the_run_to_run_scatter():
    """Measured (this test's numbers): B RMS error 113-187 G of a 10.5 kG swing (<= 1.8 %); the
    traced 3.31 Oe loop area 1734 G Oe against the four runs' 1411 +- 690 G Oe (mean, std) --
    the recordings at one amplitude scatter by +-50 % in area, so the table cannot be judged
    more finely than that."""
    fitted_on = _rig_loops(range(153, 159))
    others = _rig_loops(range(149, 153))
    table, _ = rig.rig_table(fitted_on)
    preds = [rig.predict_loop(table, loop) for loop in others]
    for pred in preds:
        assert pred.rms_g < 0.025 * pred.b_range_g
    areas = np.array([loop.area_g_oe for loop in others])
    traced_area = np.mean([p.area_ratio * a for p, a in zip(preds, areas, strict=True)])
    assert abs(traced_area - areas.mean()) < areas.std()
    # and the loops it was fitted to: the mean area is reproduced
    fit_areas = np.array([loop.area_g_oe for loop in fitted_on])
    traced = np.mean([rig.predict_loop(table, loop).area_ratio * a for loop, a in zip(fitted_on, fit_areas, strict=True)])
    assert traced == pytest.approx(fit_areas.mean(), rel=0.15)


@pytest.mark.slow
def test_fit_command_rig_compares_the_models_on_the_other_amplitude(tmp_path, capsys):
    """`hystjax fit --format rig --model all` on two 3.92 Oe and two 3.31 Oe runs: each
    recording is left out and predicted from the other three, and the command names the best."""
    folder = shared_path("data", "usst-rod-loops", "data-2021-11-29")
    out = tmp_path / "rig.json"
    rc = cli.main(["fit", "--format", "rig", *(str(folder / f"scope_{n}.csv") for n in (149, 150, 153, 154)),
                   "--model", "all", "--out", str(out)])
    printed = capsys.readouterr().out
    print(printed)
    assert rc == 0
    for name in ("ge1964", "preisach", "flatley-henretty", "jiles-atherton"):
        assert (tmp_path / f"rig-{name}.json").is_file()
        hystjax.read_model_file(tmp_path / f"rig-{name}.json")
    assert "best on the recordings left out of its fit: " in printed


def test_fit_command_rig_format(tmp_path, capsys):
    folder = shared_path("data", "usst-rod-loops", "data-2021-11-29")
    out = tmp_path / "rig.json"
    rc = cli.main(["fit", "--format", "rig", str(folder / "scope_153.csv"), str(folder / "scope_154.csv"),
                   "--out", str(out), "--plot", str(tmp_path / "rig.png")])
    assert rc == 0 and out.exists() and (tmp_path / "rig.png").stat().st_size > 10_000
    from hystjax.curves import read_curves_file

    loaded = read_curves_file(out)
    table = loaded.curves
    assert table.num_curves == 11 and float(table.h_tip) == pytest.approx(3.92, abs=0.03)
    assert hystjax.check_curves(table) == []
    assert "rig recording(s)" in loaded.provenance and "Preisach" in loaded.provenance
    printed = capsys.readouterr().out
    assert "scope_153.csv" in printed and "area traced/measured" in printed


@pytest.mark.parametrize("extra, message", [
    (["--demag", "1e-5"], "--demag does not apply"),
    (["--stretch", "auto"], "--stretch does not apply"),
    (["--rx-ohm", "-3"], "--rx-ohm"),
])
def test_fit_command_rig_refuses_options_that_do_not_apply(tmp_path, capsys, extra, message):
    rc = cli.main(["fit", "--format", "rig", str(tmp_path / "scope_1.csv"), "--out", str(tmp_path / "t.json"), *extra])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_fit_command_rig_missing_file_and_unknown_folder(tmp_path, capsys):
    rc = cli.main(["fit", "--format", "rig", str(tmp_path / "scope_1.csv"), "--out", str(tmp_path / "t.json")])
    err = capsys.readouterr().err
    assert rc == 2 and "scope_1.csv" in err and "--rx-ohm" in err and len(err.strip().splitlines()) == 1
    rc = cli.main(["fit", "--format", "rig", str(tmp_path / "scope_1.csv"), "--rx-ohm", "100",
                   "--out", str(tmp_path / "t.json")])
    err = capsys.readouterr().err
    assert rc == 2 and "scope_1.csv" in err and "cannot read" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "scope_2.csv"
    bad.write_text("x,y,z\n1,2,3\n")
    rc = cli.main(["fit", "--format", "rig", str(bad), "--rx-ohm", "100", "--out", str(tmp_path / "t.json")])
    err = capsys.readouterr().err
    assert rc == 2 and str(bad) in err and not (tmp_path / "t.json").exists()


def test_predict_loop_clips_a_loop_slightly_beyond_the_tip_with_a_warning(curves):
    """Recordings scatter: a loop 2 % beyond the table's tip is traced with its field clipped to
    the tip (and a warning); 6 %, beyond the 5 % tolerance, is refused."""
    h_tip = float(curves.h_tip)
    loop = _loop(surrogate.PreisachModel(TRUE), 1.02 * h_tip)
    with pytest.warns(LoopDataWarning, match="exceeds the table's tip .* clipped"):
        pred = rig.predict_loop(curves, loop)
    path = np.tile(np.clip(loop.h_oe, -h_tip, h_tip), 4)
    want = np.asarray(hystjax.trace(curves, path, initial_increment=1.0).b)[-loop.h_oe.size:]
    np.testing.assert_allclose(pred.b_traced_g, want - want.mean(), atol=1e-9)
    np.testing.assert_array_equal(pred.h_oe, loop.h_oe)  # the measured field, unclipped
    with pytest.raises(ValueError, match="exceeds the table's tip .* by 6 %, more than the 5 %"):
        rig.predict_loop(curves, _loop(surrogate.PreisachModel(TRUE), 1.06 * h_tip))


# ---------------------------------------------------------------------------------------------
# Corrupted recordings through `hystjax fit --format rig`

RX = 9.9  # ohm, the 2021-11-29 folder's


def _recording(path, amp=3.9, cycles=3, per_cycle=100):
    """A 1 Hz recording of the TRUE rod at amplitude ``amp`` (Oe) as the USST-RADSAT scope
    writes it: V1 = Rx H / n, V2 = -N2 pi r^2 dB/dt, cells in millivolts ('-5.0E-03')."""
    t = np.arange(cycles * per_cycle) / per_cycle - 0.5
    phase = 2 * np.pi * (t - t[0])
    h = -amp * np.cos(phase)
    m = surrogate.PreisachModel(TRUE)
    b = np.where(np.sin(phase) >= 0, m.major_ascending(h, amp), m.major_descending(h, amp))
    v1 = RX * h * 1000.0 / (4 * np.pi) / 1.0e4
    v2 = -2929.0 * np.pi * 0.5e-3**2 * np.gradient(b * 1e-4, t)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("x-axis,1,2\nsecond,Volt,Volt\n" + "".join(
        f"{a:+.4E},{x * 1e3:+.1f}E-03,{y * 1e3:+.1f}E-03\n" for a, x, y in zip(t, v1, v2)))
    return path


def _variant(src, dst, edit):
    lines = src.read_text().splitlines()
    rows = edit([line.split(",") for line in lines[2:]])
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text("\n".join(lines[:2] + [",".join(r) for r in rows]) + "\n")
    return dst


def _cut_last_ch2(rows):
    """The last row's CH2 cell cut before its exponent: '-5.0E-03' -> '-5.0' (volts)."""
    rows[-1][2] = rows[-1][2].split("E")[0]
    return rows


def _source(kind, tmp_path):
    """A recording in a folder named like the 2021-11-29 one (so its Rx is known)."""
    if kind == "synthetic":
        return _recording(tmp_path / "made" / "scope_1.csv")
    return shared_path("data", "usst-rod-loops", "data-2021-11-29", "scope_153.csv")


@pytest.mark.parametrize("kind", ["synthetic", "real"])
def test_fit_command_rig_refuses_swapped_channels(tmp_path, capsys, kind):
    bad = _variant(_source(kind, tmp_path), tmp_path / "data-2021-11-29" / "scope_9.csv",
                   lambda rows: [[r[0], r[2], r[1]] for r in rows])
    out = tmp_path / "t.json"
    rc = cli.main(["fit", "--format", "rig", str(bad), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and not out.exists()
    assert err[0].startswith(f"hystjax: error: {bad}: B swings by")
    assert "saturation" in err[0] and "swapped" in err[0]


@pytest.mark.parametrize("kind", ["synthetic", "real"])
def test_fit_command_rig_warns_of_a_cut_last_row(tmp_path, capsys, kind):
    """A last row cut from millivolts to volts is dropped with a warning line; the table is the
    one of the recording without that row (its tip is that recording's peak field)."""
    src = _source(kind, tmp_path)
    cut = _variant(src, tmp_path / "data-2021-11-29" / "scope_8.csv", _cut_last_ch2)
    without = rig.read_rig_csv(_variant(src, tmp_path / "data-2021-11-29" / "scope_7.csv",
                                            lambda rows: rows[:-1]))
    out = tmp_path / "t.json"
    rc = cli.main(["fit", "--format", "rig", str(cut), "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    n_lines = len(cut.read_text().splitlines())
    warning = [line for line in captured.err.splitlines() if line.startswith("hystjax: warning:")]
    assert len(warning) == 1 and warning[0].startswith(f"hystjax: warning: {cut}: line {n_lines}, CH2:")
    assert "row dropped" in warning[0]
    table = hystjax.load_curves(out)
    assert float(table.h_tip) == pytest.approx(np.max(np.abs(without.h_oe)), rel=1e-9)
