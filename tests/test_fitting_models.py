"""Fitting every rod model to the same branches (fitting.models) and ``hystjax fit --model``.

The recovery test's expected values are the parameters of the model that made the data; the
cross-family test's data come from a Jiles-Atherton rod that no other model can represent."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import CompileCounter, random_histories

from fitting import models, readers
from hystjax import FlatleyHenretty, JilesAtherton, Preisach, read_model_file, tracing
from hystjax.cli import main

SURROGATE = str(Path(__file__).resolve().parent.parent / "fitting" / "data" / "surrogate-al-8kg.csv")
JA_LOOPS = str(Path(__file__).resolve().parent.parent / "examples" / "ja-rod-loops.csv")


def branches_of(truth, h_tip, starts=(-0.6, 0.2), n=60):
    """Measured branches made by tracing ``truth`` (H in Oe, B in G): the major loop both ways
    and ascending curves from the descending branch at the fields ``starts`` x h_tip."""
    up = np.linspace(-h_tip, h_tip, n)
    shapes = [("major-ascending", "major-ascending", up),
              ("major-descending", "major-descending", up[::-1])]
    shapes += [(f"ascending-{f:+.1f}", "ascending", np.linspace(f * h_tip, h_tip, n))
               for f in starts]
    return models.replay(truth, [readers.Branch(name, kind, h, np.zeros_like(h))
                                 for name, kind, h in shapes])


def test_a_flatley_henretty_fit_recovers_the_model_that_made_the_data():
    truth = FlatleyHenretty.create(10_000.0, 3000.0, 0.03)
    data = branches_of(truth, 0.4)
    fit = models.fit_model("flatley-henretty", data)
    print(f"\nrecovered {fit.model}, RMS {fit.rms_g:.2e} G")
    for f in ("b_s", "b_r", "h_c"):
        assert float(getattr(fit.model, f)) == pytest.approx(float(getattr(truth, f)), rel=1e-5)
    assert fit.rms_g < 1e-3


def test_cross_validation_leaves_out_every_branch_but_the_major_ascending_one():
    truth = FlatleyHenretty.create(10_000.0, 3000.0, 0.03)
    data = branches_of(truth, 0.4)
    cv = models.cross_validate("flatley-henretty", data)
    assert [name for name, _ in cv.held_out] == [b.name for b in data[1:]]
    assert cv.score < 1e-6  # the family's own data: every left-out curve is predicted


def test_a_fit_compiles_its_objective_once_and_a_repeated_fit_compiles_nothing():
    """The objective with its gradient is one program, which the L-BFGS steps and their line
    searches call (it is not compiled again inside the step's program); the replays outside the
    step (the errors, the choice among starts) are compiled once per model type and shape; and
    a second fit of the same data (a notebook cell run again) compiles nothing and gives the
    same parameters bit for bit. 50 samples a branch: shapes no other test of this module uses."""
    truth = FlatleyHenretty.create(10_000.0, 3000.0, 0.03)
    data = branches_of(truth, 0.4, n=50)
    objectives_before = models._value_and_grad._cache_size()
    first = models.fit_model("flatley-henretty", data, steps=4)
    assert models._value_and_grad._cache_size() == objectives_before + 1
    with CompileCounter() as compiles:
        again = models.fit_model("flatley-henretty", data, steps=4)
    assert compiles.count == 0
    np.testing.assert_array_equal(again.theta, first.theta)


@pytest.mark.slow
def test_on_a_jiles_atherton_rod_the_jiles_atherton_fit_predicts_best():
    """Data of another family than two of the three models: the comparison must name the
    model that made them, and its held-out error must be near zero."""
    truth = JilesAtherton.create(10_000.0, 0.06, 0.04, 0.0, 0.25, h_tip=0.4)
    data = branches_of(truth, 0.4, starts=(-0.8, -0.4, 0.0, 0.4))
    _, cvs = models.compare(data)
    scores = {cv.name: cv.score for cv in cvs}
    print(f"\nheld-out RMS / B_tip on a Jiles-Atherton rod: {scores}")
    assert min(scores, key=scores.get) == "jiles-atherton"
    assert scores["jiles-atherton"] < 1e-3


def _random_history_error(model, truth, h_tip=0.4, count=10):
    """RMS of ``model``'s B against ``truth``'s along ``count`` random applied-field histories
    inside the major loop of tip ``h_tip`` (Oe), as a fraction of the truth's B_tip."""
    paths = jnp.asarray(random_histories(h_tip, count))
    run = jax.jit(jax.vmap(lambda m, h: tracing.trace(m, h, initial_increment=1.0).b,
                           in_axes=(None, 0)))
    b_true, b_fit = (np.asarray(run(m, paths)) for m in (truth, model))
    return float(np.sqrt(np.mean((b_fit - b_true) ** 2))) / float(truth.tip()[1])


@pytest.mark.slow
def test_on_a_jiles_atherton_rod_a_preisach_fit_predicts_random_histories_within_3_percent():
    """The Preisach table fitted to another family's curves (a Jiles-Atherton rod's major loop
    and four reversal curves), judged on 10 random histories it never saw, traced by the
    Jiles-Atherton rod itself: the issue's target is RMS < 3 % of B_tip (measured 0.71 %); the
    fitted table's minor loops (wiping out, congruency) are Preisach's, the truth's are not,
    which is the error this bounds."""
    truth = JilesAtherton.create(10_000.0, 0.06, 0.04, 0.0, 0.25, h_tip=0.4)
    data = branches_of(truth, 0.4, starts=(-0.8, -0.4, 0.0, 0.4))
    fit = models.fit_model("preisach", data)
    assert isinstance(fit.model, Preisach)
    b_tip = float(truth.tip()[1])
    rms = _random_history_error(fit.model, truth)
    print(f"\nPreisach fit to a Jiles-Atherton rod: random histories RMS {100 * rms:.2f} % of B_tip")
    assert rms < 0.03
    assert fit.rms_g < 0.005 * b_tip  # the curves it was fitted to: within the grid's error


def _steady_loop_area(model, amplitude_oe, samples=240, cycles=3):
    """The area of ``model``'s steady symmetric loop of ``amplitude_oe`` (G Oe: the energy per
    cycle over 4 pi, per unit volume), traced from its major loop at -amplitude for
    ``cycles`` periods, the last one integrated (trapezoids of H dB)."""
    h = -amplitude_oe * np.cos(np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False))
    b = np.asarray(tracing.trace(model, jnp.asarray(np.tile(h, cycles)), initial_increment=1.0).b)
    h, b = np.r_[h, h[0]], np.r_[b[-samples:], b[-samples]]
    return float(np.sum(0.5 * (h[1:] + h[:-1]) * np.diff(b)))


@pytest.mark.slow
def test_a_preisach_fit_takes_its_mean_field_from_a_steady_loop_and_keeps_the_loop_energy(
        tmp_path, capsys):
    """The issue's energy target across families. A Jiles-Atherton rod's small minor loops are
    not congruent (its steady loop at 0.1 of the tip rises 1.16 times its reversal curve over
    the same fields: benchmarks/study_rod_models.py --congruency), which no Preisach model can
    follow: a plain Preisach table fitted to its major loop and reversal curves gives about
    0.76 of its energy per cycle at 0.1 of the tip. examples/ja-rod-loops.csv adds one steady
    loop of that rod (kind ``cycle``, 0.15 of the tip); from it ``hystjax fit --model
    preisach`` chooses the mean field alpha of B = P(H + alpha B). The truth's own loops,
    traced by the Jiles-Atherton rod, at 0.1 ... 1.0 of the tip (none of them fitted) must
    then be within 5 % in energy per cycle, and 10 random histories within 3 % of B_tip."""
    out = tmp_path / "preisach.json"
    assert main(["fit", JA_LOOPS, "--model", "preisach", "--out", str(out)]) == 0
    printed, errors = capsys.readouterr()
    assert "warning" not in errors  # the cycle sets the mean field (no MeanFieldWarning)
    alpha = float(printed.split("mean field alpha ")[1].split()[0])
    model = read_model_file(out).model
    assert isinstance(model, Preisach)
    assert -1e-5 < alpha < 0.0
    assert float(model.d_m) == pytest.approx(-alpha, rel=1e-3)  # D_M 0 of data in H_e, less alpha
    truth = JilesAtherton.create(10_000.0, 0.06, 0.04, 0.0, 0.25, h_tip=0.4)
    ratios = {f: _steady_loop_area(model, f * 0.4) / _steady_loop_area(truth, f * 0.4)
              for f in (0.1, 0.2, 0.3, 0.5, 1.0)}
    print(f"\nalpha {alpha:.4g} Oe/G; energy per cycle, fitted / truth: {ratios}")
    for f, r in ratios.items():
        assert r == pytest.approx(1.0, abs=0.05), f"loop at {f} of the tip"

    assert _random_history_error(model, truth) < 0.03

    # the same branches without the steady loop: no mean field, and the small loop's energy
    # is far off (so the loop, not the rest of the fit, is what meets the target)
    plain = models.fit_model("preisach", [b for b in readers.read_long_csv(JA_LOOPS).branches
                                          if b.kind != "cycle"])
    assert plain.mean_field == 0.0
    assert _steady_loop_area(plain.model, 0.04) / _steady_loop_area(truth, 0.04) < 0.85


def test_the_ge_table_fit_says_it_leaves_the_steady_loops_out(tmp_path, capsys):
    out = tmp_path / "ge.json"
    assert main(["fit", JA_LOOPS, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "the GE table does not use the steady loops (cycle0.15)" in err
    assert read_model_file(out).model.coefficients.shape[0] == 11


@pytest.mark.slow
def test_a_mean_field_the_cycles_do_not_set_is_warned_about():
    """Without the reversal curve from H = 0 (the one that covers the steady loop's fields at
    0.15 of the tip), the other branches' table predicts the loop no better at any alpha: the
    search ends at its range's end, and the fit says so in one line."""
    kept = [b for b in readers.read_long_csv(JA_LOOPS).branches if b.name != "ascending+0.0"]
    with pytest.warns(models.MeanFieldWarning, match="at the end of its range") as caught:
        fit = models.fit_model("preisach", kept)
    assert "\n" not in str(caught[0].message)
    h_tip, b_tip = 0.4, float(kept[0].b_g[-1])
    assert fit.mean_field == pytest.approx(-models.MEAN_FIELD_RANGE * h_tip / b_tip, rel=1e-6)


@pytest.mark.slow
def test_the_preisach_design_is_the_traced_linear_map():
    """fitting.everett's design (a Jacobian of the experiments' traced B, taken once) predicts
    the traced B of any table: B(theta) = offset + jac theta. The experiments' lead-ins turn at
    fields that are grid nodes (-0.4 x 0.4 Oe, node 12 of 41), where a cell of a rounding
    error's length once made the batched trace differ from the unbatched one."""
    from fitting import everett

    truth = JilesAtherton.create(10_000.0, 0.06, 0.04, 0.0, 0.25, h_tip=0.4)
    ex = models.experiments(branches_of(truth, 0.4, starts=(-0.8, -0.4, 0.0, 0.4)))
    d = everett.design(models.traced, ex.fields, ex.direction, ex.h_tip)
    rng = np.random.default_rng(1)
    for _ in range(2):
        theta = rng.normal(size=d.m.shape[1])
        table = jnp.asarray((d.m @ theta).reshape(d.nodes, d.nodes))
        b = np.asarray(models.traced(Preisach(table, jnp.asarray(ex.h_tip), jnp.zeros(())),
                                     ex.fields, ex.direction)).ravel()
        np.testing.assert_allclose(b, d.offset + d.jac @ theta, atol=1e-9 * np.max(np.abs(b)))


@pytest.mark.slow
def test_fit_command_writes_a_preisach_model_file(tmp_path, capsys):
    out = tmp_path / "preisach.json"
    assert main(["fit", SURROGATE, "--demag", "1.5e-5", "--model", "preisach",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    model = read_model_file(out).model
    assert isinstance(model, Preisach)
    # the material's table, fitted to the ring data as measured, and the rod's D_M with it
    assert float(model.d_m) == pytest.approx(1.5e-5, rel=1e-12)
    assert float(model.h_t) == pytest.approx(0.285, abs=1e-3)  # the internal tip field
    ex = models.experiments(list(readers.read_long_csv(SURROGATE).branches), d_m=1.5e-5)
    b = np.asarray(models.traced(model, jnp.asarray(ex.fields), jnp.asarray(ex.direction)))
    rms = float(np.sqrt(np.sum(ex.compared * (b - ex.measured) ** 2) / np.sum(ex.compared)))
    assert f"{rms:7.1f} G" in printed
    assert rms < 0.002 * ex.b_tip  # a Preisach table fits the curves of a Preisach surrogate


def test_fit_command_writes_a_flatley_henretty_model_file(tmp_path, capsys):
    out = tmp_path / "fh.json"
    assert main(["fit", SURROGATE, "--demag", "1.5e-5", "--model", "flatley-henretty",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "flatley-henretty" in printed and str(out) in printed
    model = read_model_file(out).model
    assert isinstance(model, FlatleyHenretty)
    doc = json.loads(out.read_text())
    assert "hystjax fit --model flatley-henretty" in doc["provenance"]
    # the fit's own RMS, printed, is the traced error of the model read back from the file
    ex = models.experiments(list(readers.read_long_csv(SURROGATE).branches), d_m=1.5e-5)
    b = np.asarray(models.traced(model, jnp.asarray(ex.fields), jnp.asarray(ex.direction)))
    rms = float(np.sqrt(np.sum(ex.compared * (b - ex.measured) ** 2) / np.sum(ex.compared)))
    assert f"{rms:7.1f} G" in printed


@pytest.mark.parametrize(("extra", "message"), [
    (["--joint"], "--joint applies to --model ge1964 only"),
    (["--stretch", "auto"], "--stretch applies to --model ge1964 only"),
])
def test_fit_command_refuses_table_settings_for_other_models(tmp_path, capsys, extra, message):
    code = main(["fit", SURROGATE, "--model", "jiles-atherton", "--out", str(tmp_path / "x.json"),
                 *extra])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"hystjax: error: {message}"


@pytest.mark.slow
def test_fit_all_compares_the_models_on_the_surrogate_and_names_the_best(tmp_path, capsys):
    out = tmp_path / "fit.json"
    assert main(["fit", SURROGATE, "--demag", "1.5e-5", "--model", "all", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    print(printed)
    for name in models.MODEL_NAMES:
        assert (tmp_path / f"fit-{name}.json").is_file()
        read_model_file(tmp_path / f"fit-{name}.json")
    assert "best on the curves left out of its fit: " in printed
