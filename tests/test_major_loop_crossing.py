"""A major loop that crosses itself: found by ``hystjax.check_curves`` and ``hystjax check``, and
penalised by the joint fit (``fitting.joint``).

The tracer's descending major branch is curve 1 turned through 180 degrees,
B_down(H) = -B_1(H_tip - H), and the ascending branch is B_up(H) = B_1(H + H_tip); the loop
crosses itself where g(H) = B_up(H) - B_down(H) = B_1(H_tip + H) + B_1(H_tip - H) > 0. The
expected ranges and sizes here come from polynomial algebra (g composed exactly as a polynomial
in H, its roots and the roots of its derivative), not from the sampling and bisection of the
code under test.

The natural example is the ``surrogate-aem4750`` table as it was shipped before curve 1 was
fitted under the loop constraint (:data:`OLD_AEM4750`, copied from that file): its ascending
branch lies above the descending one for 0.472 < |H| < H_tip, by up to 113 G.
"""

import itertools
import json
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from analytic_loop import make_curves
from numpy.polynomial import Polynomial

import hystjax
from hystjax import cli, presets

#: hystjax/data/surrogate-aem4750.json as shipped before the loop constraint: (tip H in Oe,
#: tip B in G), coefficients in G/Oe**j.
OLD_TIP = (0.5978799295914894, 9230.6935)
OLD_COEFFICIENTS = [
    [-9230.6935, 6082.417959802821, -31375.61121858028, 25582.633017267097, 291944.4313576805, -541460.5148436556, 338045.2455382075, -71248.76082746383],
    [-8999.923, 5033.613323681391, -33928.61529298627, 122252.7834008572, 91537.091532326, -420952.66686820367, 338988.4367976033, -84975.24789260309],
    [-8769.1525, 4131.2416249821645, -41963.1548090615, 286797.0135282035, -382589.6726074102, 130539.09746020133, 47502.256195990034, -26517.374253626207],
    [-8076.8525, 2227.7045469527798, -3434.9427536861335, 218650.7241695861, -357872.72512333636, 125939.37920446011, 70239.76805608986, -38396.15759532341],
    [-7384.5525, 7.719521124840009, 46595.952230183655, 73287.67832242035, -167907.7135853949, -54993.660812276976, 202119.21104614457, -82332.1278829866],
    [-5538.4172499999995, 11.297594796157844, 62118.17591688954, 92844.13184533497, -404781.82896031934, 332677.5592621776, -32057.654828303122, -35374.69257234891],
    [-3692.2819999999997, 7.719521136780762, 76595.57813007981, 104078.92287110517, -680757.0547243656, 893338.3567534952, -450245.4979159761, 70532.61103636699],
    [0.0, 242.53716452582654, 74272.25817772302, 267467.46224597027, -1788660.613445018, 3309782.536406367, -2639571.419116363, 786421.004336574],
    [3692.2819999999997, 7.719521140140225, 75113.56617014088, 349532.76078555686, -3051222.248874603, 7328555.421886905, -7549915.221563288, 2893915.978369772],
    [6466.103096749998, 7.719521130485011, 61307.67604424168, 297362.0999031776, -3420634.2262640935, 10159770.763015902, -12772560.465394706, 5928933.7553983],
    [9239.924193499997, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
]

FINDING = re.compile(r"the major loop crosses itself: .* for \|H\| in \[([-\d.e]+), ([-\d.e]+)\] Oe, "
                     r"by up to ([-\d.e]+) G \(at \|H\| = ([-\d.e]+) Oe\)")


def old_table():
    return hystjax.ReferenceCurves.create(OLD_COEFFICIENTS, *OLD_TIP)


def crossings_by_algebra(c1, h_tip):
    """Intervals [a, b] of |H| in [0, H_tip] where g(H) = B_1(H_tip + H) + B_1(H_tip - H) > 0,
    each with its largest g (G) and where it lies (Oe): g composed as a polynomial in H, its real
    roots split [0, H_tip], the sign at each piece's midpoint says which pieces cross, and the
    maximum is at a root of g' (or an end)."""
    p1 = Polynomial(np.asarray(c1, dtype=float))
    g = p1(Polynomial([h_tip, 1.0])) + p1(Polynomial([h_tip, -1.0]))

    def real_roots(poly, lo, hi):
        r = poly.roots()
        r = r[np.abs(r.imag) < 1e-9].real
        return sorted(x for x in r if lo < x < hi)

    cuts = [0.0] + real_roots(g, 1e-9, h_tip - 1e-9) + [h_tip]
    out = []
    for a, b in itertools.pairwise(cuts):
        if g(0.5 * (a + b)) > 0:
            cand = [a, b] + real_roots(g.deriv(), a, b)
            at = max(cand, key=g)
            out.append((a, b, float(g(at)), at))
    return out


def parse(finding):
    m = FINDING.search(finding)
    assert m, finding
    return tuple(float(v) for v in m.groups())


# ---------------------------------------------------------------------------------------------
# check_curves


def test_check_finds_the_crossing_of_the_old_surrogate_table():
    table = old_table()
    truth = crossings_by_algebra(OLD_COEFFICIENTS[0], OLD_TIP[0])
    assert len(truth) == 1
    a, b, worst, at = truth[0]
    assert 0.47 < a < 0.48 and b == OLD_TIP[0] and 100.0 < worst < 120.0  # what the issue saw
    found = [f for f in hystjax.check_curves(table) if "major loop" in f]
    assert len(found) == 1, found
    lo, hi, size, where = parse(found[0])
    # printed to 4 significant digits: 5e-5 Oe and 0.05 G of rounding
    assert lo == pytest.approx(a, abs=1e-4) and hi == pytest.approx(b, abs=1e-4)
    assert size == pytest.approx(worst, abs=0.1) and where == pytest.approx(at, abs=2e-4)
    # curve 2 begins on the descending branch where -B_1(H_tip - H) = a0_2, inside that range
    x_e = [r.real for r in (Polynomial(OLD_COEFFICIENTS[0]) - Polynomial([-OLD_COEFFICIENTS[1][0]])).roots()
           if abs(r.imag) < 1e-9 and 0.0 < r.real < 2.0 * OLD_TIP[0]]
    h_begin = OLD_TIP[0] - min(x_e)
    assert a < abs(h_begin) < b
    assert "curve 2 (at H = " in found[0] and "outside the loop" in found[0]
    assert float(re.search(r"curve 2 \(at H = ([-\d.e]+) Oe\)", found[0]).group(1)) == pytest.approx(h_begin, abs=1e-4)
    assert "curve 3 " not in found[0]  # curve 3 begins at |H| < 0.472, inside the loop


def test_check_finds_a_crossing_planted_in_the_analytic_table():
    """Curve 1 of the analytic table plus A u^6 (1 - u), A = B_tip / 2, u = X / (2 H_tip) (at
    most 155 G): still from -B_tip to B_tip, but raised below the upper tip above the descending
    branch there (by about 98 G, on 0.42 < |H| < H_tip)."""
    table = make_curves()
    c = np.array(table.coefficients, dtype=np.float64)
    h_tip, b_tip = float(table.h_tip), float(table.b_tip)
    assert crossings_by_algebra(c[0], h_tip) == []
    assert not any("major loop" in f for f in hystjax.check_curves(table))
    amp, s = 0.5 * b_tip, 2.0 * h_tip
    c[0, 6] += amp / s**6
    c[0, 7] -= amp / s**7
    planted = hystjax.ReferenceCurves.create(c, h_tip, b_tip)
    truth = crossings_by_algebra(c[0], h_tip)
    assert len(truth) == 1 and truth[0][2] > 50.0
    found = [f for f in hystjax.check_curves(planted) if "major loop" in f]
    assert len(found) == 1, found
    lo, hi, size, where = parse(found[0])
    a, b, worst, at = truth[0]
    assert lo == pytest.approx(a, abs=1e-4) and hi == pytest.approx(b, abs=1e-4)
    assert size == pytest.approx(worst, rel=1e-3)  # 4 significant digits
    assert where == pytest.approx(at, abs=2e-4)


def test_check_reports_a_curve_that_begins_above_the_tip():
    """A 4-curve table whose curve 3 begins above B_tip (below the top curve): outside the loop."""
    h0, b0 = 0.5, 9000.0
    rows = [[-b0, b0 / h0, 0.0], [0.0, b0 / h0, 0.0], [1.05 * b0, 0.0, 0.0], [1.1 * b0, 0.0, 0.0]]
    findings = hystjax.check_curves(hystjax.ReferenceCurves.create(rows, h0, b0))
    assert any(f.startswith("curve 3 begins at B = 9450 G") and "outside" in f for f in findings), findings
    assert not any(f.startswith(("curve 1 ", "curve 2 ", "curve 4 ")) for f in findings), findings


def test_hystjax_check_prints_the_crossing(tmp_path, capsys):
    path = tmp_path / "old-surrogate-aem4750.json"
    path.write_text(json.dumps({"format": "hystjax-reference-curves/1", "units": {"H": "Oe", "B": "G"},
                                "tip": {"H": OLD_TIP[0], "B": OLD_TIP[1]},
                                "coefficients": OLD_COEFFICIENTS, "provenance": "test"}), encoding="utf-8")
    code = cli.main(["check", str(path)])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    lines = [line for line in out.splitlines() if "major loop crosses itself" in line]
    assert len(lines) == 1 and lines[0].startswith(f"{path}: "), out
    lo, hi, size, _ = parse(lines[0])
    a, b, worst, _ = crossings_by_algebra(OLD_COEFFICIENTS[0], OLD_TIP[0])[0]
    assert lo == pytest.approx(a, abs=1e-4) and hi == pytest.approx(b, abs=1e-4)
    assert size == pytest.approx(worst, abs=0.1)
    assert "every branch is monotonic" not in out


# ---------------------------------------------------------------------------------------------
# The joint fit's loop penalty


def scaled_curve1(table):
    """Curve 1 in the joint fit's variables: p_j = a_j (2 H_tip)^j / B_tip, j = 1..D."""
    c = np.asarray(table.coefficients, dtype=np.float64)[0]
    s = 2.0 * float(table.h_tip)
    return c[1:] * s ** np.arange(1, c.size) / float(table.b_tip)


def loop_term_by_hand(table, pen):
    """The documented penalty from the coefficients in G: mean over u = 1/2 + i / (2 n),
    i = 0..n-1, of relu(min(gap_margin, slope_margin (1 - u)) - gap)^2, gap in B_tip."""
    c = np.asarray(table.coefficients, dtype=np.float64)[0]
    h_tip, b_tip = float(table.h_tip), float(table.b_tip)
    u = 0.5 + np.arange(pen.samples) / (2.0 * pen.samples)
    x = 2.0 * h_tip * u
    gap = -(np.polynomial.polynomial.polyval(x, c) + np.polynomial.polynomial.polyval(2 * h_tip - x, c)) / b_tip
    margin = np.minimum(pen.gap_margin, pen.slope_margin * (1.0 - u))
    return float(np.mean(np.maximum(margin - gap, 0.0) ** 2))


def test_loop_penalty_is_zero_without_a_crossing_and_positive_with_one():
    from fitting import joint

    pen = joint.Penalties()
    for table in (make_curves(), presets.embedded_curves("surrogate-aem4750")):
        assert crossings_by_algebra(np.asarray(table.coefficients)[0], float(table.h_tip)) == []
        assert float(joint._loop_term(jnp.asarray(scaled_curve1(table)), pen)) == 0.0
    old = old_table()
    value = float(joint._loop_term(jnp.asarray(scaled_curve1(old)), pen))
    # a crossing of ~100 G is ~1 % of B_tip, so the mean squared hinge is of order 1e-5
    assert value > 1e-6
    assert value == pytest.approx(loop_term_by_hand(old, pen), rel=1e-9)


def test_loop_penalty_gradient_matches_finite_differences():
    """Along directions that keep curve 1 on the tip (sum p_j = 2, as joint_fit parametrises
    it), central differences of the penalty of the old (crossing) table against jax.grad."""
    from fitting import joint

    pen = joint.Penalties()
    p = scaled_curve1(old_table())
    grad = np.asarray(jax.grad(joint._loop_term)(jnp.asarray(p), pen))
    rng = np.random.default_rng(0)
    for _ in range(3):
        v = rng.normal(size=p.size)
        v -= v.mean()
        h = 1e-6
        fd = (float(joint._loop_term(jnp.asarray(p + h * v), pen))
              - float(joint._loop_term(jnp.asarray(p - h * v), pen))) / (2 * h)
        assert grad @ v == pytest.approx(fd, rel=1e-5, abs=1e-12)


@pytest.mark.slow
def test_joint_fit_objective_includes_the_loop_penalty():
    """joint_fit's penalty at the starting table, with the other penalties' weights 0: the loop
    weight times the loop term, which history.terms reports."""
    from fitting import joint

    table = old_table()
    h_tip = OLD_TIP[0]
    h = np.linspace(-h_tip, h_tip, 30)
    b = np.polynomial.polynomial.polyval(h + h_tip, np.asarray(OLD_COEFFICIENTS[0]))
    pen = joint.Penalties(ends=0.0, monotonic=0.0, order=0.0)
    _, history = joint.joint_fit(table, [joint.major_branch_measurement(h, b)], steps=1,
                                 learning_rate=0.0, fit_curves=(1,), penalties=pen)
    term = loop_term_by_hand(table, pen)
    assert term > 1e-6
    assert history.terms["loop"] == pytest.approx(term, rel=1e-9)
    assert history.penalty[0] == pytest.approx(pen.loop * term, rel=1e-9)
