"""Physics of the HYSTOR curve-tracing model (GE 1964, section 4.2), checked against the analytic
loop the test table was fitted to, against an independent literal transcription of the report
(tests/reference_hystor.py), and against the properties the report's three rules imply."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_tree_allclose
from reference_hystor import trace_reference

import hystjax
from hystjax import curve_flux_density, init_rod, peek_flux_density, trace, update_rod

H_TIP = 0.5924
B_TIP = 9200.0

trace_jit = trace  # jitted, capacity static


def p(curves, k, x):
    """Reference curve k (1-based, as in the report) at translated field x (Oe)."""
    return np.polynomial.polynomial.polyval(np.asarray(x), np.asarray(curves.coefficients[k - 1]))


def segments(*points, n=200):
    """A piecewise-linear field history through the given turning points (Oe), n samples per
    segment, each turning point sampled exactly once."""
    parts = [np.linspace(points[0], points[1], n)]
    for a, b in zip(points[1:-1], points[2:]):
        parts.append(np.linspace(a, b, n)[1:])
    return np.concatenate(parts)


def run(curves, h, **kwargs):
    out = trace_jit(curves, jnp.asarray(h), **kwargs)
    return np.asarray(out.b), out


# ---------------------------------------------------------------------------------------------
# The major loop and the curve through its two end points


def test_monotonic_sweep_reproduces_major_loop_polynomial(curves):
    h = np.linspace(-H_TIP, H_TIP, 2001)[:-1]  # stop short of the tip (the tip itself resets)
    b, out = run(curves, h)
    np.testing.assert_allclose(b, p(curves, 1, h + H_TIP), rtol=0, atol=1e-9 * B_TIP)
    assert np.all(np.asarray(out.depth) == 2)
    # descending: the same branch in sign-flipped coordinates
    b_down, _ = run(curves, -h)
    np.testing.assert_allclose(b_down, -p(curves, 1, h + H_TIP), rtol=0, atol=1e-9 * B_TIP)


def test_initial_flux_density_is_eq_37_38(curves):
    """Eqs (37)-(38): X = s (H0 - H_c2), B = s P1(X), when curve 1 ends on the tip."""
    for h0 in (-0.4, -0.1, 0.0, 0.25, 0.5):
        for s in (1.0, -1.0):
            state = init_rod(curves, h0, s)
            x = s * h0 + H_TIP
            assert float(state.b) == pytest.approx(s * p(curves, 1, x), abs=1e-9 * B_TIP)
            assert int(state.depth) == 2 and float(state.direction) == s


def test_curve_passes_through_both_end_points(curves):
    """Eqs (72), (73), (75): every derived curve begins at its beginning point and ends at its end
    point, for beginning points at all heights of the table and both directions."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        s = rng.choice([-1.0, 1.0])
        hb, he = np.sort(rng.uniform(-H_TIP, H_TIP, 2))[:: int(s)]
        bb = s * rng.uniform(-B_TIP, 0.97 * B_TIP)
        be = s * rng.uniform(s * bb, B_TIP)
        f = lambda h: float(curve_flux_density(curves, hb, bb, he, be, s, h))  # noqa: E731
        assert f(hb) == pytest.approx(bb, abs=1e-9 * B_TIP)
        assert f(he) == pytest.approx(be, abs=1e-9 * B_TIP)


def test_curve_beginning_on_a_reference_curve_is_that_curve(curves, table_reversal_fields):
    """Eq (70) selects curve k and k+1 with kA = 0 when B_begin = a0_k, and eq (73) gives kC = 0
    when curve k ends on the tip: the derived curve is reference curve k itself."""
    a0 = np.asarray(curves.coefficients[:, 0])
    for k in range(2, 11):
        hb = table_reversal_fields[k - 1]
        x = np.linspace(0.0, H_TIP - hb, 50)
        got = curve_flux_density(curves, hb, a0[k - 1], H_TIP, B_TIP, 1.0, hb + x)
        np.testing.assert_allclose(got, p(curves, k, x), atol=1e-9 * B_TIP)


def test_beginning_below_major_loop_uses_major_loop(curves):
    """Text after eq (71): a beginning below curve 1 uses the major loop with coefficient 0."""
    x = np.linspace(0.0, 0.8, 30)
    got = curve_flux_density(curves, -0.5, -B_TIP - 50.0, H_TIP, B_TIP, 1.0, -0.5 + x)
    np.testing.assert_allclose(got, p(curves, 1, x), atol=1e-9 * B_TIP)


def test_interpolated_reversal_curves_match_the_analytic_loop(curves, loop):
    """Section 4.3.1.3 checked the scheme against a measured curve not used in the fit; here
    reversals at fields between the table's curves are traced and compared with the analytic
    first-order reversal curves (the table's own fitting error is about 1 % of B_tip)."""
    worst = 0.0
    for h_rev in np.linspace(-0.5, 0.45, 9):
        h = segments(H_TIP * 0.999, h_rev, H_TIP * 0.999, n=300)
        b, _ = run(curves, h, initial_increment=-1.0)
        up = h[299:]
        worst = max(worst, np.max(np.abs(b[299:] - loop.forc(h_rev, up))))
    assert worst < 0.03 * B_TIP


# ---------------------------------------------------------------------------------------------
# Rules 2 and 3: reversals, end points, return-point memory


def test_no_jump_at_a_reversal(curves):
    """B after a reversal leaves from the reversal point: the change over the first step after
    the reversal shrinks in proportion to the step."""
    base = segments(H_TIP * 0.99, -0.2, 0.15, n=300)
    b_rev = run(curves, base)[0][-1]
    jumps = []
    for step in (1e-2, 1e-3, 1e-4, 1e-5):
        b, _ = run(curves, np.append(base, 0.15 - step))
        jumps.append(abs(b[-1] - b_rev))
    jumps = np.array(jumps)
    assert np.all(jumps[1:] < jumps[:-1])
    slopes = jumps / np.array([1e-2, 1e-3, 1e-4, 1e-5])
    assert np.all(slopes < 1.0e5)  # G/Oe: bounded slope, no jump
    # and along a whole history with many reversals, |dB| <= max slope * |dH|
    t = np.linspace(0, 40, 4000)
    h = 0.45 * np.sin(t) * np.exp(-t / 30) + 0.1 * np.sin(3.7 * t)
    b, _ = run(curves, h)
    assert np.max(np.abs(np.diff(b)) / np.maximum(np.abs(np.diff(h)), 1e-15)) < 1.0e5


def test_new_curve_ends_at_prior_reversal_point(curves):
    h1, h2 = -0.2, 0.25
    h = segments(H_TIP * 0.99, h1, h2, h1, n=250)
    b, out = run(curves, h)
    i1 = 249  # first visit of h1 (reversal point)
    assert h[i1] == h1 and h[-1] == h1
    assert b[-1] == pytest.approx(b[i1], abs=1e-9 * B_TIP)


def test_return_point_memory(curves):
    """After an excursion H1 -> H2 -> back past H1, B rejoins the earlier curve at H1 and
    continues on it (rule 3), exactly as if the excursion had not happened."""
    grid = np.linspace(H_TIP * 0.99, -0.45, 500)
    direct, _ = run(curves, grid)
    i1 = 200
    h1 = grid[i1]
    excursion = np.linspace(h1, 0.3, 150)[1:]
    back = np.linspace(0.3, h1, 150)[1:-1]
    h = np.concatenate([grid[: i1 + 1], excursion, back, grid[i1:]])
    b, out = run(curves, h)
    n_tail = len(grid) - i1
    np.testing.assert_allclose(b[-n_tail:], direct[i1:], atol=1e-9 * B_TIP)
    # the stack returns to the major loop's depth once the excursion is wiped out
    assert int(out.depth[-1]) == 2


def test_nested_return_point_memory_restores_outer_loops(curves):
    """Nested excursions, each closed: after closing both, B follows the outermost curve."""
    outer = segments(H_TIP * 0.99, -0.3, 0.35, n=300)  # reversal at -0.3, ascending
    ref_tail = np.linspace(0.35, 0.5, 100)[1:]
    direct, _ = run(curves, np.concatenate([outer, ref_tail]))
    nested = np.concatenate([
        outer[:-1], segments(0.35, 0.0, 0.2, 0.05, 0.2, 0.0, 0.35, n=80)[:-1], [0.35], ref_tail
    ])
    b, _ = run(curves, nested)
    np.testing.assert_allclose(b[-len(ref_tail):], direct[-len(ref_tail):], atol=1e-9 * B_TIP)


@pytest.mark.parametrize("h1,h2", [(-0.3, 0.3), (-0.1, 0.4), (0.05, 0.2), (-0.5, -0.2)])
def test_repeated_cycle_is_one_closed_dissipative_loop(curves, h1, h2):
    n = 200
    cycle = segments(h1, h2, h1, n=n)[1:]
    h = np.concatenate([segments(H_TIP * 0.99, h1, n=n), np.tile(cycle, 4)])
    b, out = run(curves, h)
    loops = b[n - 1 :][1:].reshape(4, -1)
    for later in loops[1:]:
        np.testing.assert_allclose(later, loops[0], atol=1e-9 * B_TIP)
    # closed: it ends where it began
    assert loops[0][-1] == pytest.approx(b[n - 1], abs=1e-9 * B_TIP)
    # dissipative: the area enclosed, \oint H dB, is positive
    hh = np.concatenate([[h1], cycle])
    bb = np.concatenate([[b[n - 1]], loops[0]])
    area = np.sum(0.5 * (hh[1:] + hh[:-1]) * np.diff(bb))
    assert area > 0
    assert int(np.max(out.depth)) <= 4


def test_major_loop_area(curves):
    r"""The major loop's enclosed area (energy per cycle, G*Oe) equals the integral of the gap
    between its branches: \oint H dB = \int (B_down - B_up) dH over [-H_tip, H_tip]."""
    h = segments(-H_TIP * 0.9999, H_TIP * 0.9999, -H_TIP * 0.9999, n=4000)
    b, _ = run(curves, h)
    area = np.sum(0.5 * (h[1:] + h[:-1]) * np.diff(b))
    x = np.linspace(-H_TIP, H_TIP, 20001)
    gap = -p(curves, 1, H_TIP - x) - p(curves, 1, x + H_TIP)
    expected = np.sum(0.5 * (gap[1:] + gap[:-1]) * np.diff(x))
    assert area == pytest.approx(expected, rel=2e-3)
    assert area > 0


def test_sign_symmetry(curves):
    rng = np.random.default_rng(3)
    for _ in range(5):
        h = 0.55 * np.tanh(np.cumsum(rng.normal(0, 0.04, 400)))
        h[1] = h[0] + 0.01  # a definite initial direction
        b, _ = run(curves, h)
        b_neg, _ = run(curves, -h)
        np.testing.assert_allclose(b_neg, -b, atol=1e-9 * B_TIP)


def test_plateau_changes_nothing(curves):
    """Eq (52): a zero increment counts as a reversal and the present increment becomes minus
    the previous one; repeated samples anywhere leave every other sample's B unchanged."""
    t = np.linspace(0, 12, 600)
    h = 0.5 * np.sin(t) + 0.05 * np.sin(5 * t)
    b, _ = run(curves, h)
    rng = np.random.default_rng(4)
    repeat = rng.integers(1, 4, size=h.size)
    repeat[rng.random(h.size) < 0.7] = 1
    b_rep, _ = run(curves, np.repeat(h, repeat))
    np.testing.assert_allclose(b_rep, np.repeat(b, repeat), atol=1e-9 * B_TIP)


# ---------------------------------------------------------------------------------------------
# The independent literal transcription


def _histories():
    rng = np.random.default_rng(5)
    t = np.linspace(0, 25, 400)
    yield 0.7 * np.tanh(np.cumsum(rng.normal(0, 0.05, 400)))  # random walk, beyond the tips
    yield 0.5 * np.sin(t) * np.exp(-t / 15) + 0.1 * np.sin(3.1 * t) + 0.02 * rng.normal(size=400)
    yield np.round(rng.uniform(-0.65, 0.65, 400), 2)  # jumps, exact repeats, beyond the tips
    yield np.repeat(np.round(0.4 * np.sin(t), 3), 2)  # plateaus everywhere
    yield np.full(50, 0.1)  # never changes


@pytest.mark.parametrize("capacity", [4, 7, 32])
def test_agrees_with_literal_transcription_of_the_report(curves, capacity):
    coeffs = np.asarray(curves.coefficients).tolist()
    for h in _histories():
        for inc in (None, 1.0, -1.0):
            ref = trace_reference(coeffs, H_TIP, B_TIP, h.tolist(), initial_increment=inc,
                                  capacity=capacity)
            b, out = run(curves, h, initial_increment=inc, capacity=capacity)
            np.testing.assert_allclose(b, ref["B"], atol=1e-9 * B_TIP)
            np.testing.assert_array_equal(np.asarray(out.depth), ref["depth"])
            np.testing.assert_array_equal(np.asarray(out.direction), ref["direction"])
            assert int(out.overflow_count) == ref["overflow_count"]
            assert int(out.beyond_tip_count) == ref["beyond_tip_count"]


# ---------------------------------------------------------------------------------------------
# Policies where the 1964 program stopped


def test_overflow_policy_forgets_innermost_loop_and_is_counted(curves):
    """Shrinking nested oscillation: every reversal nests inside the last, so each one pushes.
    With capacity 6 the stack is full after 4 of the 11 reversals; a reversal on a full stack
    forgets the innermost pair and pushes (depth 6 -> 5), the next one fills it again, so 4 of
    the remaining 7 overflow. Each is counted, and B stays on a valid, continuous curve."""
    amps = 0.5 * 0.8 ** np.arange(12)
    turning = np.empty(12)
    turning[0::2], turning[1::2] = -amps[0::2], amps[1::2]
    h = segments(H_TIP * 0.99, *turning, n=60)
    b_small, small = run(curves, h, capacity=6)
    b_big, big = run(curves, h, capacity=64)
    reversals = len(turning) - 1  # the last turning point is the last sample
    assert int(big.overflow_count) == 0 and int(np.max(big.depth)) == 2 + reversals
    assert int(small.overflow_count) == 4
    ref = trace_reference(np.asarray(curves.coefficients).tolist(), H_TIP, B_TIP, h.tolist(),
                          capacity=6)
    assert ref["overflow_count"] == 4
    np.testing.assert_allclose(b_small, ref["B"], atol=1e-9 * B_TIP)
    assert int(np.max(small.depth)) <= 6
    # identical until the stack first fills
    full = np.argmax(np.asarray(big.depth) > 6)
    np.testing.assert_allclose(b_small[:full], b_big[:full], atol=1e-9 * B_TIP)
    # continuous everywhere and within the loop
    assert np.max(np.abs(np.diff(b_small)) / np.abs(np.diff(h))) < 1e5
    assert np.all(np.abs(b_small) <= B_TIP)
    messages = hystjax.health_messages(small.final)
    assert any("overflowed 4 time(s)" in m for m in messages)


def test_beyond_tip_policy(curves):
    """s H >= H_tip resets to the major loop, B = s B_tip while out there; a reversal out there
    stores the tip and B stays at the tip until the field comes back inside, then follows the
    descending major branch."""
    out_and_back = segments(0.0, 0.8, -0.3, n=200)
    b, out = run(curves, out_and_back)
    beyond = out_and_back >= H_TIP
    i_peak = 199
    np.testing.assert_array_equal(b[: i_peak + 1][beyond[: i_peak + 1]], B_TIP)
    after = np.arange(out_and_back.size) > i_peak
    np.testing.assert_array_equal(b[after & beyond], B_TIP)
    inside = after & ~beyond
    np.testing.assert_allclose(b[inside], -p(curves, 1, H_TIP - out_and_back[inside]), atol=1e-9 * B_TIP)
    assert int(out.beyond_tip_count) == int(np.sum(beyond[: i_peak + 1]))
    assert int(out.depth[-1]) == 3  # the tip stored as the beginning point of the descending branch
    messages = hystjax.health_messages(out.final)
    assert any("beyond the major-loop tip" in m for m in messages)
    with pytest.warns(RuntimeWarning, match="beyond the major-loop tip"):
        hystjax.warn_health(out.final)


def test_starting_beyond_the_tip(curves):
    state = init_rod(curves, 0.7, 1.0)
    assert float(state.b) == B_TIP and int(state.beyond_tip_count) == 1
    state = init_rod(curves, -0.7, 1.0)  # beyond the far tip, heading inward: held at -B_tip
    assert float(state.b) == -B_TIP


def test_peek_commits_nothing(curves):
    h = segments(0.5, -0.2, 0.1, n=100)
    out = trace_jit(curves, jnp.asarray(h))
    for h_next in (0.12, 0.05, -0.3, 0.7):
        peeked = peek_flux_density(curves, out.final, h_next)
        assert float(peeked) == float(update_rod(curves, out.final, h_next).b)
    # the state is unchanged: continuing the trace gives the same as tracing the whole history
    more = np.linspace(0.1, 0.3, 20)[1:]
    cont = hystjax.trace_from(curves, out.final, jnp.asarray(more))
    whole = trace_jit(curves, jnp.asarray(np.concatenate([h, more])))
    np.testing.assert_allclose(cont.b, whole.b[len(h):], atol=1e-12 * B_TIP)


# ---------------------------------------------------------------------------------------------
# jit, vmap, grad


@pytest.mark.slow
def test_vmap_equals_loop(curves):
    rng = np.random.default_rng(6)
    batch = 0.6 * np.tanh(np.cumsum(rng.normal(0, 0.05, (16, 300)), axis=1))
    batched = jax.jit(jax.vmap(lambda h: trace(curves, h, capacity=8)))(jnp.asarray(batch))
    # The same decisions (depths equal everywhere) and the same B to rounding: the batched
    # program fuses the arithmetic differently (each member takes the common or the full path
    # of the update by a select, where one trace takes one by a branch).
    for i in range(batch.shape[0]):
        single = trace_jit(curves, jnp.asarray(batch[i]), capacity=8)
        np.testing.assert_allclose(np.asarray(batched.b[i]), np.asarray(single.b), rtol=0,
                                   atol=1e-13 * B_TIP)
        np.testing.assert_array_equal(np.asarray(batched.depth[i]), np.asarray(single.depth))
    # vmap over rods inside a scan over steps (the simulator's layout): (steps, rods)
    fields = jnp.asarray(batch.T)
    state = jax.vmap(lambda h0, d: init_rod(curves, h0, d, capacity=8))(fields[0], fields[1] - fields[0])

    def step(state, h):
        state = jax.vmap(update_rod, in_axes=(None, 0, 0))(curves, state, h)
        return state, state.b

    _, b_steps = jax.lax.scan(step, state, fields[1:])
    np.testing.assert_allclose(np.asarray(b_steps).T, np.asarray(batched.b)[:, 1:], atol=1e-9 * B_TIP)


def _rod_histories(n=400):
    """Four rods' field histories (Oe), rods along the last axis: random walks that reverse,
    nest, pass their end points (pops), overflow a stack of 6 and go beyond the tips."""
    rng = np.random.default_rng(3)
    rate = np.zeros((4, n))
    for j in range(1, n):  # a persistent rate of change: runs of steps between reversals
        rate[:, j] = 0.95 * rate[:, j - 1] + rng.normal(0, 0.015, 4)
    walks = 0.9 * np.tanh(np.cumsum(rate, axis=1))
    return jnp.asarray(walks.T)


def _rods(curves, fields, capacity):
    return jax.vmap(lambda h0, d: init_rod(curves, h0, d, capacity=capacity))(
        fields[0], fields[1] - fields[0])


def test_rods_updated_together_follow_each_rod_alone(curves):
    """update_rods (one lax.cond for all rods: the full path of eqs. 62-68 only in steps where a
    rod needs it) and update_rods without branching give each rod the history that update_rod
    gives it alone: the same depths, overflow and beyond-tip counts, and B to rounding. The
    histories exercise every case: steps where all rods take the short path, steps where one
    pops, overflows and resets."""
    fields, cap = _rod_histories(), 6
    rods0 = _rods(curves, fields, cap)

    def run_together(branching):
        def body(rods, h):
            peeked = hystjax.hysteresis.peek_rods(curves, rods, h, branching=branching)
            rods = hystjax.hysteresis.update_rods(curves, rods, h, branching=branching)
            return rods, (rods.b, rods.depth, peeked)
        final, out = jax.jit(lambda r, f: jax.lax.scan(body, r, f))(rods0, fields[1:])
        return final, [np.asarray(o) for o in out]

    alone = [trace_jit(curves, fields[:, i], capacity=cap) for i in range(4)]
    b_alone = np.stack([np.asarray(a.b)[1:] for a in alone], axis=1)
    depth_alone = np.stack([np.asarray(a.depth)[1:] for a in alone], axis=1)
    pops = np.sum(np.diff(depth_alone, axis=0) < 0)
    short = np.all(np.diff(depth_alone, axis=0) >= 0, axis=1)
    assert pops > 20 and short.mean() > 0.5  # both paths taken, many times
    for branching in (True, False):
        final, (b, depth, peeked) = run_together(branching)
        np.testing.assert_array_equal(depth, depth_alone)
        np.testing.assert_allclose(b, b_alone, rtol=0, atol=1e-13 * B_TIP)
        np.testing.assert_allclose(peeked, b, rtol=0, atol=1e-13 * B_TIP)  # peek = commit
        for i, a in enumerate(alone):
            assert int(final.overflow_count[i]) == int(a.overflow_count)
            assert int(final.beyond_tip_count[i]) == int(a.beyond_tip_count)
    assert int(final.overflow_count.sum()) > 0 and int(final.beyond_tip_count.sum()) > 0


@pytest.mark.slow
def test_rods_branching_gradient_equals_the_full_path(curves):
    """Reverse mode through the lax.cond of update_rods equals reverse mode through the full path
    alone (table and fields), to rounding."""
    fields = _rod_histories(200)

    def loss(c, f, branching):
        rods = _rods(c, f, 8)

        def body(rods, h):
            rods = hystjax.hysteresis.update_rods(c, rods, h, branching=branching)
            return rods, rods.b
        _, b = jax.lax.scan(body, rods, f[1:])
        return jnp.sum(b**2) / B_TIP**2

    grad = jax.jit(jax.grad(loss, argnums=(0, 1)), static_argnums=2)
    g_short, g_full = grad(curves, fields, True), grad(curves, fields, False)
    assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree_util.tree_leaves(g_short))
    assert_tree_allclose(g_short, g_full, rtol=1e-9, atol_of_max=1e-12)


def _loss_setup(n=3000):
    t = np.linspace(0, 60, n)
    h = 0.42 * np.sin(t) + 0.08 * np.sin(2.9 * t + 0.3)
    target = 7000.0 * np.tanh(3.0 * h)
    return jnp.asarray(h), jnp.asarray(target)


def _loss(curves, h, target):
    b = trace(curves, h, initial_increment=1.0).b
    return jnp.mean((b - target) ** 2) / B_TIP**2


def test_grad_matches_finite_differences(curves):
    h, target = _loss_setup()
    grad_curves, grad_h = jax.jit(jax.grad(_loss, argnums=(0, 1)))(curves, h, target)
    loss = jax.jit(_loss)

    def fd(f, eps):
        return (f(eps) - f(-eps)) / (2 * eps)

    # a coefficient (curve 4, X^2), the tip field and flux density
    for (k, j), eps in [((3, 2), 1e-3), ((0, 1), 1e-2), ((6, 5), 1e-3)]:
        def f(e, k=k, j=j):
            c = hystjax.ReferenceCurves(curves.coefficients.at[k, j].add(e), curves.h_tip, curves.b_tip)
            return loss(c, h, target)
        assert float(grad_curves.coefficients[k, j]) == pytest.approx(float(fd(f, eps)), rel=1e-5, abs=1e-12)
    f_h = lambda e: loss(hystjax.ReferenceCurves(curves.coefficients, curves.h_tip + e, curves.b_tip), h, target)  # noqa: E731
    assert float(grad_curves.h_tip) == pytest.approx(float(fd(f_h, 1e-7)), rel=1e-4)
    # the tip flux density, moved together with curve 1's beginning a0 = -B_tip (the table's
    # constraint). Moved alone, curve 1 would begin above or below -B_tip and eq. 70 switches
    # branch exactly there (the text after eq. 71), so only one-sided derivatives exist.
    def f_b(e):
        c = hystjax.ReferenceCurves(curves.coefficients.at[0, 0].add(-e), curves.h_tip, curves.b_tip + e)
        return loss(c, h, target)

    tied = float(grad_curves.b_tip - grad_curves.coefficients[0, 0])
    assert tied == pytest.approx(float(fd(f_b, 1e-3)), rel=1e-5)
    assert tied != 0.0
    # a field sample inside a monotonic stretch, and one that is a reversal point
    increments = np.diff(np.asarray(h))
    turning = np.nonzero(increments[1:] * increments[:-1] <= 0)[0] + 1
    for i in (1234, int(turning[3])):
        f = lambda e, i=i: loss(curves, h.at[i].add(e), target)  # noqa: E731
        assert float(grad_h[i]) == pytest.approx(float(fd(f, 1e-7)), rel=1e-4, abs=1e-12)
        assert float(grad_h[i]) != 0.0


@pytest.mark.slow
def test_forward_mode_equals_reverse_mode(curves):
    h, target = _loss_setup(1500)
    direction = jax.tree_util.tree_map(lambda x: jnp.ones_like(x) * 1e-3, curves)
    _, jvp = jax.jit(lambda c, d: jax.jvp(lambda c: _loss(c, h, target), (c,), (d,)))(curves, direction)
    grad = jax.jit(jax.grad(_loss))(curves, h, target)
    dot = sum(jnp.sum(a * b) for a, b in zip(jax.tree_util.tree_leaves(grad), jax.tree_util.tree_leaves(direction)))
    assert float(jvp) == pytest.approx(float(dot), rel=1e-9)


@pytest.mark.slow
def test_vmap_of_grad_equals_grad_of_each(curves):
    h, target = _loss_setup(500)
    scales = jnp.array([0.8, 1.0, 1.2])
    grad_h = jax.jit(jax.grad(_loss, argnums=1))
    grads = jax.jit(jax.vmap(lambda s: grad_h(curves, h * s, target)))(scales)
    for i, s in enumerate(scales):
        np.testing.assert_allclose(grads[i], grad_h(curves, h * s, target), rtol=1e-10, atol=1e-18)


def test_gradients_stay_finite_through_resets_and_overflows(curves):
    """The policies use double-where guards: histories that go beyond the tips and overflow a
    small stack still give finite gradients."""
    rng = np.random.default_rng(8)
    h = jnp.asarray(0.8 * np.tanh(np.cumsum(rng.normal(0, 0.08, 600))))

    def loss(c, h):
        out = trace(c, h, capacity=4)
        return jnp.sum(out.b**2) / B_TIP**2, (out.overflow_count, out.beyond_tip_count)

    (_, (overflows, beyond)), (g_c, g_h) = jax.jit(jax.value_and_grad(loss, argnums=(0, 1), has_aux=True))(curves, h)
    assert int(overflows) > 0 and int(beyond) > 0
    for leaf in jax.tree_util.tree_leaves((g_c, g_h)):
        assert np.all(np.isfinite(np.asarray(leaf)))


def test_stretched_table_eq_6_traces_the_scaled_loop(curves):
    """Section 4.3.1.2, eqs (4)-(6): stretching the table by a flux factor F and a field factor
    1/C (A_jS = F C^(j-1) A_j, tip at (H_tip / C, F B_tip)) stretches every traced curve the same
    way, for any history: B_S(H) = F B(C H). Checked with the report's F = 1.15,
    C = 0.405 / 0.5924 = 0.68366, vmapped over the two tables at once."""
    flux, c = 1.15, 0.405 / 0.5924
    assert c == pytest.approx(0.68366, abs=5e-6)
    powers = jnp.arange(curves.coefficients.shape[1])
    stretched = hystjax.ReferenceCurves(flux * c**powers * curves.coefficients, curves.h_tip / c,
                                        flux * curves.b_tip)
    rng = np.random.default_rng(9)
    h = 0.95 * np.sin(np.linspace(0, 12, 800)) + 0.05 * rng.normal(size=800)  # beyond the tips too
    both = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), curves, stretched)
    fields = jnp.stack([jnp.asarray(c * h), jnp.asarray(h)])
    out = jax.jit(jax.vmap(lambda cc, hh: trace(cc, hh)))(both, fields)
    np.testing.assert_allclose(out.b[1], flux * out.b[0], atol=1e-9 * B_TIP)
    np.testing.assert_array_equal(out.depth[1], out.depth[0])
    assert int(out.final.beyond_tip_count[0]) > 0


def test_zero_initial_increment_is_descending(curves):
    """Eqs. 31-32 overlap at 0: a zero artificial increment starts the rod on the descending
    branch, and its stored previous increment is negative, so a first step down is no reversal
    (depth stays 2) while a first step up is one (a new curve is pushed)."""
    h0 = 0.1
    state = hystjax.init_rod(curves, h0, 0.0)
    assert int(state.direction) == -1 and float(state.dh_prev) < 0.0
    b_down = -float(np.polynomial.polynomial.polyval(H_TIP - h0, np.asarray(curves.coefficients)[0]))
    assert float(state.b) == pytest.approx(b_down, abs=1e-9 * B_TIP)  # B_down(H) = -B_1(H_tip - H)
    down = hystjax.update_rod(curves, state, h0 - 0.01)
    up = hystjax.update_rod(curves, state, h0 + 0.01)
    assert int(down.depth) == 2 and int(down.direction) == -1
    assert int(up.depth) == 3 and int(up.direction) == 1


@pytest.mark.slow
def test_a_repeated_trace_runs_the_program_compiled_the_first_time(curves):
    """``trace`` is jitted: another history of the same length (and the same model kind) adds
    no program, and the result equals the trace of the bare function, which compiles its scan
    anew at every call, to rounding (the bare one computes the initial state an operation at a
    time; compiled, XLA fuses it: 5.5e-14 relative was measured on b[0])."""
    fields = 0.4 * np.sin(np.linspace(0.0, 12.0, 137))  # a length no other test traces
    before = trace._cache_size()
    first = trace(curves, fields)
    assert trace._cache_size() == before + 1
    second = trace(curves, 0.9 * fields)
    assert trace._cache_size() == before + 1
    bare = trace.__wrapped__(curves, jnp.asarray(0.9 * fields))
    np.testing.assert_allclose(np.asarray(second.b), np.asarray(bare.b), rtol=1e-12, atol=0.0)
    assert not np.array_equal(np.asarray(first.b), np.asarray(second.b))
