"""The Flatley-Henretty rod model (NASA CP-3299, 1995) on the rod-model interface.

Expected values come from the model's published formulas, evaluated here in numpy: the
arctangent limiting loop through (+-Hc, 0) and (0, +-Br) that saturates at Bs, its area 4 Bs Hc
over all H, and the rate form dB/dH = ((H - H_L) / 2 Hc)^2 dB_lim/dH (integrated here by RK4
with fine sub-steps, against the model's closed-form solution), whose slope vanishes just after
a reversal from the opposite limiting branch.
"""

from __future__ import annotations

import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import energy_balance

from hystjax import rodmodel, tracing
from hystjax.flatley_henretty import FlatleyHenretty

# Gerhardt and Palo's apparent HyMu-80 rod (SSC10, 2010): Bs 0.025 T, Br 0.004 T, Hc 12 A/m
BS_G, BR_G, HC_OE = 250.0, 40.0, 12.0 * 4e-3 * np.pi


def model(**changes):
    values = {"b_s": BS_G, "b_r": BR_G, "h_c": HC_OE, **changes}
    return FlatleyHenretty.create(values["b_s"], values["b_r"], values["h_c"])


def published_branch(h, direction, b_s=BS_G, b_r=BR_G, h_c=HC_OE):
    """The limiting loop as Flatley and Henretty write it (numpy, independent of the model)."""
    k = np.tan(np.pi * b_r / (2 * b_s)) / h_c
    return 2 * b_s / np.pi * np.arctan(k * (np.asarray(h) - direction * h_c))


TRACE = tracing.trace  # jitted


def test_limiting_loop_is_the_published_arctangent():
    m = model()
    h_far = 60.0  # Oe; the branches are 2e-4 Bs apart there
    down = np.linspace(h_far, -h_far, 6001)
    up = np.linspace(-h_far, h_far, 6001)[1:]
    path = np.concatenate([down, up])
    b = np.asarray(TRACE(m, jnp.asarray(path), initial_increment=-1.0).b)
    b_down, b_up = b[:6001], b[6001:]
    # started on the descending branch, the model stays on it: its slope is the branch's slope
    np.testing.assert_allclose(b_down, published_branch(down, -1), atol=1e-12 * BS_G)
    # after the reversal at -h_far it joins the ascending branch within the branches' gap there
    np.testing.assert_allclose(b_up, published_branch(up, 1), atol=5e-4 * BS_G)
    # the published fixed points: (0, +Br) and (-Hc, 0) descending, (0, -Br) and (+Hc, 0) ascending
    assert np.interp(0.0, down[::-1], b_down[::-1]) == pytest.approx(BR_G, abs=1e-3)
    assert np.interp(-HC_OE, down[::-1], b_down[::-1]) == pytest.approx(0.0, abs=1e-2)
    assert np.interp(0.0, up, b_up) == pytest.approx(-BR_G, abs=0.1)
    assert np.interp(HC_OE, up, b_up) == pytest.approx(0.0, abs=0.2)
    assert np.max(np.abs(b)) < BS_G
    # the loop's area -(closed integral of B dH), the energy per cycle and volume (G Oe), against
    # the closed form 4 Bs Hc less the tails beyond +-h_far, integrated from the published branches
    area = -float(np.trapezoid(b, path))
    tail_h = np.linspace(h_far, 1e5, 2_000_001)
    tail = float(np.trapezoid(published_branch(tail_h, -1) - published_branch(tail_h, 1), tail_h))
    assert area == pytest.approx(4 * BS_G * HC_OE - 2 * tail, rel=2e-3)


def test_slope_vanishes_after_a_reversal_from_the_other_branch():
    """On the descending branch at H = 0 (B = Br), a small rise dH moves B by about
    (1/3) (dH / 2 Hc)^2 dH dB_lim/dH: the rate form's (H - H_L)^2 factor starts from zero."""
    m = model()
    state = m.init(0.5, -1.0)
    state = m.update(state, 0.0)
    assert float(state.b) == pytest.approx(BR_G, rel=1e-12)
    k = np.tan(np.pi * BR_G / (2 * BS_G)) / HC_OE
    slope_lim = 2 * BS_G * k / np.pi * np.cos(np.pi * BR_G / (2 * BS_G)) ** 2
    dh = 1e-2 * HC_OE
    rise = float(m.update(state, dh).b) - float(state.b)
    expected = slope_lim * dh**3 / (3 * (2 * HC_OE) ** 2)
    assert rise == pytest.approx(expected, rel=0.02)
    assert rise < 1e-3 * slope_lim * dh  # flat compared with the limiting branch


def _history(n=4000, seed=3):
    """A decaying oscillation with noise: nested minor loops within +-1.5 Oe."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 40 * np.pi, n)
    return jnp.asarray(1.5 * np.exp(-t / 80) * np.sin(t) + 0.05 * rng.standard_normal(n))


def published_rate_form(h_path, b0, direction0, substeps=200):
    """B along a field history by RK4 integration of the published rate form, ``substeps``
    per sample, with s = the sign of each sample's change (numpy; independent of the model)."""
    k = math.tan(math.pi * BR_G / (2 * BS_G)) / HC_OE

    def slope(h, b, s):
        u = math.pi * b / (2 * BS_G)
        h_other = math.tan(u) / k - s * HC_OE
        return ((h - h_other) / (2 * HC_OE)) ** 2 * (2 * k * BS_G / math.pi) * math.cos(u) ** 2

    b, s, out = b0, direction0, [b0]
    for h0, h1 in itertools.pairwise(h_path.tolist()):
        s = math.copysign(1.0, h1 - h0) if h1 != h0 else s
        dh = (h1 - h0) / substeps
        for i in range(substeps):
            x = h0 + i * dh
            k1 = slope(x, b, s)
            k2 = slope(x + dh / 2, b + dh / 2 * k1, s)
            k3 = slope(x + dh / 2, b + dh / 2 * k2, s)
            k4 = slope(x + dh, b + dh * k3, s)
            b = b + dh / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(b)
    return np.array(out)


def test_each_step_is_the_exact_solution_of_the_published_rate_form():
    h = np.asarray(_history(400))
    traced = np.asarray(TRACE(model(), jnp.asarray(h), initial_increment=-1.0).b)
    reference = published_rate_form(h, float(published_branch(h[0], -1)), -1.0)
    err = np.max(np.abs(traced - reference))
    print(f"\nmax |B - RK4 of the rate form, 200 sub-steps per sample| = {err:.3e} G")
    assert err < 1e-8 * BS_G


def test_a_step_split_in_two_gives_the_same_flux_density():
    """Exact along a monotonic path: H0 -> H1 -> H2 equals H0 -> H2, on both sides of a
    reversal, for any split point (a sub-stepped integrator would differ by its error)."""
    m = model()
    state = m.update(m.init(0.3, 1.0), -0.2)  # descending, inside the loop after a reversal
    for h1 in (-0.25, -0.4, -0.9):
        two = m.update(m.update(state, h1), -1.0)
        one = m.update(state, -1.0)
        assert float(two.b) == pytest.approx(float(one.b), rel=1e-13)
        assert float(two.w) == pytest.approx(float(one.w), rel=1e-13)


def test_stretch_scales_flux_and_field():
    """B'(H) = f B(H / s) for the model stretched by f in B and s in H (section 4.3.1)."""
    h = _history(800)
    f, s = 1.3, 0.7
    base = np.asarray(TRACE(model(), h / s).b)
    stretched = np.asarray(TRACE(rodmodel.stretch(model(), f, s), h).b)
    np.testing.assert_allclose(stretched, f * base, rtol=1e-12, atol=1e-9)


def test_gradients_match_finite_differences():
    h = _history(300)

    def loss(p):
        m = FlatleyHenretty(p[0], p[1], p[2])
        return jnp.mean(tracing.trace(m, h).b ** 2)

    p0 = jnp.array([BS_G, BR_G, HC_OE])
    grad = np.asarray(jax.grad(loss)(p0))
    fwd = np.asarray(jax.jacfwd(loss)(p0))
    np.testing.assert_allclose(grad, fwd, rtol=1e-10)
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-6 * float(p0[i])
        fd = (float(loss(p0 + e)) - float(loss(p0 - e))) / (2 * e[i])
        assert grad[i] == pytest.approx(fd, rel=1e-6)


def test_vmap_over_models_equals_one_at_a_time():
    h = _history(500)
    models = [model(), model(b_s=300.0, h_c=0.1), model(b_r=20.0)]
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *models)
    batched = np.asarray(jax.vmap(lambda m: tracing.trace(m, h).b)(stacked))
    for i, m in enumerate(models):
        np.testing.assert_allclose(batched[i], np.asarray(TRACE(m, h).b), rtol=1e-13, atol=1e-10)


@pytest.mark.parametrize(("field", "value", "message"), [
    ("b_r", 300.0, "b_r 300 G must be below b_s 250 G"),
    ("h_c", -1.0, "h_c -1.0 must be a positive number"),
    ("b_s", "x", "b_s 'x' is not a number"),
])
def test_create_refuses_bad_values_in_one_line(field, value, message):
    with pytest.raises(ValueError, match=message):
        model(**{field: value})


def test_simulator_runs_a_flatley_henretty_rod_and_its_work_equals_the_jacobi_change(nwl):
    """The nwl satellite with Flatley-Henretty rods of the GE table's scale (Bs 10 kG, Br
    1922 G, Hc 0.059 Oe): the libration loses energy and, in a circular orbit, the change of
    the gravity-gradient Jacobi integral equals the magnetic work (the simulator's energy
    balance, independent of the rod model)."""
    fh = FlatleyHenretty.create(10_000.0, 1922.0, 0.059)
    work, delta_j = energy_balance(nwl, fh)
    print(f"\nFlatley-Henretty rods, 3 orbits: work {work:.4e} J, dJ {delta_j:.4e} J")
    assert work < 0
    assert delta_j == pytest.approx(work, rel=1e-3)
