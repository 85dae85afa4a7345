"""The Jiles-Atherton rod model on the rod-model interface.

Expected values come from the model's literature, not from the code: the anhysteretic initial
susceptibility Js / (3a - alpha Js) (Jiles and Atherton 1986) and the initial normal
susceptibility of the virgin state c Js / (3a) / (1 - alpha c Js / (3a)) (Jiles, Thoelke and
Devine 1992, who identify c from it), with the parameters of Jiles and Atherton's 1986 example
(Ms 1.6e6 A/m, a 1100 A/m, k 400 A/m, c 0.2, alpha 1.6e-3) converted to G and Oe.
"""

from __future__ import annotations

import dataclasses
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import energy_balance

from hystjax import tracing
from hystjax.jiles_atherton import JAState, JilesAtherton

OE_PER_A_M = 4e-3 * np.pi
JS_G = 1.6e6 * OE_PER_A_M  # mu0 Ms = 2.01 T
A_OE, K_OE, ALPHA, C = 1100 * OE_PER_A_M, 400 * OE_PER_A_M, 1.6e-3, 0.2
TIP_OE = 10_000 * OE_PER_A_M


def model(**changes):
    p = {"j_s": JS_G, "a": A_OE, "k": K_OE, "alpha": ALPHA, "c": C, "h_tip": TIP_OE, **changes}
    substeps = p.pop("substeps", 2)
    return JilesAtherton.create(p.pop("j_s"), p.pop("a"), p.pop("k"), p.pop("alpha"), p.pop("c"),
                                substeps=substeps, **p)


TRACE = tracing.trace  # jitted


def test_anhysteretic_initial_susceptibility_is_js_over_3a_minus_alpha_js():
    m = model()
    h = 1e-4 * A_OE
    chi = float(m._anhysteretic_at(jnp.asarray(h))) / h
    assert chi == pytest.approx(JS_G / (3 * A_OE - ALPHA * JS_G), rel=1e-6)


def test_virgin_initial_susceptibility_is_c_js_over_3a():
    m = model(substeps=64)
    zero = jnp.asarray(0, jnp.int32)
    virgin = JAState(b=jnp.asarray(0.0), j=jnp.asarray(0.0), h_prev=jnp.asarray(0.0),
                     direction=jnp.asarray(1.0), depth=zero, overflow_count=zero,
                     beyond_tip_count=zero, coarse_step_count=zero)
    h = 1e-5 * A_OE
    chi = float(m.update(virgin, h).j) / h
    x = C * JS_G / (3 * A_OE)
    assert chi == pytest.approx(x / (1 - ALPHA * x), rel=1e-4)


def _history(n=12_000, seed=5):
    """A decaying oscillation with noise: nested minor loops within the major loop; steps of
    up to about k / 4 at the default length, 5 k at 600 samples."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 30 * np.pi, n)
    return jnp.asarray(TIP_OE * (0.8 * np.exp(-t / 60) * np.sin(t) + 1e-3 * rng.standard_normal(n)))


def test_halving_the_sub_step_converges_and_the_default_is_resolved():
    """Field steps of up to k / 4: the default 2 sub-steps leave less than 1e-5 Js. Halving
    gains a factor of 4 or more (the delta_M switch, where the slope's derivative jumps, keeps
    RK4 from its 16; measured 8.4 and 4.3)."""
    h = _history()
    results = {n: TRACE(model(substeps=n), h) for n in (2, 4, 8, 64)}
    traces = {n: np.asarray(r.b) for n, r in results.items()}
    errors = [float(np.max(np.abs(traces[n] - traces[64]))) for n in (2, 4, 8)]
    print(f"\nmax |B - B(64 sub-steps)| for 2, 4, 8 sub-steps: {errors} G")
    for coarse, fine in itertools.pairwise(errors):
        assert coarse / fine > 3.5
    assert errors[0] < 1e-5 * JS_G  # measured 0.058 G of 20 kG
    assert int(results[2].final.coarse_step_count) == 0


def test_coarse_steps_are_counted_and_reported():
    h = _history(600)
    result = TRACE(model(substeps=2), h)
    assert int(result.final.coarse_step_count) > 0
    assert any("Raise the model's substeps" in m for m in tracing.health_messages(result.final))
    assert int(TRACE(model(substeps=64), h).final.coarse_step_count) == 0


def test_flux_density_never_moves_against_the_field():
    """The delta_M fix: after each reversal the 1986 equations would give dB/dH < 0."""
    h = np.asarray(_history())
    b = np.asarray(TRACE(model(), jnp.asarray(h)).b)
    assert np.all(np.diff(b) * np.sign(np.diff(h)) >= 0)


def test_a_demagnetised_rod_is_the_material_at_its_internal_field():
    """A rod of demagnetising factor D in an applied field H is the material (D = 0) driven by
    the internal field H_i = H - D J: trace the rod, form H_i from its J, and trace the material
    along H_i."""
    d = 0.02
    h = _history(800)
    rod = TRACE(model(d_m=d, substeps=16), h)
    b_rod = np.asarray(rod.b)
    # B = H_i + J and H_i = H - D J give J = (B - H) / (1 - D)
    j_path = (b_rod - np.asarray(h)) / (1 - d)
    h_internal = np.asarray(h) - d * j_path
    material = TRACE(model(substeps=16), jnp.asarray(h_internal))
    # the two start on their own major loops (tips h_tip applied vs internal), so compare after
    # the history has moved well inside both
    np.testing.assert_allclose(np.asarray(material.b)[200:], b_rod[200:], atol=2e-3 * JS_G)


def test_gradients_match_finite_differences():
    h = _history(200)
    names = ("j_s", "a", "k", "alpha", "c")

    def loss(p):
        m = dataclasses.replace(model(), **dict(zip(names, p)))
        return jnp.mean(tracing.trace(m, h).b ** 2)

    p0 = jnp.array([JS_G, A_OE, K_OE, ALPHA, C])
    grad = np.asarray(jax.grad(loss)(p0))
    for i in range(len(names)):
        e = np.zeros(len(names))
        e[i] = 1e-6 * float(p0[i])
        fd = (float(loss(p0 + e)) - float(loss(p0 - e))) / (2 * e[i])
        assert grad[i] == pytest.approx(fd, rel=1e-5), names[i]


@pytest.mark.parametrize(("field", "value", "message"), [
    ("c", 1.0, "c 1.0 must lie in"),
    ("k", 0.0, "k 0.0 must be positive"),
    ("alpha", -1e-3, "alpha -0.001 must be at least 0"),
])
def test_create_refuses_bad_values_in_one_line(field, value, message):
    with pytest.raises(ValueError, match=message):
        model(**{field: value})


def test_simulator_runs_jiles_atherton_rods_and_its_work_equals_the_jacobi_change(nwl):
    """The nwl satellite with Jiles-Atherton rods at the GE table's scale (Js 10 kG, a 0.05 Oe,
    k 0.05 Oe, c 0.2, tip 0.6 Oe): energy leaves the libration and the change of the Jacobi
    integral equals the magnetic work."""
    ja = JilesAtherton.create(10_000.0, 0.05, 0.05, 0.0, 0.2, h_tip=0.6)
    work, delta_j = energy_balance(nwl, ja)
    print(f"\nJiles-Atherton rods, 3 orbits: work {work:.4e} J, dJ {delta_j:.4e} J")
    assert work < 0
    assert delta_j == pytest.approx(work, rel=1e-3)


def test_a_long_soft_rod_starts_on_its_anhysteretic_curve():
    """A HyMu-like material in a 95 x 1 mm rod (Js 25 kG, a 0.07 Oe, D 4.7e-4, so D Js / 3a is
    56): the anhysteretic J at the 0.6 Oe tip, J = Js L((H + (alpha - D) J) / a), against
    scipy's Brent root of the same equation, and its derivatives with respect to a and D
    against central differences of those roots. Below saturation such a rod's internal field
    is nearly zero, so J is near H / D = 1275 G. Newton's method from saturation cycles
    between +-Js here (it gave 24,575 G)."""
    from scipy.optimize import brentq

    js, a, k, alpha, d, h = 25_000.0, 0.0706, 0.00804, 3.3e-6, 4.7067e-4, 0.6

    def reference(a_, d_):
        def g(j):
            x = (h + (alpha - d_) * j) / a_
            return j - js * (1.0 / np.tanh(x) - 1.0 / x)
        return brentq(g, -js, js, xtol=1e-13, rtol=1e-15)

    def rod(a_, d_):
        return JilesAtherton(j_s=jnp.asarray(js), a=a_, k=jnp.asarray(k), alpha=jnp.asarray(alpha),
                             c=jnp.asarray(0.1), d_m=d_, h_tip=jnp.asarray(h))

    def jan(a_, d_):
        return rod(a_, d_)._anhysteretic_at(jnp.asarray(h))

    expected = reference(a, d)
    assert 1200.0 < expected < h / d
    assert float(jan(jnp.asarray(a), jnp.asarray(d))) == pytest.approx(expected, rel=1e-10)
    grad = jax.grad(jan, argnums=(0, 1))(jnp.asarray(a), jnp.asarray(d))
    for i, (step, base) in enumerate(((1e-6, a), (1e-9, d))):
        args_plus, args_minus = [a, d], [a, d]
        args_plus[i], args_minus[i] = base + step, base - step
        fd = (reference(*args_plus) - reference(*args_minus)) / (2 * step)
        assert float(grad[i]) == pytest.approx(fd, rel=1e-5)
    b_tip = float(rod(jnp.asarray(a), jnp.asarray(d)).tip()[1])
    assert 1200.0 < b_tip < h / d
