"""The GE 1964 fitting pipeline (fitting.ge1964): section 4.3.1 and Appendix II of the report,
checked against its printed numbers and against the analytic loop of tests/analytic_loop.py.

The synthetic "ring-sample" data: the analytic loop is taken to be in the rod's external field
H_e (its tip is the report's 0.5924 Oe, 9200 G); the ring sample's internal field is then
H_i = H_e - D_M B with the report's D_M = 1.5e-5 Oe/G, and build_table is given H_i and D_M, so
the demagnetization correction (eq. 1) is part of the round trip. Only the major ascending branch
and four reversal curves (the report's curves 1, 3, 5, 7, 9) are used.
"""

import jax.numpy as jnp
import numpy as np
import pytest

import hystjax
from analytic_loop import AnalyticLoop, make_curves
from fitting import ge1964

H_TIP, B_TIP, D_M = 0.5924, 9200.0, 1.5e-5
LOOP = AnalyticLoop()
#: beginning flux densities of curves 1..10 of tests/analytic_loop.analytic_table
LEVELS = np.linspace(-B_TIP, 0.9 * B_TIP, 10)


def ring(h_e, b):
    return h_e - D_M * b, b


def ring_branches(n_major=200, n_curve=150):
    h = np.linspace(-H_TIP, H_TIP, n_major)
    major = ring(h, LOOP.b_up(h))
    curves = []
    for level in LEVELS[[2, 4, 6, 8]]:
        h_rev = LOOP.h_on_descending(level)
        h = np.linspace(h_rev, H_TIP, n_curve)
        curves.append(ring(h, LOOP.forc(h_rev, h)))
    return major, curves


@pytest.fixture(scope="module")
def fitted():
    major, curves = ring_branches()
    table = ge1964.build_table(major, curves, h_tip_oe=H_TIP - D_M * B_TIP, b_tip_g=B_TIP, d_m=D_M)
    return table, major, curves


def segments(*points, n=300):
    parts = [np.linspace(points[0], points[1], n)]
    for a, b in zip(points[1:-1], points[2:]):
        parts.append(np.linspace(a, b, n)[1:])
    return np.concatenate(parts)


trace_jit = hystjax.trace  # jitted


def worst_forc_error(table, reversal_fields, n=300):
    """Max |traced - analytic| (G) over descending major branch + ascending FORC from each
    reversal field back to just below the tip."""
    worst = 0.0
    for h_rev in reversal_fields:
        h = segments(H_TIP * 0.999, h_rev, H_TIP * 0.999, n=n)
        b = np.asarray(trace_jit(table, jnp.asarray(h), initial_increment=-1.0).b)
        truth = np.concatenate([LOOP.b_down(h[:n]), LOOP.forc(h_rev, h[n:])])
        worst = max(worst, float(np.max(np.abs(b - truth))))
    return worst


# ---------------------------------------------------------------------------------------------
# Eq. 1, Table 4-1, eqs. 3-6


def test_demag_correction_by_hand():
    # H_e = H_i + D_M B: 0.1 Oe + 1.5e-5 Oe/G * 8000 G = 0.22 Oe; -0.3 + 1.5e-5 * -2000 = -0.33
    np.testing.assert_allclose(ge1964.demag_correct([0.1, -0.3], [8000.0, -2000.0]), [0.22, -0.33],
                               rtol=0, atol=1e-15)
    np.testing.assert_array_equal(ge1964.demag_correct([0.1], [8000.0], d_m=0.0), [0.1])


def test_table_4_1_parabola_exact_and_printed():
    a, b, c = ge1964.magnetization_parabola()
    # the exact parabola through (4, 0.140), (6, 0.202), (8, 0.405) kG/Oe
    assert (a, b, c) == pytest.approx((0.439, -0.14525, 0.017625), abs=1e-12)
    for h, bk in ge1964.TABLE_4_1[1:]:
        assert ge1964.parabola_field(bk, (a, b, c)) == pytest.approx(h, abs=1e-12)
    # the printed eq. 3 (0.436, -0.144, 0.0175) is not the exact fit rounded: it passes through
    # the 4 and 6 kG points and misses the 8 kG point by 0.001 Oe
    printed = ge1964.PRINTED_PARABOLA
    assert printed == (0.436, -0.144, 0.0175)
    assert ge1964.parabola_field(4.0, printed) == pytest.approx(0.140, abs=1e-12)
    assert ge1964.parabola_field(6.0, printed) == pytest.approx(0.202, abs=1e-12)
    assert ge1964.parabola_field(8.0, printed) == pytest.approx(0.404, abs=1e-12)


def test_stretch_factors_eq_4():
    f = ge1964.stretch_factors(1.15)
    assert f.b_tip_kg == pytest.approx(9.2)
    assert f.h_tip_oe == pytest.approx(0.5924, abs=1e-12)  # from the printed eq. 3
    assert f.c == pytest.approx(0.68366, abs=5e-6)
    exact = ge1964.stretch_factors(1.15, parabola=ge1964.magnetization_parabola())
    assert exact.h_tip_oe == pytest.approx(0.59448, abs=1e-12)
    assert exact.c == pytest.approx(0.68127, abs=5e-6)


def test_stretched_table_traces_f_b_of_c_h():
    """Eq. 6, A_jS = F C^(j-1) A_j, tip (H_tip / C, F B_tip): B_S(H) = F B(C H) for any history."""
    base = make_curves()
    f = ge1964.stretch_factors(1.15)
    stretched = ge1964.stretch(base, f.flux_factor, f.c)
    assert float(stretched.h_tip) == pytest.approx(H_TIP / f.c)
    assert float(stretched.b_tip) == pytest.approx(1.15 * B_TIP)
    j = np.arange(8)
    np.testing.assert_allclose(np.asarray(stretched.coefficients),
                               1.15 * f.c**j * np.asarray(base.coefficients), rtol=1e-15)
    rng = np.random.default_rng(3)
    h = 0.9 * np.sin(np.linspace(0, 10, 600)) + 0.05 * rng.normal(size=600)
    b_s = np.asarray(hystjax.trace(stretched, jnp.asarray(h / f.c)).b)
    b = np.asarray(hystjax.trace(base, jnp.asarray(h)).b)
    np.testing.assert_allclose(b_s, 1.15 * b, atol=1e-9 * B_TIP)


# ---------------------------------------------------------------------------------------------
# Appendix II least squares


X = np.linspace(0.0, 2 * H_TIP, 200)
TRUE7 = np.array([0.0, 8000.0, -3000.0, 1500.0, -800.0, 300.0, -100.0, 20.0])  # G/Oe^j


@pytest.mark.parametrize("end", [False, True])
def test_qr_and_normal_equations_agree_at_low_degree(end):
    rng = np.random.default_rng(1)
    y = np.polynomial.polynomial.polyval(X, TRUE7[:4]) - 9200.0 + rng.normal(0, 5, X.size)
    kw = {"end": (X[-1] - X[0], y[-1])} if end else {}
    q = ge1964.fit_translated(X, y, 3, solver="qr", **kw)
    n = ge1964.fit_translated(X, y, 3, solver="normal", **kw)
    assert q.condition < 100 and n.condition < 1e4
    np.testing.assert_allclose(n.coefficients, q.coefficients, rtol=1e-9)
    assert q.coefficients[0] == y[0]  # the beginning B is put back as a0
    if end:
        assert q(X[-1]) == pytest.approx(y[-1], abs=1e-9)


@pytest.mark.parametrize("h_factor, unit", [(1.0, "Oe"), (79.5774715459, "A/m")])
def test_normal_equations_lose_accuracy_at_degree_7(h_factor, unit):
    """Exact degree-7 data. Measured (200 points, X up to 2 H_tip): cond of the scaled QR design
    matrix 7.6e4; cond of the normal-equation matrix 3.8e9 with H in Oe, 7.6e24 in A/m. QR
    recovers the coefficients to ~1e-11 relative in either unit; the normal equations' residuals
    are ~1e-7 G instead of ~1e-12 G (Oe) and their coefficients are far worse in A/m."""
    y = np.polynomial.polynomial.polyval(X, TRUE7)
    true = TRUE7 / h_factor ** np.arange(8)
    q = ge1964.fit_translated(X * h_factor, y, 7, solver="qr")
    n = ge1964.fit_translated(X * h_factor, y, 7, solver="normal")
    rel_q = np.max(np.abs(q.coefficients[1:] - true[1:]) / np.abs(true[1:]))
    rel_n = np.max(np.abs(n.coefficients[1:] - true[1:]) / np.abs(true[1:]))
    assert q.condition < 1e5
    assert n.condition > (1e9 if unit == "Oe" else 1e20)
    assert rel_q < 1e-9 and q.max_error < 1e-10
    assert rel_n > 100 * rel_q and n.max_error > 100 * q.max_error


# ---------------------------------------------------------------------------------------------
# The 11-curve table from curves 1, 3, 5, 7, 9


def test_table_shape_and_check_curves(fitted):
    table, _, _ = fitted
    assert table.num_curves == 11 and table.degree == 7
    assert float(table.h_tip) == pytest.approx(H_TIP)  # H_i tip + D_M B_tip
    a0 = np.asarray(table.coefficients)[:, 0]
    assert np.all(np.diff(a0) > 0) and a0[0] == -B_TIP
    np.testing.assert_allclose(a0[[2, 4, 6, 8]], LEVELS[[2, 4, 6, 8]], rtol=1e-12)
    assert hystjax.check_curves(table) == []
    # every curve 1..10 ends on the tip: curve 1 at 2 H_tip, the others at H_tip - H_begin
    coeffs = np.asarray(table.coefficients)
    ends = hystjax.curve_end_abscissae(table)
    for k in range(10):
        x_end = 2 * H_TIP if k == 0 else H_TIP - LOOP.h_on_descending(a0[k])
        # interpolated curves begin on the *fitted* curve 1's descending branch, whose error
        # (up to 38 G, slope ~1.5e4 G/Oe near the tip) shifts their ends by up to ~0.003 Oe
        assert ends[k] == pytest.approx(x_end, abs=2e-3 if k % 2 == 0 else 4e-3)
        if k in (0, 2, 4, 6, 8):
            assert np.polynomial.polynomial.polyval(x_end, coeffs[k]) == pytest.approx(B_TIP, abs=1e-6)


@pytest.mark.parametrize("h_begin, b_begin", [(-0.7, -0.5 * B_TIP), (-0.3, B_TIP)])
def test_a_curve_that_begins_outside_the_major_loop_is_refused(h_begin, b_begin):
    """An ascending curve must begin inside the loop: -H_tip < H < H_tip (its range 0 < X_end <
    2 H_tip) and -B_tip < B < B_tip. Here one begins at H = -0.7 Oe, beyond the tip's -0.5924 Oe
    (X_end = 1.29 Oe > 2 H_tip = 1.18 Oe), and one at B = B_tip."""
    major, curves = ring_branches()
    h = np.linspace(h_begin, H_TIP, 150)
    outside = ring(h, np.linspace(b_begin, B_TIP, 150))
    with pytest.raises(ValueError, match="not inside the major loop"):
        ge1964.build_table(major, [*curves[:2], outside], h_tip_oe=H_TIP - D_M * B_TIP, b_tip_g=B_TIP,
                           d_m=D_M)


def test_residuals_of_fitted_curves(fitted):
    """Appendix II's printout. Measured: curve 1 max 38 G (RMS 19), curve 3 28 G, curves 5-9
    <= 4 G; bound 0.5 % of B_tip (46 G) on every curve."""
    table, major, curves = fitted
    report = ge1964.residual_report([major] + curves, table, d_m=D_M)
    text = str(report)
    assert "curve" in text and len(text.splitlines()) == 6
    assert [r[0] for r in report.rows] == [1, 3, 5, 7, 9]
    assert report.max_error < 0.005 * B_TIP
    for _, _, mx, rms in report.rows:
        assert rms <= mx


def test_traced_forcs_at_unfitted_reversals(fitted):
    """Reversals between the fitted curves and close to both tips, traced and compared with the
    analytic FORCs. Measured: max error 260 G (2.8 % of B_tip, near curve 2) with the table
    built from curves 1, 3, 5, 7, 9; 187 G (2.0 %) with tests/analytic_loop.make_curves(), which
    fits all ten curves to the analytic loop itself (and its exact continuation beyond the tip)."""
    table, _, _ = fitted
    reversals = list(np.linspace(-0.5, 0.45, 9)) + [-0.58, -0.55, 0.55, 0.58]
    ours = worst_forc_error(table, reversals)
    reference = worst_forc_error(make_curves(), reversals)
    assert ours < 0.03 * B_TIP
    assert ours < 1.6 * reference


def test_branch_objects_and_external_field_input():
    """Objects with .h_oe/.b_g are accepted; data already in H_e (d_m=None) give the same table."""

    class Br:
        def __init__(self, h, b):
            self.h_oe, self.b_g = h, b

    major, curves = ring_branches()
    as_he = [(h + D_M * b, b) for h, b in [major] + curves]
    t1 = ge1964.build_table(Br(*as_he[0]), [Br(*c) for c in as_he[1:]][::-1], h_tip_oe=H_TIP,
                            b_tip_g=B_TIP)
    t2 = ge1964.build_table(major, curves, h_tip_oe=H_TIP - D_M * B_TIP, b_tip_g=B_TIP, d_m=D_M)
    np.testing.assert_allclose(np.asarray(t1.coefficients), np.asarray(t2.coefficients),
                               rtol=1e-9, atol=1e-6)


def test_save_round_trip(fitted, tmp_path):
    table, _, _ = fitted
    path = tmp_path / "ge.json"
    text = ge1964.save(path, table, inputs="synthetic ring data from tests/analytic_loop.py",
                       d_m=D_M, h_unit="A/m", b_unit="kG")
    back = hystjax.read_curves_file(path)
    assert back.provenance == text and "1.5e-05" in text and "analytic_loop" in text
    np.testing.assert_allclose(np.asarray(back.curves.coefficients), np.asarray(table.coefficients),
                               rtol=1e-12)


def _surrogate_branches():
    import importlib.resources

    from fitting import readers

    source = importlib.resources.files("fitting") / "data" / "surrogate-al-8kg.csv"
    with importlib.resources.as_file(source) as path:
        loops = readers.read_long_csv(path)
    return loops.major_ascending(), loops.ascending()


def test_monotone_least_squares_matches_an_independent_solver():
    """The LSI solution (Lawson-Hanson via NNLS) equals scipy's SLSQP on the same constrained
    problem: a noisy rising curve with a dip, degree 7, through the end point, dB/dX >= 0."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(3)
    x = np.linspace(0.0, 0.5, 80)
    y = 4000.0 * np.tanh(6.0 * x) - 300.0 * np.exp(-((x - 0.02) / 0.02) ** 2) + rng.normal(0, 20, x.size)
    end = (0.5, 4000.0)
    fit = ge1964.fit_translated(x, y, 7, begin=(0.0, 0.0), end=end, monotone=True)
    free = ge1964.fit_translated(x, y, 7, begin=(0.0, 0.0), end=end)
    xs = np.linspace(0.0, 0.5, 201)
    slope = np.polynomial.polynomial.polyval(xs, np.polynomial.polynomial.polyder(fit.coefficients))
    slope_free = np.polynomial.polynomial.polyval(xs, np.polynomial.polynomial.polyder(free.coefficients))
    assert slope_free.min() < -1000.0 and slope.min() >= -1e-6 * np.abs(slope).max()
    assert fit(0.5) == pytest.approx(4000.0, abs=1e-6)
    # the same problem in the scaled variables u = X / 0.5, B / 4000, solved by SLSQP
    u, us, yn = x / 0.5, xs / 0.5, y / 4000.0
    p = np.arange(1, 8)

    def model(c):
        c = np.append(c, 1.0 - c.sum())
        return (u[:, None] ** p) @ c, (p * us[:, None] ** (p - 1)) @ c

    start = free.coefficients[1:-1] * 0.5 ** p[:-1] / 4000.0
    res = minimize(lambda c: np.sum((model(c)[0] - yn) ** 2), start, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda c: model(c)[1]}],
                   options={"maxiter": 1000, "ftol": 1e-15})
    assert res.success, res.message
    assert np.sum((fit(x) - y) ** 2) <= res.fun * 4000.0**2 * (1 + 1e-6)
    np.testing.assert_allclose(fit(x), 4000.0 * model(res.x)[0], atol=1.0)


def test_monotone_constraint_changes_nothing_where_the_fit_is_monotonic(fitted):
    """On the analytic ring data every unconstrained curve rises already: the constrained
    pipeline gives the report's least-squares table to rounding."""
    table, major, curves = fitted
    plain = ge1964.build_table(major, curves, h_tip_oe=H_TIP - D_M * B_TIP, b_tip_g=B_TIP, d_m=D_M,
                               monotone=False)
    np.testing.assert_allclose(table.coefficients, plain.coefficients, rtol=1e-9, atol=1e-6)


def test_monotone_pipeline_on_the_surrogate_removes_the_dips():
    """The Preisach surrogate's reversal curves start with a small reversible slope; the
    report's unconstrained degree-7 fits dip there (check_curves says so), the constrained ones
    do not, at a small cost in residual."""
    major, ascending = _surrogate_branches()
    kw = dict(h_tip_oe=float(major.h_oe[-1]), b_tip_g=float(major.b_g[-1]), d_m=D_M)
    plain = ge1964.build_table(major, ascending, monotone=False, **kw)
    mono = ge1964.build_table(major, ascending, **kw)
    assert len(hystjax.check_curves(plain)) >= 5
    assert hystjax.check_curves(mono) == []
    r_plain = ge1964.residual_report([major, *ascending], plain, d_m=D_M)
    r_mono = ge1964.residual_report([major, *ascending], mono, d_m=D_M)
    assert r_mono.max_error < 1.2 * r_plain.max_error and r_mono.max_error < 0.02 * float(major.b_g[-1])
    with pytest.raises(ValueError, match="solver='qr'"):
        ge1964.build_table(major, ascending, solver="normal", **kw)


def loop_excess(c1, h_tip, n=20001):
    """B_up - B_down of the major loop, B_1(H_tip + H) + B_1(H_tip - H) (G), at n fields
    |H| in [0, H_tip] (Oe), straight from curve 1's polynomial; the loop crosses itself where
    it is positive."""
    h = np.linspace(0.0, h_tip, n)
    return h, np.polynomial.polynomial.polyval(h_tip + h, c1) + np.polynomial.polynomial.polyval(h_tip - h, c1)


def test_pipeline_curve_1_on_the_surrogate_does_not_cross_itself():
    """On the surrogate the report's least squares puts the ascending branch above the
    descending one near the tips (measured 98 G on |H| 0.320 .. 0.405 Oe, from 0.06 Oe to the
    tip, where the data's branches run within 15 G); the loop-constrained curve 1 does not
    cross, at a small cost in curve 1's residual (measured max 117.7 -> 133.9 G, RMS 56.6 ->
    60.8 G), and the measured curves 3, 5, 7, 9 do not change."""
    major, ascending = _surrogate_branches()
    kw = {"h_tip_oe": float(major.h_oe[-1]), "b_tip_g": float(major.b_g[-1]), "d_m": D_M}
    table = ge1964.build_table(major, ascending, **kw)
    b_tip, h_tip = float(table.b_tip), float(table.h_tip)
    _, excess = loop_excess(np.asarray(table.coefficients[0]), h_tip)
    assert excess.max() <= 1e-9 * b_tip
    assert hystjax.check_curves(table) == []
    plain = ge1964.build_table(major, ascending, loop=False, **kw)
    h, excess = loop_excess(np.asarray(plain.coefficients[0]), h_tip)
    assert excess.max() > 50.0 and h[np.argmax(excess)] > 0.3
    assert any("major loop crosses itself" in f for f in hystjax.check_curves(plain))
    r_plain = ge1964.residual_report([major, *ascending], plain, d_m=D_M)
    r_loop = ge1964.residual_report([major, *ascending], table, d_m=D_M)
    assert r_loop.rows[0][2] < 1.2 * r_plain.rows[0][2] and r_loop.rows[0][3] < 1.1 * r_plain.rows[0][3]
    assert r_loop.rows[1:] == r_plain.rows[1:]
    np.testing.assert_array_equal(np.asarray(table.coefficients)[2:-1:2], np.asarray(plain.coefficients)[2:-1:2])


def test_loop_least_squares_matches_an_independent_solver():
    """Curve 1 of the surrogate, fitted by fit_translated with the slope and loop constraints
    (LSI, the end point eliminated, in the scaled variable), against scipy's SLSQP on the same
    problem written directly in the polynomial's values: B / B_tip = -1 + sum_j c_j u^j with
    sum c_j = 2, slope >= the floor at 201 points of [0, 1], and the gap
    -(B(u) + B(1 - u)) >= min(1e-4, 1e-3 (1 - u)) B_tip at 201 points of [1/2, 1)."""
    from scipy.optimize import minimize

    major, _ = _surrogate_branches()
    b_tip = float(major.b_g[-1])
    h_tip = float(major.h_oe[-1]) + D_M * b_tip
    x = ge1964.demag_correct(major.h_oe, major.b_g, D_M) + h_tip
    s = 2.0 * h_tip
    floor = 1e-3 * b_tip / s
    fit = ge1964.fit_translated(x, major.b_g, 7, begin=(0.0, -b_tip), end=(s, b_tip), monotone=True,
                                min_slope=floor, loop=True, loop_gap=1e-4 * b_tip, loop_slope=floor)
    u, yn = x / s, major.b_g / b_tip
    us = np.linspace(0.0, 1.0, 201)
    ul = 0.5 + 0.5 * np.arange(201) / 201
    p = np.arange(1, 8)

    def full(c):
        return np.append(c, 2.0 - c.sum())

    def value(c, t):
        return -1.0 + (t[:, None] ** p) @ full(c)

    cons = [{"type": "ineq", "fun": lambda c: (p * us[:, None] ** (p - 1)) @ full(c) - 1e-3},
            {"type": "ineq", "fun": lambda c: -(value(c, ul) + value(c, 1.0 - ul))
             - np.minimum(1e-4, 1e-3 * (1.0 - ul))}]
    # SLSQP from the fit without the loop constraint, its objective scaled to O(1) for its ftol
    plain = ge1964.fit_translated(x, major.b_g, 7, begin=(0.0, -b_tip), end=(s, b_tip), monotone=True,
                                  min_slope=floor)
    start = np.asarray(plain.coefficients[1:-1]) * s ** p[:-1] / b_tip
    res = minimize(lambda c: 1e3 * np.sum((value(c, u) - yn) ** 2), start, method="SLSQP",
                   constraints=cons, options={"maxiter": 2000, "ftol": 1e-16})
    # SLSQP may end on "Positive directional derivative for linesearch" (status 8: no descent
    # left at this ftol, which happens on some CPUs' rounding): that is its optimum too.
    assert res.success or res.status == 8, res.message
    sse = np.sum((fit(x) - major.b_g) ** 2)
    assert sse <= 1e-3 * res.fun * b_tip**2 * (1 + 1e-6)
    # The optimum is flat along the active constraints: the two solvers' curves differ by up to
    # 0.051 G (1e-5 B_tip; scipy 1.17 on an AMD EPYC), a dropped constraint by more than 50 G.
    np.testing.assert_allclose(fit(x), b_tip * value(res.x, u), atol=0.1)
    # the constraint binds: the plain fit crosses, by more than 50 G
    assert loop_excess(plain.coefficients, h_tip)[1].max() > 50.0
    assert sse > np.sum((plain(x) - major.b_g) ** 2)


def test_loop_constraint_changes_nothing_where_the_loop_is_open(fitted):
    """On the analytic ring data curve 1's least-squares fit keeps the loop open by more than
    the margin: the loop-constrained table is the unconstrained one."""
    table, major, curves = fitted
    h_tip, b_tip = float(table.h_tip), float(table.b_tip)
    h, excess = loop_excess(np.asarray(table.coefficients[0]), h_tip)
    margin = np.minimum(1e-4 * b_tip, 1e-3 * b_tip * (h_tip - h) / (2 * h_tip))
    assert np.all(excess <= -margin + 1e-9 * b_tip)  # rounding: the branches meet at the tip
    plain = ge1964.build_table(major, curves, h_tip_oe=H_TIP - D_M * B_TIP, b_tip_g=B_TIP, d_m=D_M,
                               loop=False)
    np.testing.assert_allclose(table.coefficients, plain.coefficients, rtol=1e-12, atol=1e-9)


def test_loop_constraint_needs_the_tip_and_the_qr_solver():
    x = np.linspace(0.0, 1.0, 20)
    with pytest.raises(ValueError, match="end point"):
        ge1964.fit_translated(x, x**2, 3, begin=(0.0, 0.0), loop=True)
    with pytest.raises(ValueError, match="solver='qr'"):
        ge1964.fit_translated(x, x**2, 3, begin=(0.0, 0.0), end=(1.0, 1.0), loop=True, solver="normal")


def test_reinterpolate_rebuilds_the_even_curves_from_their_neighbours(fitted):
    """ge1964.reinterpolate keeps curves 1, 3, ..., 9 and the top, and rebuilds 2, 4, ..., 10 as
    build_table does, with natural ends from the table's own curve 1. On the analytic ring data
    (curve 1 within 38 G) it reproduces the pipeline's interpolated curves within 2 % of B_tip (the
    tip continuation now comes from curve 1's polynomial, not its data); a table whose
    even curves were spoiled gets them back."""
    table, _, _ = fitted
    again = ge1964.reinterpolate(table)
    c, r = np.asarray(table.coefficients), np.asarray(again.coefficients)
    np.testing.assert_array_equal(c[0::2], r[0::2])
    x = np.linspace(0.0, 2 * H_TIP, 200)
    for k in range(1, 10, 2):
        ends = np.asarray(hystjax.curves.curve_end_abscissae(table))
        xs = x[x <= ends[k - 1]]
        diff = np.polynomial.polynomial.polyval(xs, c[k]) - np.polynomial.polynomial.polyval(xs, r[k])
        assert np.max(np.abs(diff)) < 0.02 * B_TIP, k  # measured 139 G on curve 2 (1.5 %)
    spoiled = c.copy()
    spoiled[1::2, 1:] *= 1.3
    mended = ge1964.reinterpolate(hystjax.ReferenceCurves.create(spoiled, H_TIP, B_TIP))
    np.testing.assert_allclose(np.asarray(mended.coefficients), r, rtol=1e-9, atol=1e-6)
    with pytest.raises(ValueError, match="odd number"):
        ge1964.reinterpolate(hystjax.ReferenceCurves.create(c[:-1], H_TIP, B_TIP))
