"""The joint fit through the tracing model (fitting.joint), against the analytic loop of
tests/analytic_loop.py.

Training data, the same for both tables: the major loop (ascending branch, 200 points; for the
joint fit also the descending branch) and the four FORCs from the analytic table's reversal
fields of curves 3, 5, 7, 9 (150 points each). The report's pipeline (ge1964.build_table) fits
its table to curve 1 and these FORCs; the joint fit starts from that table and fits the *traced*
B of the same histories (the major loop, and each FORC as "descend from +H_tip to H_rev, ascend
to the tip").

Held out (never fitted):

* 13 FORCs from other reversal fields, including near both tips (-0.58 .. 0.58 Oe), descending
  leg measured too; truth: the analytic loop.
* 4 descending minor branches (ascend from -H_tip to H_r, descend back to -H_tip); truth: the
  loop's symmetry, B = -FORC(-H_r, -H).
* A random field history. The analytic loop has no truth for arbitrary histories, so its
  reference is the *dense* table tests/analytic_loop.make_curves() (all ten curves fitted to the
  analytic loop) traced through the same history; that reference is itself a model (it misses the
  analytic FORCs by up to 187 G), so this row measures closeness to a better-informed table, not
  to the truth.

Data are in the rod's external field H_e (no demagnetisation step; test_fitting_ge1964 covers it).
"""

import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from analytic_loop import AnalyticLoop, make_curves

import hystjax
from fitting import ge1964, joint

pytestmark = pytest.mark.slow  # notebooks, fits, end-to-end runs

H_TIP, B_TIP = 0.5924, 9200.0
LOOP = AnalyticLoop()
LEVELS = np.linspace(-B_TIP, 0.9 * B_TIP, 10)
TRAIN_REVERSALS = [LOOP.h_on_descending(level) for level in LEVELS[[2, 4, 6, 8]]]
HELD_REVERSALS = list(np.linspace(-0.5, 0.45, 9)) + [-0.58, -0.55, 0.55, 0.58]
DESC_REVERSALS = (-0.3, 0.0, 0.3, 0.5)


def forc(h_rev, n=150, descent_measured=False):
    h = np.linspace(h_rev, H_TIP, n)
    b_desc = LOOP.b_down(np.linspace(H_TIP, h_rev, 40)) if descent_measured else None
    return joint.forc_measurement(h_rev, h, LOOP.forc(h_rev, h), H_TIP, b_descend=b_desc)


def descending_minor(h_rev, n=150):
    up = np.linspace(-H_TIP, h_rev, 60)
    down = np.linspace(h_rev, -H_TIP, n)[1:]
    b = np.concatenate([LOOP.b_up(up), -LOOP.forc(-h_rev, -down)])
    return joint.Measurement(np.concatenate([up, down]), b, 1.0, f"descending from {h_rev:+.2f}")


def random_history():
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 12.0, 800)
    h = 0.5 * np.sin(t) * np.cos(0.37 * t) + 0.05 * rng.normal(size=t.size)
    reference = np.asarray(hystjax.trace(make_curves(), jnp.asarray(h)).b)
    return joint.history_measurement(h, reference, name="random vs make_curves()")


@pytest.fixture(scope="module")
def fits():
    h_up = np.linspace(-H_TIP, H_TIP, 200)
    branches = [(h, LOOP.forc(r, h)) for r in TRAIN_REVERSALS for h in [np.linspace(r, H_TIP, 150)]]
    pipeline = ge1964.build_table((h_up, LOOP.b_up(h_up)), branches, h_tip_oe=H_TIP, b_tip_g=B_TIP)
    h_down = h_up[::-1]
    train = [joint.major_loop_measurement(h_up, LOOP.b_up(h_up), h_down, LOOP.b_down(h_down))]
    train += [forc(r) for r in TRAIN_REVERSALS]
    t0 = time.perf_counter()
    table, history = joint.joint_fit(pipeline, train)
    seconds = time.perf_counter() - t0
    groups = {
        "training (major loop + 4 FORCs)": train,
        "held-out FORCs (13 reversals)": [forc(r, descent_measured=True) for r in HELD_REVERSALS],
        "held-out descending minor branches": [descending_minor(r) for r in DESC_REVERSALS],
        "random history vs make_curves()": [random_history()],
    }
    report = joint.compare(pipeline, table, groups, train=["training (major loop + 4 FORCs)"],
                           note="random history: reference is the dense make_curves() table "
                                "traced, not an analytic truth")
    print(f"\njoint fit: {history.seconds:.1f} s ({len(history.loss)} Adam steps)\n{report}")
    return {"pipeline": pipeline, "table": table, "history": history, "train": train,
            "groups": groups, "report": report, "seconds": seconds}


# ---------------------------------------------------------------------------------------------
# Measurements and errors


def test_forc_measurement_history():
    r = TRAIN_REVERSALS[1]
    m = forc(r, n=50)
    assert m.fields_oe.size == 40 + 49 and m.initial_increment < 0
    assert m.fields_oe[0] == H_TIP and m.fields_oe[39] == r and m.fields_oe[-1] == H_TIP
    # only the reversal point is measured on the descending leg
    assert np.all(np.isnan(m.b_g[:39])) and m.b_g[39] == pytest.approx(LOOP.b_down(r), abs=1e-6)
    assert np.count_nonzero(m.measured) == 50
    with pytest.raises(ValueError, match="must not decrease"):
        joint.forc_measurement(r, [r, r + 0.1, r + 0.05], [0.0, 1.0, 2.0], H_TIP)
    # a repeated field is a plateau: accepted, and the tracer holds B there
    h = np.linspace(r, H_TIP, 30)
    tied = joint.forc_measurement(r, np.insert(h, 10, h[10]), np.zeros(31), H_TIP)
    b = np.asarray(hystjax.trace(make_curves(), jnp.asarray(tied.fields_oe), initial_increment=-1.0).b)
    plain = np.asarray(hystjax.trace(make_curves(), jnp.asarray(forc(r, n=30).fields_oe),
                                     initial_increment=-1.0).b)
    np.testing.assert_allclose(np.delete(b, 40 + 9), plain, atol=1e-9)


def test_branch_measurement_cleans_the_branch_in_the_rods_field():
    """Ring data sorted by H_i: where B falls by 150 G over 1e-4 Oe of H_i (noise within the
    cleaning's tolerance), H_e = H_i + D_M B steps back by 2.1e-3 Oe. The measurement is made
    from the points sorted by H_e, not by H_i, so the traced history has no spurious reversal."""
    from fitting.readers import Branch, LoopFileError

    d_m = 1.5e-5
    h_i = np.linspace(-0.3, 0.5, 41)
    b = 8000.0 * np.tanh((h_i - 0.1) / 0.15)
    h_i[21] = h_i[20] + 1e-4
    b[21] = b[20] - 150.0
    ascending = Branch("A1", "ascending", h_i, b)
    assert np.any(np.diff(h_i + d_m * b) < 0)  # the correction breaks the order of H_i
    m, report = joint.branch_measurement(ascending, h_tip_oe=0.62, d_m=d_m, source="ring.csv")
    assert report.kept == 41 and m.initial_increment < 0
    order = np.argsort(h_i + d_m * b, kind="stable")
    np.testing.assert_allclose(m.fields_oe[40:], (h_i + d_m * b)[order][1:], rtol=0, atol=1e-15)
    np.testing.assert_allclose(m.b_g[39:], b[order], rtol=0, atol=1e-12)
    assert m.fields_oe[0] == 0.62 and np.all(np.diff(m.fields_oe[39:]) >= 0)
    major, _ = joint.branch_measurement(Branch("M+", "major-ascending", h_i, b), h_tip_oe=0.62, d_m=d_m)
    assert major.initial_increment > 0 and np.all(np.diff(major.fields_oe) >= 0)
    with pytest.raises(LoopFileError, match="ring.csv: curve 'D1': .* not descending"):
        joint.branch_measurement(Branch("D1", "descending", h_i[::-1], b[::-1]), h_tip_oe=0.62,
                                 source="ring.csv")


def test_traced_error_is_zero_for_own_traces():
    table = make_curves()
    ms = [forc(r) for r in TRAIN_REVERSALS[:2]]
    own = [joint.Measurement(m.fields_oe, np.where(m.measured, np.asarray(
        hystjax.trace(table, jnp.asarray(m.fields_oe), initial_increment=m.initial_increment).b),
        np.nan), m.initial_increment) for m in ms]
    mx, rms = joint.traced_error(table, own)
    assert mx < 1e-9 and rms < 1e-9
    assert joint.traced_error(table, ms)[0] > 1.0  # and not zero against the analytic loop


# ---------------------------------------------------------------------------------------------
# The fit


def test_joint_not_worse_on_training(fits):
    """Measured: training RMS 14.5 G (pipeline) -> 13.2 G (joint), max 37.9 -> 38.0 G (the max
    is set by curve 1's degree-7 misfit near the tips and is not what is minimised)."""
    _, _, _, max_p, rms_p, max_j, rms_j = fits["report"].row("training (major loop + 4 FORCs)")
    assert rms_j < rms_p
    assert max_j < 1.05 * max_p
    assert fits["history"].loss[-1] < 0.6 * fits["history"].loss[0]


def test_joint_better_on_held_out(fits):
    """Measured (1000 Adam steps, lr 1e-2): held-out FORCs max 259.7 -> 240.3 G, RMS 59.3 ->
    54.4 G; descending minor branches max 246.1 -> 208.8 G, RMS 61.2 -> 53.5 G; random history
    vs the dense table max 109.6 -> 104.6 G, RMS 52.6 -> 49.1 G. (The dense make_curves() table
    itself: 187 G max on the held-out FORCs; the model's interpolation sets a floor.)"""
    report = fits["report"]
    _, _, _, max_p, rms_p, max_j, rms_j = report.row("held-out FORCs (13 reversals)")
    assert rms_j < 0.95 * rms_p and max_j < max_p
    _, _, _, max_p, rms_p, max_j, rms_j = report.row("held-out descending minor branches")
    assert rms_j < 0.95 * rms_p and max_j < max_p
    _, _, _, max_p, rms_p, max_j, rms_j = report.row("random history vs make_curves()")
    assert rms_j < rms_p


def test_penalties_keep_the_table_valid(fits):
    pipeline, table, history = fits["pipeline"], fits["table"], fits["history"]
    assert hystjax.check_curves(table) == []
    c, c0 = np.asarray(table.coefficients), np.asarray(pipeline.coefficients)
    np.testing.assert_array_equal(c[:, 0], c0[:, 0])  # every a0 kept
    np.testing.assert_array_equal(c[-1], c0[-1])  # top curve kept (horizontal)
    assert np.polynomial.polynomial.polyval(2 * H_TIP, c[0]) == pytest.approx(B_TIP, abs=1e-6)
    # curves 2..10 end on the tip at their natural ends (penalty): within 2 G
    ends = joint.natural_ends(table)
    for k in range(1, 10):
        assert np.polynomial.polynomial.polyval(ends[k], c[k]) == pytest.approx(B_TIP, abs=2.0)
    assert history.terms["monotonic"] == 0.0 and history.terms["order"] == 0.0


def test_gradients_finite(fits):
    history = fits["history"]
    assert np.all(np.isfinite(history.grad_norm)) and np.all(history.grad_norm > 0)
    assert np.all(np.isfinite(history.loss))
    # and the traced error's gradient with respect to the table itself
    m = fits["train"][1]
    table = fits["table"]

    def mse(coeffs):
        t = hystjax.ReferenceCurves(coeffs, table.h_tip, table.b_tip)
        b = hystjax.trace(t, jnp.asarray(m.fields_oe), initial_increment=m.initial_increment).b
        ok = jnp.asarray(m.measured)  # (nanmean's gradient is NaN: mask instead)
        return jnp.sum(jnp.where(ok, b - jnp.asarray(np.nan_to_num(m.b_g)), 0.0) ** 2) / ok.sum()

    g = jax.grad(mse)(table.coefficients)
    assert np.all(np.isfinite(np.asarray(g))) and np.any(np.asarray(g) != 0)


def test_report_is_printable(fits):
    text = str(fits["report"])
    lines = text.splitlines()
    assert "pipeline max" in lines[0] and "joint rms" in lines[0]
    assert len(lines) == 1 + 4 + 1 and "make_curves" in lines[-1]
    assert [r[1] for r in fits["report"].rows] == ["train", "held-out", "held-out", "held-out"]


def test_report_counts_wins_per_measurement(fits):
    """The win counts are the per-measurement comparisons of traced_errors; a table never beats
    itself."""
    report = fits["report"]
    groups = {"held-out FORCs (13 reversals)": [forc(r, descent_measured=True) for r in HELD_REVERSALS]}
    ea = joint.traced_errors(fits["pipeline"], groups["held-out FORCs (13 reversals)"])
    eb = joint.traced_errors(fits["table"], groups["held-out FORCs (13 reversals)"])
    better_max, better_rms = report.win("held-out FORCs (13 reversals)")
    assert better_max == sum(y[0] < x[0] for x, y in zip(ea, eb))
    assert better_rms == sum(y[1] < x[1] for x, y in zip(ea, eb))
    assert 0 < better_rms <= 13
    # the pooled row is traced_error's, derived from the same per-measurement traces
    row = report.row("held-out FORCs (13 reversals)")
    for table, (mx, rms) in ((fits["pipeline"], row[3:5]), (fits["table"], row[5:7])):
        ref = joint.traced_error(table, groups["held-out FORCs (13 reversals)"])
        assert mx == pytest.approx(ref[0], rel=1e-12) and rms == pytest.approx(ref[1], rel=1e-12)
    assert f"{better_max:3d}, {better_rms:3d} of 13" in str(report)
    same = joint.compare(fits["table"], fits["table"], groups)
    assert same.win("held-out FORCs (13 reversals)") == (0, 0)
    with pytest.raises(KeyError):
        report.win("no such group")


def test_fit_stretch_factors_short(fits):
    """With F and C free (eq. 6) on data at the table's own scale they stay near 1."""
    table, history = joint.joint_fit(fits["pipeline"], fits["train"], steps=60, fit_stretch=True)
    f, c = history.stretch
    assert abs(f - 1) < 0.02 and abs(c - 1) < 0.02
    assert float(table.b_tip) == pytest.approx(f * B_TIP) and float(table.h_tip) == pytest.approx(H_TIP / c)
    assert np.all(np.isfinite(history.grad_norm))
    assert hystjax.check_curves(table) == []


def test_fit_curves_keeps_the_other_curves(fits):
    """fit_curves=(1, 3, 5, 7, 9): the interpolated curves and the top stay the initial table's,
    exactly; the fitted ones move; a bad curve number is refused."""
    pipeline, train = fits["pipeline"], fits["train"]
    table, history = joint.joint_fit(pipeline, train, steps=3, learning_rate=1e-3,
                                     fit_curves=(1, 3, 5, 7, 9))
    c0, c1 = np.asarray(pipeline.coefficients), np.asarray(table.coefficients)
    np.testing.assert_allclose(c1[[1, 3, 5, 7, 9, 10]], c0[[1, 3, 5, 7, 9, 10]], rtol=1e-12, atol=1e-9)
    assert np.all(np.max(np.abs(c1[[0, 2, 4, 6, 8]] - c0[[0, 2, 4, 6, 8]]), axis=1) > 0.1)
    assert history.loss.size == 3
    with pytest.raises(ValueError, match="fit_curves"):
        joint.joint_fit(pipeline, train, steps=1, fit_curves=(11,))
