"""fitting.validation and the Preisach rod response it judges tables against: the rod response
is checked against the model's closed forms and eq. 1, then the surrogate's pipeline table is
judged on held-out histories with the errors stated in the issue note."""

import importlib.resources

import numpy as np
import pytest

from fitting import ge1964, joint, readers, surrogate, validation

D_M = ge1964.D_M_REPORT
MODEL = surrogate.PreisachModel()


@pytest.fixture(scope="module")
def loops():
    source = importlib.resources.files("fitting") / "data" / "surrogate-al-8kg.csv"
    with importlib.resources.as_file(source) as path:
        return readers.read_long_csv(path)


def test_rod_response_without_demag_is_the_closed_form_loop():
    h_m = MODEL.tip_field(8000.0)
    h = np.linspace(-h_m, h_m, 30)
    b, h_i = MODEL.rod_trace(h, d_m=0.0, h_m=h_m)
    np.testing.assert_allclose(h_i, h, atol=1e-12)
    np.testing.assert_allclose(b, MODEL.major_ascending(h, h_m), atol=2e-3)  # G, of 8000
    # down to a reversal and back up: the closed-form first-order reversal curve
    h_r = MODEL.field_on_descending(-0.5 * 8000.0, h_m)
    path = np.concatenate([np.linspace(h_m, h_r, 20), np.linspace(h_r, h_m, 20)[1:]])
    b, _ = MODEL.rod_trace(path, d_m=0.0, h_m=h_m, ascending=False)
    np.testing.assert_allclose(b[:20], MODEL.major_descending(path[:20], h_m), atol=2e-3)
    np.testing.assert_allclose(b[19:], MODEL.ascending_reversal(path[19:], h_r, h_m), atol=2e-3)


def test_rod_response_with_demag_satisfies_eq_1_and_return_point_memory():
    h_m, d_m = 0.285, 1e-4  # a strong shear, so that eq. 1 matters
    b_tip = float(MODEL.tip(h_m))
    h_tip_e = h_m + d_m * b_tip
    path = np.concatenate([np.linspace(-0.5 * h_tip_e, 0.6 * h_tip_e, 25),
                           np.linspace(0.6 * h_tip_e, -0.1 * h_tip_e, 25)[1:],
                           np.linspace(-0.1 * h_tip_e, 0.6 * h_tip_e, 25)[1:],
                           np.linspace(0.6 * h_tip_e, 0.8 * h_tip_e, 5)[1:]])
    b, h_i = MODEL.rod_trace(path, d_m=d_m, h_m=h_m)
    np.testing.assert_allclose(h_i + d_m * b, path, atol=1e-11)  # H_e = H_i + D_M B, eq. 1
    # the closed minor loop returns to its starting point (return-point memory) ...
    assert b[72] == pytest.approx(b[24], abs=1e-6)
    # ... and the sheared loop is flatter than the material's: along every segment B rises with
    # H_e, with a slope below 1 / D_M (dH_e/dB = dH_i/dB + D_M > D_M)
    dh, db = np.diff(path), np.diff(b)
    moving = dh != 0
    slope = db[moving] / dh[moving]
    assert np.all(slope > 0) and np.all(slope < 1.0 / d_m)


@pytest.mark.slow
def test_pipeline_table_predicts_held_out_histories(loops):
    """The stated errors: the surrogate pipeline table (monotonic, D_M = 1.5e-5) on held-out
    histories of the known model's rod response -- measured (full set,
    benchmarks/bench_fitting.py) max 311 G (3.9 % of B_tip) on FORCs and 303 G on descending
    branches, 815 G (10 %) on 20 random histories; here a subset (one random history: 484 G,
    6.0 %)."""
    major = loops.major_ascending()
    h_i, b_tip = float(major.h_oe[-1]), float(major.b_g[-1])
    table = ge1964.build_table(major, loops.ascending(), h_tip_oe=h_i, b_tip_g=b_tip, d_m=D_M)
    groups = validation.holdout_groups(MODEL, h_m_oe=h_i, d_m=D_M, forc_levels=(-0.98, -0.6, 0.2, 0.98),
                                       minor_levels=(-0.5, 0.5), n_random=1, random_samples=250)
    assert [len(g) for g in groups.values()] == [4, 2, 1]
    for name, limit in (("FORCs across the range", 0.045), ("descending minor branches", 0.045),
                        ("random histories", 0.07)):
        mx, rms = joint.traced_error(table, groups[name])
        assert mx < limit * b_tip and rms < 0.02 * b_tip, (name, mx, rms)
    # training histories are traced within 3 % (the major loop's degree-7 misfit dominates)
    mx, rms = joint.traced_error(table, validation.training_measurements(loops, D_M))
    assert mx < 0.03 * b_tip and rms < 0.01 * b_tip


@pytest.mark.slow
def test_worst_sample_names_the_branch_the_tracer_was_on(loops):
    """worst_sample: the largest error of the group, and the branch read from the stack agrees
    with the tracer itself (eq. 76 from that branch gives the traced B; the curve pair brackets
    the beginning flux density, eq. 70)."""
    import jax.numpy as jnp

    import hystjax
    from hystjax import hysteresis

    major = loops.major_ascending()
    h_i, b_tip = float(major.h_oe[-1]), float(major.b_g[-1])
    table = ge1964.build_table(major, loops.ascending(), h_tip_oe=h_i, b_tip_g=b_tip, d_m=D_M)
    groups = validation.holdout_groups(MODEL, h_m_oe=h_i, d_m=D_M, forc_levels=(-0.6,), minor_levels=(),
                                       n_random=2, random_samples=150)
    ms = groups["FORCs across the range"] + groups["random histories"]
    w = validation.worst_sample(table, ms)
    assert abs(w.error_g) == pytest.approx(joint.traced_error(table, ms)[0], rel=1e-12)
    b = hysteresis.curve_flux_density(table, w.begin[0], w.begin[1], w.end[0], w.end[1], w.direction,
                                      w.field_oe)
    assert float(b) == pytest.approx(w.b_traced_g, abs=1e-6)
    a0 = np.asarray(table.coefficients)[:, 0]
    lower, upper = w.curves
    assert upper == lower + 1
    assert a0[lower - 1] <= w.direction * w.begin[1] < a0[upper - 1] or lower == 1
    k = np.array([w.k_begin, w.k_end])
    assert np.all(np.isfinite(k))
    assert "between curves" in str(w) and w.measurement in str(w)
    m = next(x for x in ms if x.name == w.measurement)
    assert w.field_oe == m.fields_oe[w.index]
    del hystjax, jnp


def test_pipeline_table_gives_the_energy_per_cycle_of_symmetric_loops(loops):
    """The damping depends on the area of the steady loops the rod runs. Traced through the
    surrogate pipeline table against the Preisach rod, measured ratios (benchmarks/
    bench_fitting.py) at 0.1 ... 1.0 H_tip: 0.91, 0.96, 1.05, 0.97, 1.05, 1.21, 1.04, 1.00."""
    major = loops.major_ascending()
    h_i, b_tip = float(major.h_oe[-1]), float(major.b_g[-1])
    table = ge1964.build_table(major, loops.ascending(), h_tip_oe=h_i, b_tip_g=b_tip, d_m=D_M)
    areas = validation.steady_loop_areas(table, MODEL, h_m_oe=h_i, d_m=D_M, fractions=(0.2, 0.5, 1.0),
                                         samples=160)
    for la in areas:
        assert la.ratio == pytest.approx(1.0, abs=0.08), la
    # the loop area grows with amplitude and saturates at the major loop
    assert areas[0].true_g_oe < areas[1].true_g_oe < areas[2].true_g_oe
