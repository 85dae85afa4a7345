"""The surrogate Allegheny-Ludlum-like 8 kG data set (fitting.surrogate): the shipped file, the
model's tips against Table 4-1, the 8 kG loop's coercivity and remanence, and the Preisach
properties (return-point memory, wiping out, loop closure) the curves rely on."""

import itertools
import math

import numpy as np
import pytest

from fitting import ge1964, surrogate
from fitting.readers import read_long_csv

MODEL = surrogate.PreisachModel()
H_TIP = surrogate.TIPS_INTERNAL[-1][0]


@pytest.fixture(scope="module")
def branches():
    return surrogate.generate()


@pytest.fixture(scope="module")
def shipped():
    return read_long_csv(surrogate.DATA_FILE)


def by_kind(brs, kind):
    return [b for b in brs if b.kind == kind]


# ---- the shipped file ------------------------------------------------------------------------


def _rows(text):
    comments = [ln for ln in text.splitlines() if ln.startswith("#")]
    data = [ln.split(",") for ln in text.splitlines() if ln and not ln.startswith("#")]
    return comments, data[0], data[1:]


def test_shipped_file_is_the_regenerated_output(branches, tmp_path):
    out = tmp_path / "regen.csv"
    assert surrogate.main([str(out)]) == 0
    new = out.read_text(encoding="utf-8")
    old = surrogate.DATA_FILE.read_text(encoding="utf-8")
    c_new, h_new, r_new = _rows(new)
    c_old, h_old, r_old = _rows(old)
    assert c_new == c_old and h_new == h_old == ["curve", "kind", "H", "B"]
    assert c_old[0] == "# units: H=Oe, B=G"
    assert any(c.startswith("# provenance: SYNTHETIC") for c in c_old)
    assert len(r_new) == len(r_old)
    assert [r[:2] for r in r_new] == [r[:2] for r in r_old]
    # same numbers to the written precision (one unit in the last place, in case a platform's
    # floating point rounds a value on the other side of a digit)
    h_n, b_n = np.array([[float(r[2]), float(r[3])] for r in r_new]).T
    h_o, b_o = np.array([[float(r[2]), float(r[3])] for r in r_old]).T
    assert np.all(np.abs(h_n - h_o) <= 2e-7 * np.maximum(np.abs(h_o), 1e-3))
    assert np.max(np.abs(b_n - b_o)) <= 0.011
    # generation is deterministic in-process
    assert surrogate.csv_text(branches) == surrogate.csv_text(surrogate.generate())


def test_shipped_file_reads_clean_with_the_expected_curves(shipped):
    assert shipped.report.n_dropped == 0
    kinds = [b.kind for b in shipped.branches]
    assert kinds.count("major-ascending") == 1 and kinds.count("major-descending") == 1
    assert kinds.count("ascending") == 4 and kinds.count("descending") >= 1
    for b in shipped.branches:
        assert 50 <= b.h_oe.size <= 100


# ---- tips against Table 4-1 ------------------------------------------------------------------


def test_internal_tips_follow_from_table_4_1_and_d_m():
    expect = [(0.054, 2000.0), (0.080, 4000.0), (0.112, 6000.0), (0.285, 8000.0)]
    assert np.allclose(surrogate.TIPS_INTERNAL, expect, atol=1e-12)


@pytest.mark.parametrize("h_i, b_kg", surrogate.TIPS_INTERNAL)
def test_loop_tips_match_table_4_1(h_i, b_kg):
    # B at the Table 4-1 internal tip field within TIP_TOLERANCE (1.5 %; the fit gives <= 1.0 %)
    b = float(MODEL.tip(h_i))
    assert abs(b / b_kg - 1.0) <= surrogate.TIP_TOLERANCE
    # in the rod's external field (eq. 1) the loop reaching b_kg has its tip within 0.007 Oe of
    # the table (worst at 8 kG, where the curve is flattest: 0.0066 Oe)
    h_e = MODEL.tip_field(b_kg) + ge1964.D_M_REPORT * b_kg
    table_he = {1000.0 * bk: he for he, bk in ge1964.TABLE_4_1}[b_kg]
    assert abs(h_e - table_he) <= 0.007


def test_refit_reproduces_the_shipped_parameters():
    """A regression check: DEFAULT_PARAMS are an earlier run of this fit, kept so the shipped
    data set does not drift. The independent check is the fit's own target, the report's
    Table 4-1 (the tips within 1.05 % of its B; test_loop_tips_match_table_4_1 and the residuals
    here)."""
    params, res = surrogate.fit_tips()
    assert np.max(np.abs(res)) <= 0.0105
    d = surrogate.DEFAULT_PARAMS
    for name in ("w_irr_g", "hc_median_oe", "sigma_ln", "sigma_u_oe"):
        assert getattr(params, name) == pytest.approx(getattr(d, name), rel=2e-3)


def test_shipped_major_loop_tip(shipped):
    up, down = shipped.major_ascending(), shipped.major_descending()
    assert up.h_oe[0] == pytest.approx(-H_TIP) and up.h_oe[-1] == pytest.approx(H_TIP)
    assert down.h_oe[0] == pytest.approx(H_TIP) and down.h_oe[-1] == pytest.approx(-H_TIP)
    b_tip = float(MODEL.tip(H_TIP))
    for b in (up.b_g[-1], down.b_g[0], -up.b_g[0], -down.b_g[-1]):
        assert b == pytest.approx(b_tip, abs=0.01)
    assert abs(b_tip / 8000.0 - 1.0) <= surrogate.TIP_TOLERANCE


# ---- coercivity and remanence ----------------------------------------------------------------


def _zero_crossing(h, b):
    i = int(np.flatnonzero(np.sign(b[:-1]) != np.sign(b[1:]))[0])
    return h[i] - b[i] * (h[i + 1] - h[i]) / (b[i + 1] - b[i])


def test_8kg_coercivity_and_remanence_are_plausible(shipped):
    lo, hi = surrogate.PLAUSIBLE_HC_OE
    flo, fhi = surrogate.PLAUSIBLE_BR_FRACTION
    hc = MODEL.coercivity(H_TIP)
    br = MODEL.remanence(H_TIP)
    b_tip = float(MODEL.tip(H_TIP))
    # the bands are the published ranges for annealed 48 % Ni-Fe (fitting.surrogate's docstring),
    # 2.5x wide because the report's heat, anneal and loop depth are unknown: the lost curves
    # have no value to check against, only plausibility. The 1 % checks below pin the shipped
    # data file to the model.
    assert lo <= hc <= hi
    assert flo <= br / b_tip <= fhi
    # the same from the shipped points (linear interpolation)
    down = shipped.major_descending()
    hc_data = -_zero_crossing(down.h_oe, down.b_g)
    br_data = np.interp(0.0, down.h_oe[::-1], down.b_g[::-1])
    assert hc_data == pytest.approx(hc, rel=0.01)
    assert br_data == pytest.approx(br, rel=0.01)
    up = shipped.major_ascending()
    assert _zero_crossing(up.h_oe, up.b_g) == pytest.approx(hc, rel=0.01)  # symmetric loop


def test_lower_loops_have_lower_coercivity():
    hcs = [MODEL.coercivity(h) for h, _ in surrogate.TIPS_INTERNAL]
    assert all(a < b for a, b in itertools.pairwise(hcs))
    assert hcs[0] < surrogate.TIPS_INTERNAL[0][0]  # the 2 kG loop's Hc below its tip field


# ---- Preisach properties ---------------------------------------------------------------------


def test_everett_basic_properties():
    p = surrogate.DEFAULT_PARAMS
    assert float(MODEL.everett(math.inf, -math.inf)) == pytest.approx(p.w_irr_g, rel=1e-9)
    assert float(MODEL.everett(0.1, 0.1)) == 0.0 and float(MODEL.everett(0.0, 0.1)) == 0.0
    a = np.linspace(-0.3, 0.3, 13)
    # symmetry of the density: E(a, b) = E(-b, -a); monotone in each argument
    assert np.allclose(MODEL.everett(a, -0.3), MODEL.everett(0.3, -a), rtol=1e-10, atol=1e-9)
    e = MODEL.everett(a, -0.3)
    assert np.all(np.diff(e) >= 0)


def test_trace_return_point_memory_and_wiping_out():
    m, M = -0.05, 0.12
    path = np.concatenate([
        np.linspace(0.0, H_TIP, 30), np.linspace(H_TIP, m, 40),       # down to the minimum m
        np.linspace(m, M, 40),                                          # up to M (point P)
        np.linspace(M, 0.01, 30), np.linspace(0.01, M, 30),            # an inner minor loop
        np.linspace(M, 0.2, 20),                                        # past M
    ])
    b = MODEL.trace(path, initial="ac-demagnetized")
    i_p1 = 30 + 40 + 40 - 1
    i_p2 = i_p1 + 30 + 30
    assert path[i_p1] == path[i_p2] == M
    assert b[i_p2] == pytest.approx(b[i_p1], abs=1e-6)           # return-point memory
    # wiping out: after passing M, the curve continues the first-order curve from m
    ref = MODEL.trace(np.concatenate([np.linspace(0.0, H_TIP, 30), np.linspace(H_TIP, m, 40),
                                      np.linspace(m, 0.2, 60)]), initial="ac-demagnetized")
    assert b[-1] == pytest.approx(ref[-1], abs=1e-6)


def test_trace_minor_loop_closes():
    path = np.concatenate([np.linspace(-H_TIP, H_TIP, 50), np.linspace(H_TIP, -0.03, 40),
                           np.linspace(-0.03, 0.06, 30), np.linspace(0.06, -0.03, 30),
                           np.linspace(-0.03, 0.06, 30)])
    b = MODEL.trace(path)
    i1 = 50 + 40 - 1                    # at -0.03: the loop's bottom
    assert path[i1] == path[i1 + 60] == -0.03 and path[i1 + 30] == path[i1 + 90] == 0.06
    assert b[i1 + 30] == pytest.approx(b[i1 + 90], abs=1e-6)          # closes at the top
    assert b[i1] == pytest.approx(b[i1 + 60], abs=1e-6)               # and at the bottom
    # the descending leg lies above the ascending leg of the same minor loop (no crossing)
    up = b[i1 + 1:i1 + 31]
    down = b[i1 + 31:i1 + 61][::-1]
    assert np.allclose(path[i1 + 1:i1 + 31], path[i1 + 31:i1 + 61][::-1])
    assert np.all(down >= up - 1e-6) and np.max(down - up) > 100.0


def test_closed_forms_match_the_traced_history():
    """The generator's closed forms (demagnetised start) agree with the stack algorithm after an
    AC demagnetisation: the major loop, a reversal curve and the minor descending branch."""
    h_r = MODEL.field_on_descending(-0.2 * float(MODEL.tip(H_TIP)), H_TIP)
    up = np.linspace(-H_TIP, H_TIP, 25)
    path = np.concatenate([[0.0, H_TIP], up[::-1], up, np.linspace(H_TIP, h_r, 25),
                           np.linspace(h_r, H_TIP, 25)])
    b = MODEL.trace(path, initial="ac-demagnetized")
    b_down, b_up = b[2:27], b[27:52]
    tol = 2.0  # G: the AC demagnetisation is a 400-step staircase, not the ideal state
    assert np.allclose(b_down, MODEL.major_descending(up[::-1], H_TIP), atol=tol)
    assert np.allclose(b_up, MODEL.major_ascending(up, H_TIP), atol=tol)
    forc = np.linspace(h_r, H_TIP, 25)
    assert np.allclose(b[-25:], MODEL.ascending_reversal(forc, h_r, H_TIP), atol=tol)


# ---- the curves ------------------------------------------------------------------------------


def test_all_branches_monotonic(branches):
    for br in branches:
        s = 1.0 if br.kind in ("major-ascending", "ascending") else -1.0
        assert np.all(s * np.diff(br.h_oe) > 0), br.name
        assert np.all(s * np.diff(br.b_g) >= 0), br.name


def test_ascending_curves_start_on_the_descending_branch_and_end_at_the_tip(branches):
    asc = by_kind(branches, "ascending")
    b_tip = float(MODEL.tip(H_TIP))
    assert len(asc) == 4
    begins = []
    for br in asc:
        h0, b0 = br.h_oe[0], br.b_g[0]
        assert b0 == pytest.approx(float(MODEL.major_descending(h0, H_TIP)), abs=0.01)
        assert br.h_oe[-1] == pytest.approx(H_TIP) and br.b_g[-1] == pytest.approx(b_tip, abs=0.01)
        begins.append(b0 / b_tip)
        # inside the major loop
        assert np.all(br.b_g <= MODEL.major_descending(br.h_oe, H_TIP) + 1e-6)
        assert np.all(br.b_g >= MODEL.major_ascending(br.h_oe, H_TIP) - 1e-6)
    assert np.allclose(sorted(begins), surrogate.ASCENDING_BEGIN_FRACTIONS, atol=1e-6)


def test_minor_descending_branch_lies_inside_the_major_loop(shipped):
    up, down = shipped.major_ascending(), shipped.major_descending()
    b_tip = up.b_g[-1]
    (minor,) = shipped.descending()
    # begins on the major ascending branch at +0.3 B_tip
    assert minor.b_g[0] == pytest.approx(float(MODEL.major_ascending(minor.h_oe[0], H_TIP)),
                                         abs=0.01)
    assert minor.b_g[0] / b_tip == pytest.approx(surrogate.MINOR_BEGIN_FRACTION, abs=1e-6)
    assert minor.h_oe[-1] == pytest.approx(surrogate.MINOR_END_FIELD_FRACTION * H_TIP)
    # between the shipped major branches (linear interpolation of their points, with the
    # interpolation error's allowance) and strictly inside the model's loop
    upper = np.interp(minor.h_oe, down.h_oe[::-1], down.b_g[::-1])
    lower = np.interp(minor.h_oe, up.h_oe, up.b_g)
    assert np.all(minor.b_g <= upper + 20.0) and np.all(minor.b_g >= lower - 20.0)
    inner = slice(1, None)
    assert np.all(minor.b_g[inner] < MODEL.major_descending(minor.h_oe[inner], H_TIP))
    assert np.all(minor.b_g[inner] > MODEL.major_ascending(minor.h_oe[inner], H_TIP))
    # it is a minor-loop branch: closing the loop (H back up) returns to its start point
    path = np.concatenate([[0.0, H_TIP, -H_TIP], minor.h_oe, minor.h_oe[::-1]])
    b = MODEL.trace(path, initial="ac-demagnetized")
    assert b[-1] == pytest.approx(minor.b_g[0], abs=2.0)
    assert np.allclose(b[3:3 + minor.h_oe.size], minor.b_g, atol=2.0)


def test_data_set_runs_through_the_ge1964_pipeline(shipped):
    up = shipped.major_ascending()
    table = ge1964.build_table(up, shipped.ascending(), h_tip_oe=float(up.h_oe[-1]),
                               b_tip_g=float(up.b_g[-1]), d_m=ge1964.D_M_REPORT)
    rep = ge1964.residual_report([up, *shipped.ascending()], table, d_m=ge1964.D_M_REPORT)
    assert rep.max_error < 0.03 * float(up.b_g[-1])
