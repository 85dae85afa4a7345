"""Property-based tests (hypothesis) of the HYSTOR tracer on random field histories: the report's
rules as invariants that must hold for every history, not only the hand-picked ones.

* return-point memory and wiping out (rules 2 and 3 of section 4.2.1): any excursion that stays
  inside the present branch's range [h_begin, h_now] and comes back to h_now leaves no trace:
  beyond h_now, B equals B without the excursion, and so does the stack depth;
* B never leaves [-B_tip, B_tip], the stack depth never leaves [2, capacity], however far the
  field goes beyond the tips and however small the stack;
* the traced B, depth and direction equal those of the literal transcription of the report
  (tests/reference_hystor.py).

All histories have one length, padded with a plateau (a repeated field changes nothing, eq. 52),
so that one compiled program serves every example. H in Oe, B in G.
"""

from __future__ import annotations

import numpy as np
from analytic_loop import make_curves
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference_hystor import trace_reference

import hystjax

CURVES = make_curves()
H_TIP, B_TIP = float(CURVES.h_tip), float(CURVES.b_tip)
N = 96  # samples per history
TOL = 1e-9 * B_TIP
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

_trace = hystjax.trace  # jitted, capacity static


def _pad(fields):
    fields = list(fields)
    assert len(fields) <= N
    return np.asarray(fields + [fields[-1]] * (N - len(fields)), dtype=np.float64)


def _run(fields, capacity=128, increment=None):
    out = _trace(CURVES, _pad(fields), initial_increment=increment, capacity=capacity)
    return np.asarray(out.b), np.asarray(out.depth), np.asarray(out.direction), out


def _ramp(a, b, steps):
    """``steps`` samples from a (exclusive) to b (inclusive)."""
    return list(np.linspace(a, b, steps + 1)[1:])


fraction = st.floats(0.05, 0.95)


@SETTINGS
@given(h_low=st.floats(-0.8, -0.1), rise=st.floats(0.15, 0.9), wiggle=st.lists(fraction, min_size=1, max_size=6),
       beyond=st.floats(0.02, 0.3))
def test_an_excursion_inside_the_branch_leaves_no_trace(h_low, rise, wiggle, beyond):
    """Down from 0 to h_low (a reversal), up to h_now; then an excursion of reversals that stays
    strictly between h_low and h_now, back to h_now, and on up. Beyond h_now the history without
    the excursion and the one with it give the same B and depth (return-point memory for the
    last loop, wiping out of every inner one)."""
    h_low *= H_TIP
    h_now = h_low + rise * (0.85 * H_TIP - h_low)
    h_end = min(h_now + beyond * H_TIP, 0.9 * H_TIP)
    base = [0.0] + _ramp(0.0, h_low, 6) + _ramp(h_low, h_now, 8)
    tail = _ramp(h_now, h_end, 6)
    excursion, here = [], h_now
    for k, f in enumerate(wiggle + [0.5]):
        # alternate down and up, each turn strictly inside (h_low, h_now) and inside the last turn
        target = h_low + f * (here - h_low) if k % 2 == 0 else here + f * (h_now - here)
        excursion += _ramp(here, target, 3)
        here = target
    eps = 1e-10 * H_TIP
    excursion += _ramp(here, h_now - eps, 4) + [h_now]  # just short of h_now, then on it
    b0, d0, s0, _ = _run(base + tail)
    b1, d1, s1, _ = _run(base + excursion + tail)
    i0, i1 = len(base), len(base) + len(excursion)
    n = len(tail)
    np.testing.assert_allclose(b1[i1:i1 + n], b0[i0:i0 + n], atol=TOL)
    np.testing.assert_array_equal(d1[i1:i1 + n], d0[i0:i0 + n])
    np.testing.assert_array_equal(s1[i1:i1 + n], s0[i0:i0 + n])
    # the loop closes on its reversal point: just short of h_now (before the pops of rule 3)
    # the inner branch is already at B(h_now), to within its slope (< 1e5 G/Oe) times 1e-10 H_tip
    assert abs(b1[i1 - 2] - b0[i0 - 1]) < TOL + 1e5 * eps
    assert abs(b1[i1 - 1] - b0[i0 - 1]) < TOL


history = st.lists(st.floats(-1.3, 1.3), min_size=2, max_size=N)


@SETTINGS
@given(fields=history, capacity=st.integers(4, 8))
def test_flux_density_and_depth_stay_in_bounds(fields, capacity):
    """Random jumps reaching 1.3 H_tip beyond either tip, into a stack of 4 to 8 entries: B stays
    within +-B_tip and the depth within [2, capacity]; overflows and beyond-tip samples are
    counted, never silent."""
    h = _pad(np.asarray(fields) * H_TIP)
    b, depth, direction, out = _run(h, capacity=capacity)
    assert np.all(np.abs(b) <= B_TIP * (1 + 1e-12))
    assert np.all((depth >= 2) & (depth <= capacity))
    # a sample counts as beyond the tip when it is at or beyond the tip the rod is heading for
    assert int(out.beyond_tip_count) == int(np.sum(direction * h >= H_TIP))
    assert np.all(b[direction * h >= H_TIP] == direction[direction * h >= H_TIP] * B_TIP)


@SETTINGS
@given(fields=st.lists(st.floats(-1.1, 1.1), min_size=2, max_size=N),
       capacity=st.sampled_from([4, 6, 128]), increment=st.sampled_from([None, 1.0, -1.0, 0.0]))
def test_equals_the_literal_transcription_of_the_report(fields, capacity, increment):
    """The vectorised tracer against tests/reference_hystor.py, a plain-Python transcription of
    the report's flowchart, on random histories (with plateaus, overflows, and fields beyond the
    tips)."""
    h = _pad(np.round(np.asarray(fields) * H_TIP, 4))  # rounding makes exact repeats common
    b, depth, direction, out = _run(h, capacity=capacity, increment=increment)
    ref = trace_reference(np.asarray(CURVES.coefficients).tolist(), H_TIP, B_TIP, h.tolist(),
                          initial_increment=increment, capacity=capacity)
    np.testing.assert_allclose(b, ref["B"], atol=TOL)
    np.testing.assert_array_equal(depth, ref["depth"])
    np.testing.assert_array_equal(direction, ref["direction"])
    assert int(out.overflow_count) == ref["overflow_count"]
    assert int(out.beyond_tip_count) == ref["beyond_tip_count"]
