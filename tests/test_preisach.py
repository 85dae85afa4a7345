"""The Preisach rod model (hystjax.preisach) on the rod-model interface.

Expected values come from outside the model: an independent NumPy Preisach implementation
(:class:`fitting.surrogate.PreisachModel`: its own Everett quadrature, turning-point list and
Brent's-method solve of the demagnetisation), and the properties Mayergoyz (1991, chapter 1)
proves of every Preisach model: return-point memory, the wiping-out of a smaller loop by a
larger one, and congruent minor loops between the same two fields.
"""

from __future__ import annotations

import dataclasses
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import energy_balance, preisach_at_scale

from fitting.surrogate import PreisachModel
from hystjax import modelfile, rodmodel, tracing
from hystjax.preisach import Preisach, everett_table

SURROGATE = PreisachModel()
H_T = 0.285  # Oe, the surrogate's 8 kG loop tip in the internal field
D_M = 1.5e-5  # Oe/G, the report's rod (eq. 1)


def surrogate_everett(alpha, beta):
    """The surrogate's Everett function of J = B - H: its hysterons' plus the reversible part,
    Q(alpha) - Q(beta) with 2 Q = B_rev - H."""
    def q(h):
        return 0.5 * (SURROGATE.reversible(h) - h)
    return SURROGATE.everett(alpha, beta) + q(alpha) - q(beta)


def model(nodes=81, d_m=0.0):
    return Preisach.create(everett_table(surrogate_everett, H_T, nodes), H_T, d_m=d_m)


TRACE = tracing.trace  # jitted, capacity static


def _history(seed, reversals=10, per_leg=25):
    """-tip, then reversals at random fields within 0.9 of the tip, linear legs."""
    rng = np.random.default_rng(seed)
    pts = np.concatenate([[-H_T], rng.uniform(-0.9, 0.9, reversals) * H_T])
    return np.concatenate([np.linspace(a, b, per_leg, endpoint=False)
                           for a, b in itertools.pairwise(pts)])


@pytest.mark.parametrize("d_m", [0.0, D_M])
def test_traces_an_independent_preisach_implementation_to_second_order_in_the_grid(d_m):
    """Random histories through the surrogate's rod (with and without the demagnetising
    feedback, solved by Brent's method there): the table's bilinear error falls as the square
    of the grid spacing (measured: 55, 15, 3.1 G at 41, 81, 161 nodes, of B_tip 8027 G)."""
    paths = [_history(seed) * (1 + 0.4 * (d_m > 0)) for seed in (1, 2)]
    ref = [SURROGATE.rod_trace(p, d_m=d_m, h_m=H_T, ascending=True)[0] for p in paths]
    errors = []
    for nodes in (41, 81, 161):
        m = model(nodes, d_m)
        errors.append(max(float(np.max(np.abs(np.asarray(
            TRACE(m, jnp.asarray(p), initial_increment=1.0).b) - r))) for p, r in zip(paths, ref)))
    assert errors[1] < 25.0  # G: 0.3 % of B_tip at 81 nodes
    assert errors[2] < errors[1] / 3 and errors[1] < errors[0] / 3


def test_tip_and_major_loop_are_the_surrogates_closed_forms():
    m = model(161, D_M)
    h_tip, b_tip = (float(v) for v in m.tip())
    b_ref = float(SURROGATE.tip(H_T))
    assert b_tip == pytest.approx(b_ref, rel=1e-12)
    assert h_tip == pytest.approx(H_T + D_M * b_ref, rel=1e-12)  # eq. 1 at the tip
    h_i = np.linspace(-H_T, H_T, 41)
    b_asc = SURROGATE.major_ascending(h_i, H_T)
    b = np.asarray(m.major_loop(jnp.asarray(h_i + D_M * b_asc)))
    np.testing.assert_allclose(b, b_asc, atol=5.0)  # G, the 161-node grid's error


def test_return_point_memory_and_wiping_out():
    """Up to h1, a minor loop down to h2 and back, then on up: at h1 B returns to its value
    there, and beyond h1 the branch is the one it would have followed without the loop."""
    m = model(41, D_M)
    h1, h2, h3 = 0.05, -0.08, 0.2
    plain = np.concatenate([np.linspace(-0.3, h1, 40), np.linspace(h1, h3, 30)[1:]])
    looped = np.concatenate([np.linspace(-0.3, h1, 40), np.linspace(h1, h2, 20)[1:],
                             np.linspace(h2, h1, 20)[1:], np.linspace(h1, h3, 30)[1:]])
    b_plain = np.asarray(TRACE(m, jnp.asarray(plain), initial_increment=1.0).b)
    r = TRACE(m, jnp.asarray(looped), initial_increment=1.0)
    b_looped = np.asarray(r.b)
    assert b_looped[39 + 38] == pytest.approx(b_plain[39], abs=1e-9)
    np.testing.assert_allclose(b_looped[39 + 38:], b_plain[39:], atol=1e-9)
    assert int(r.overflow_count) == 0


def test_minor_loops_between_the_same_fields_are_congruent():
    """Minor loops between h_lo and h_hi reached from two different histories have the same
    shape: B minus its value at the loop's start is the same function of H (the Preisach
    congruency property), while the loops themselves sit at different B."""
    m = model(41)
    h_lo, h_hi = -0.02, 0.04
    loop = np.concatenate([np.linspace(h_lo, h_hi, 15), np.linspace(h_hi, h_lo, 15)[1:]])
    shapes, levels = [], []
    for lead in ([-0.3, 0.2, h_lo], [-0.3, 0.1, -0.15, 0.12, h_lo]):
        legs = [np.linspace(a, b, 20, endpoint=False) for a, b in itertools.pairwise(lead)]
        path = np.concatenate(legs + [loop])
        b = np.asarray(TRACE(m, jnp.asarray(path), initial_increment=1.0).b)[-loop.size:]
        shapes.append(b - b[0])
        levels.append(b[0])
    np.testing.assert_allclose(shapes[0], shapes[1], atol=1e-8)
    assert abs(levels[0] - levels[1]) > 100.0  # G: two different loops


def test_overflow_forgets_the_innermost_loop_and_keeps_b_continuous():
    """A decaying oscillation nests every reversal inside the last; with 6 entries the stack
    overflows, the count says how often, and B never jumps."""
    m = model(41)
    amps = 0.25 * 0.8 ** np.arange(14)
    pts = np.concatenate([[-H_T], (amps * (-1.0) ** np.arange(14))])
    path = np.concatenate([np.linspace(a, b, 30, endpoint=False) for a, b in itertools.pairwise(pts)])
    full = TRACE(m, jnp.asarray(path), initial_increment=1.0, capacity=64)
    small = TRACE(m, jnp.asarray(path), initial_increment=1.0, capacity=6)
    assert int(full.overflow_count) == 0 and int(small.overflow_count) > 0
    steps_full = np.max(np.abs(np.diff(np.asarray(full.b))))
    assert np.max(np.abs(np.diff(np.asarray(small.b)))) < 1.01 * steps_full


def test_beyond_the_tip_saturates_and_is_counted():
    m = model(41, D_M)
    h_te, b_tip = (float(v) for v in m.tip())
    r = TRACE(m, jnp.asarray([0.0, 0.5 * h_te, 2.0 * h_te, 3.0 * h_te, 2.0 * h_te, 0.0]),
              initial_increment=1.0)
    b = np.asarray(r.b)
    j_tip = b_tip - H_T
    # beyond the tip J stays at J_tip and H_i = (H_e - D_M J) / (1 + D_M)
    assert b[2] == pytest.approx((2 * h_te - D_M * j_tip) / (1 + D_M) + j_tip, rel=1e-12)
    assert int(r.beyond_tip_count) == 2
    # back inside: the descending major branch, the mirror image of the ascending one
    assert b[5] == pytest.approx(-float(m.major_loop(jnp.asarray(0.0))), rel=1e-9)


def test_gradients_match_finite_differences():
    h = jnp.asarray(_history(3, reversals=6, per_leg=15) * 1.3)
    m0 = model(21, D_M)

    def loss(table, h_t, d_m):
        m = Preisach(table, h_t, d_m)
        return jnp.mean(tracing.trace(m, h, initial_increment=1.0).b ** 2)

    args = (m0.everett, m0.h_t, m0.d_m)
    grads = jax.jit(jax.grad(loss, argnums=(0, 1, 2)))(*args)
    loss = jax.jit(loss)
    rng = np.random.default_rng(0)
    direction = rng.normal(size=m0.everett.shape)
    direction = direction - direction.T  # an antisymmetric perturbation
    for name, i, tangent, eps in (("everett", 0, direction, 1e-3), ("h_t", 1, 1.0, 1e-7),
                                  ("d_m", 2, 1.0, 1e-10)):
        def moved(e, i=i, tangent=tangent):
            a = list(args)
            a[i] = a[i] + e * jnp.asarray(tangent)
            return float(loss(*a))
        fd = (moved(eps) - moved(-eps)) / (2 * eps)
        assert float(jnp.sum(grads[i] * tangent)) == pytest.approx(fd, rel=1e-5), name


@pytest.mark.slow
def test_batched_rods_agree_with_and_without_the_common_case():
    """Rods stacked along an axis, stepped through the branch cache and the common case (one
    ``lax.cond``) and through the full step alone, give the same B as one rod at a time."""
    m = model(21, D_M)
    paths = jnp.stack([jnp.asarray(_history(5)), -jnp.asarray(_history(6))])
    rods = jax.vmap(lambda h: m.init(h, 1.0, capacity=16))(paths[:, 0])

    def run(branching):
        def step(r, h):
            cache = rodmodel.step_cache(m, r, branching=branching)
            peeked = rodmodel.peek_rods(m, r, h, cache, branching=branching)
            r = rodmodel.update_rods(m, r, h, cache, branching=branching)
            return r, (peeked, r.b)
        return jax.jit(lambda r: jax.lax.scan(step, r, paths.T[1:])[1])(rods)

    single = np.stack([np.asarray(TRACE(m, p, initial_increment=1.0, capacity=16).b[1:])
                       for p in paths], axis=1)
    for branching in (True, False):
        peeked, b = run(branching)
        np.testing.assert_allclose(b, single, atol=1e-9)
        np.testing.assert_allclose(peeked, b, atol=1e-9)


@pytest.mark.slow
def test_batched_histories_that_turn_on_grid_nodes_trace_as_alone():
    """Histories that reverse exactly at grid nodes (and in between), traced in one vmapped
    program and one at a time, agree to rounding, values and forward-mode tangents (a node
    within rounding of a branch's beginning counts as behind it, so no step is solved in a
    cell of zero length, whose root would depend on how the compiler rounds)."""
    m = model(41)
    dx = 2 * H_T / 40
    turns = [(-H_T + 12 * dx, 0.1), (-H_T + 20 * dx, -0.05), (-0.1234, 0.2), (-H_T + 7 * dx, 0.0)]
    paths = jnp.asarray(np.stack([np.concatenate([np.linspace(H_T, a, 40, endpoint=False),
                                                  np.linspace(a, b, 40)]) for a, b in turns]))
    run = jax.jit(jax.vmap(lambda t, h: tracing.trace(dataclasses.replace(m, everett=t), h,
                                                      initial_increment=-1.0).b,
                           in_axes=(None, 0)))
    rng = np.random.default_rng(2)
    tangent = rng.normal(size=m.everett.shape)
    tangent = jnp.asarray(tangent - tangent.T)
    batched, d_batched = jax.jvp(lambda t: run(t, paths), (m.everett,), (tangent,))
    one = jax.jit(lambda h: jax.jvp(lambda t: tracing.trace(
        dataclasses.replace(m, everett=t), h, initial_increment=-1.0).b, (m.everett,), (tangent,)))
    for i in range(len(turns)):
        alone, d_alone = one(paths[i])
        np.testing.assert_allclose(batched[i], alone, atol=1e-9)
        np.testing.assert_allclose(d_batched[i], d_alone, atol=1e-9)


def test_jit_vmap_over_models():
    models = [model(21), model(21).stretch(flux=1.1, field=0.9)]
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *models)
    h = jnp.asarray(_history(4))
    b = jax.jit(jax.vmap(lambda m: tracing.trace(m, h, initial_increment=1.0).b))(stacked)
    for i, m in enumerate(models):
        np.testing.assert_allclose(b[i], TRACE(m, h, initial_increment=1.0).b, rtol=1e-12)


def test_stretch_scales_the_loop():
    m = model(41)
    s = m.stretch(flux=1.2, field=0.8)
    h = jnp.linspace(-0.2, 0.2, 9)
    # B = H + J: J scales with flux, the vacuum term H with the field
    np.testing.assert_allclose(np.asarray(s.major_loop(0.8 * h)) - 0.8 * np.asarray(h),
                               1.2 * (np.asarray(m.major_loop(h)) - np.asarray(h)), rtol=1e-12)


def test_model_file_round_trip_and_bad_tables(tmp_path):
    m = model(11, D_M)
    path = tmp_path / "rod.json"
    modelfile.save_model_file(path, m, provenance="test", h_unit="A/m", b_unit="T")
    back = modelfile.read_model_file(path).model
    assert rodmodel.name_of(back) == "preisach"
    np.testing.assert_allclose(back.everett, m.everett, rtol=1e-12)
    assert float(back.h_t) == pytest.approx(H_T, rel=1e-12)
    assert float(back.d_m) == pytest.approx(D_M, rel=1e-12)
    doc = modelfile.model_to_document(m, provenance="test")
    for table, message in ((np.ones((3, 3)), "must be antisymmetric"),
                           (np.zeros((3, 4)), "square table"),
                           ([[0, "x"], [1, 0]], "parameters.everett")):
        bad = dict(doc, parameters=dict(doc["parameters"], everett=np.asarray(table).tolist()
                                        if not isinstance(table, list) else table))
        with pytest.raises(modelfile.ModelFileError, match=message):
            modelfile.model_from_document(bad, source="rod.json")


def test_create_refuses_bad_values_in_one_line():
    table = everett_table(surrogate_everett, H_T, 5)
    with pytest.raises(ValueError, match="h_t -1.0 must be a positive number"):
        Preisach.create(table, -1.0)
    with pytest.raises(ValueError, match=r"d_m 1.5 must be in \[0, 1\)"):
        Preisach.create(table, H_T, d_m=1.5)
    with pytest.raises(ValueError, match="must be positive"):
        Preisach.create(-table, H_T)


def test_simulator_runs_preisach_rods_and_its_work_equals_the_jacobi_change(nwl):
    """The nwl satellite with rods of the surrogate's Preisach table (the rod's loop, its tip at
    the nwl table's field): energy leaves the libration and the change of the Jacobi integral
    equals the magnetic work."""
    table = nwl.params.spacecraft.rod_model
    m = preisach_at_scale(float(table.h_tip), float(table.b_tip), nodes=41)
    work, delta_j = energy_balance(nwl, m)
    print(f"\nPreisach rods, 3 orbits: work {work:.4e} J, dJ {delta_j:.4e} J")
    assert work < 0
    assert delta_j == pytest.approx(work, rel=1e-3)
