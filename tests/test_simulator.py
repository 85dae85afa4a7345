"""The attitude simulator (hystjax.simulator) against invariants and linear theory.

* torque-free rigid body: kinetic energy and inertial angular momentum conserved, RK4's order;
* gravity gradient only, circular orbit: the Jacobi integral conserved, small libration
  frequencies equal to linear theory;
* rods on: libration decays, and the change of the Jacobi integral equals the magnetic work
  accumulated in the state (the report's energy argument, section 3.2);
* section 3.2 at the rod level: a rod turned in a uniform field feels a mean drag torque equal to
  its moment constant x the loop area / 2 pi;
* convergence of both rod-update variants under step halving;
* gradients against finite differences, vmap against a loop; IGRF; health reporting.

All numbers SI unless stated (the rods: H in Oe, B in G). float64 comes from conftest.py.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from analytic_loop import make_curves
from helpers import circular_orbit, jacobi_of_state

import hystjax
from hystjax import attitude, design, presets, simulator
from hystjax import orbit as orbit_mod
from hystjax.run import health, per_orbit_max, raise_health
from hystjax.simulator import SimConfig, SimParams, Spacecraft

#: The integrator's tests run the nwl preset on the analytic test table (the figures quoted in
#: the comments were measured with it), not on whichever fitted table the package embeds.
_TEST_CURVES = make_curves()


def _nwl_build():
    return presets.build(presets.get("nwl"), rod_model=_TEST_CURVES)

SIM = jax.jit(simulator.simulate, static_argnums=(1, 3))
STEP = jax.jit(simulator.step, static_argnums=(1,))
DEG = math.pi / 180.0

# Regression (found while writing these tests, fixed in hystjax.hysteresis / simulator.step):
# under jax.jit, rod_update="stage" evaluated the first RK4 stage's flux density as -B_tip
# (-9200 G) instead of the committed B. At stage 1 the field equals the rod's h_prev, so
# update_rod's zero-increment reversal test (eq. 52, dh * dh_prev <= 0) sat on a knife edge:
# XLA computed h - h_prev as 0 in one fusion and -2e-18 in another, a push happened without the
# direction flip, and the pops reset the rod to the tip. The stage variant then pumped energy into
# the roll about the boom (Ix = 1.6 kg m^2 on the nwl preset) and did not converge. Eager runs
# and XLA_FLAGS=--xla_backend_optimization_level=0 were correct. The tests marked "stage" below
# (test_stage_step_jit_equals_eager is the minimal reproduction) failed before the fix.


# --------------------------------------------------------------------------------------------
# helpers


def bare_spacecraft(inertia, curves):
    """A vehicle with the given inertia and one (inactive unless magnetic=True) rod along Y."""
    return Spacecraft(
        inertia=jnp.asarray(inertia, dtype=float),
        residual_moment=jnp.zeros(3),
        rod_axes=jnp.array([[0.0, 1.0, 0.0]]),
        rod_moment_per_gauss=jnp.array([5.428e-4]),
        rod_model=curves,
    )


def nwl_circular():
    """The nwl preset (rods, inertia, release attitude) in a circular 700 km orbit, fixed node."""
    params, config, initial, _ = _nwl_build()
    return dataclasses.replace(params, orbit=circular_orbit()), config, initial


def jacobi_of_obs(obs, inertia, n):
    """The same integral from the saved outputs (roll, pitch, yaw relative to the orbital frame,
    inertial body rates in deg/s), for every save."""
    c_bo = np.asarray(attitude.rpy_dcm(*(jnp.deg2rad(jnp.asarray(obs[k])) for k in ("roll", "pitch", "yaw"))))
    inertia = np.asarray(inertia)
    omega = np.deg2rad(np.asarray(obs["omega"]))
    r_hat, n_hat = c_bo[:, :, 0], c_bo[:, :, 2]  # orbital R and Q in body axes
    w_rel = omega - n * n_hat
    quad = lambda u: np.einsum("ki,ij,kj->k", u, inertia, u)  # noqa: E731
    return 0.5 * quad(w_rel) + 1.5 * n**2 * quad(r_hat) - 0.5 * n**2 * quad(n_hat)


def spectral_peak(x, dt, n, band=(0.2, 3.0)):
    """Frequency (in units of n) of the largest peak of x within the band: Hann window, 16x zero
    padding, parabolic interpolation of the log magnitude."""
    x = np.asarray(x) - np.mean(x)
    size = 16 * len(x)
    mag = np.abs(np.fft.rfft(x * np.hanning(len(x)), size))
    freq = np.fft.rfftfreq(size, dt) * 2 * np.pi / n
    inside = np.flatnonzero((freq > band[0]) & (freq < band[1]))
    i = inside[np.argmax(mag[inside])]
    a, b, c = np.log(mag[i - 1 : i + 2])
    return freq[i] + 0.5 * (a - c) / (a - 2 * b + c) * (freq[1] - freq[0])


def fit_frequencies(x, t, n, guesses, rounds=3, span=0.01):
    """Least-squares refinement of sinusoid frequencies (units of n): x ~ a + b t + sum of
    cos/sin at each frequency; each frequency in turn is moved by golden-section search to the
    minimum residual (variable projection), starting from ``guesses``."""
    tau = np.asarray(t) * n
    x = np.asarray(x)
    w = list(guesses)

    def residual(ws):
        cols = [np.ones_like(tau), tau / tau[-1]]
        for wk in ws:
            cols += [np.cos(wk * tau), np.sin(wk * tau)]
        a = np.stack(cols, axis=1)
        coef, *_ = np.linalg.lstsq(a, x, rcond=None)
        return float(np.sum((a @ coef - x) ** 2))

    g = (math.sqrt(5) - 1) / 2
    for _ in range(rounds):
        for k in range(len(w)):
            lo, hi = w[k] * (1 - span), w[k] * (1 + span)

            def cost(v):
                return residual(w[:k] + [v] + w[k + 1 :])

            c, d = hi - g * (hi - lo), lo + g * (hi - lo)
            fc, fd = cost(c), cost(d)
            for _ in range(60):
                if fc < fd:
                    hi, d, fd = d, c, fc
                    c = hi - g * (hi - lo)
                    fc = cost(c)
                else:
                    lo, c, fc = c, d, fd
                    d = lo + g * (hi - lo)
                    fd = cost(d)
            w[k] = 0.5 * (lo + hi)
    return w


def libration_theory(ix, iy, iz):
    """Linear libration frequencies (units of n) for diag(Ix, Iy, Iz), boom X vertical, Z the
    orbit normal: pitch, and the two roll/yaw modes."""
    pitch = math.sqrt(3 * (iy - ix) / iz)
    k_r, k_y = (iz - ix) / iy, (iz - iy) / ix
    b = 1 + 3 * k_r + k_r * k_y
    root = math.sqrt(b * b - 16 * k_r * k_y)
    return pitch, math.sqrt((b + root) / 2), math.sqrt(max((b - root) / 2, 0.0))


# --------------------------------------------------------------------------------------------
# 1. torque-free rigid body

FULL_INERTIA = [[3.0, 0.2, -0.1], [0.2, 4.0, 0.3], [-0.1, 0.3, 5.0]]  # kg m^2
TORQUE_FREE_T = 600.0  # s
TORQUE_FREE_CHUNKS = 4


def _torque_free_errors(curves, dt):
    """Max relative drift of kinetic energy and of the inertial angular momentum over
    TORQUE_FREE_T, and max | |q| - 1 |."""
    inertia = jnp.asarray(FULL_INERTIA)
    params = SimParams(bare_spacecraft(inertia, curves), circular_orbit())
    saves = 5
    steps = int(round(TORQUE_FREE_T / dt / TORQUE_FREE_CHUNKS / saves))
    config = SimConfig(dt=dt, steps_per_save=steps, gravity_gradient=False, magnetic=False)
    state = simulator.initial_state(params, config, roll=0.3, pitch=-0.2, yaw=0.5,
                                    rates_orbital=(0.05, -0.08, 0.1))
    e0 = float(0.5 * state.omega @ inertia @ state.omega)
    l0 = np.asarray(attitude.dcm(state.q).T @ (inertia @ state.omega))
    e_err = l_err = q_err = 0.0
    for _ in range(TORQUE_FREE_CHUNKS):
        state, obs = SIM(params, config, state, saves)
        e_err = max(e_err, float(np.max(np.abs(np.asarray(obs["kinetic_energy"]) - e0))) / e0)
        lk = np.asarray(attitude.dcm(state.q).T @ (inertia @ state.omega))
        l_err = max(l_err, float(np.linalg.norm(lk - l0) / np.linalg.norm(l0)))
        q_err = max(q_err, abs(float(jnp.linalg.norm(state.q)) - 1.0))
    assert float(state.t) == pytest.approx(TORQUE_FREE_T, rel=1e-12)
    return e_err, l_err, q_err


def test_torque_free_body_conserves_energy_and_momentum_at_rk4_order(curves):
    coarse = _torque_free_errors(curves, 0.25)  # 2400 steps
    fine = _torque_free_errors(curves, 0.125)  # 4800 steps
    print(f"\ntorque-free drift dt=0.25: E {coarse[0]:.3e} L {coarse[1]:.3e}; "
          f"dt=0.125: E {fine[0]:.3e} L {fine[1]:.3e}; ratios E {coarse[0] / fine[0]:.1f} "
          f"L {coarse[1] / fine[1]:.1f}")
    # measured at dt=0.25 / 0.125: E 3.9e-11 / 2.6e-12, L 2.2e-9 / 1.4e-10 (ratios 15.2, 15.9)
    assert fine[0] < 1e-9 and fine[1] < 1e-9
    assert fine[0] > 0 and fine[1] > 0  # a real drift, not a frozen state
    # order >= 3.5 under halving (16 for RK4; the energy error here shrinks even faster)
    assert coarse[0] / fine[0] >= 2**3.5
    assert coarse[1] / fine[1] >= 2**3.5
    assert coarse[1] / fine[1] < 2**4.5  # and the momentum error is RK4's, not better
    assert coarse[2] < 1e-14 and fine[2] < 1e-14


# --------------------------------------------------------------------------------------------
# 2. gravity gradient only: Jacobi integral and libration frequencies

LIB_ORBITS = 40
LIB_CONFIG = SimConfig(dt=10.0, steps_per_save=5, magnetic=False)
LIB_ORBIT = circular_orbit()
LIB_SAVES = int(round(LIB_ORBITS * float(LIB_ORBIT.period) / (LIB_CONFIG.dt * LIB_CONFIG.steps_per_save)))


def _nwl_inertia():
    return np.asarray(_nwl_build()[0].spacecraft.inertia)


@pytest.mark.parametrize("which", ["diag-20-90-100", "nwl-slender-boom"])
def test_gravity_gradient_jacobi_integral_and_libration_frequencies(curves, which):
    inertia = np.diag([20.0, 90.0, 100.0]) if which == "diag-20-90-100" else _nwl_inertia()
    params = SimParams(bare_spacecraft(inertia, curves), LIB_ORBIT)
    n = float(LIB_ORBIT.mean_motion)
    amp = 0.5 * DEG
    state = simulator.initial_state(params, LIB_CONFIG, roll=amp, pitch=amp, yaw=amp)
    final, obs = SIM(params, LIB_CONFIG, state, LIB_SAVES)
    assert float(final.t) / float(LIB_ORBIT.period) == pytest.approx(LIB_ORBITS, abs=1e-3)

    # the Jacobi integral: exact from the states at both ends, and at every save from outputs
    j0 = float(jacobi_of_state(params, LIB_CONFIG, state))
    j1 = float(jacobi_of_state(params, LIB_CONFIG, final))
    j_saves = jacobi_of_obs(obs, inertia, n)
    assert abs(j1 - j0) < 1e-9 * abs(j0)
    assert np.max(np.abs(j_saves - j0)) < 1e-9 * abs(j0)
    assert float(final.work) == 0.0  # rods off: no magnetic work

    t = np.asarray(obs["t"])
    dt = t[1] - t[0]
    ix, iy, iz = np.diag(inertia)
    w_pitch, w_plus, w_minus = libration_theory(ix, iy, iz)
    pitch, roll, yaw = (np.asarray(obs[k]) for k in ("pitch", "roll", "yaw"))
    assert np.max(np.abs(pitch)) < 2.0 and np.max(np.abs(roll)) < 2.0  # small amplitudes
    if which == "diag-20-90-100":
        # theory 1.4491, 1.9026, 0.7008 n
        measured = {"pitch": (pitch, w_pitch), "roll/yaw fast": (roll, w_plus),
                    "roll/yaw slow": (yaw, w_minus)}
        guesses = {k: spectral_peak(x, dt, n) for k, (x, _) in measured.items()}
        refined = {
            "pitch": fit_frequencies(pitch, t, n, [guesses["pitch"]])[0],
            "roll/yaw fast": fit_frequencies(
                roll, t, n, [guesses["roll/yaw fast"], guesses["roll/yaw slow"]])[0],
            "roll/yaw slow": fit_frequencies(
                yaw, t, n, [guesses["roll/yaw slow"], guesses["roll/yaw fast"]])[0],
        }
    else:
        # slender boom (Iy = Iz): the roll/yaw pair degenerates into roll at ~2n and a neutral
        # yaw about the boom (0 n), which cannot be measured; check pitch (1.7317 n) and roll
        assert w_minus == 0.0
        measured = {"pitch": (pitch, w_pitch), "roll/yaw fast": (roll, w_plus)}
        guesses = {k: spectral_peak(x, dt, n) for k, (x, _) in measured.items()}
        refined = {k: fit_frequencies(measured[k][0], t, n, [guesses[k]])[0] for k in measured}
    for k, (_, theory) in measured.items():
        print(f"\n{which} {k}: theory {theory:.5f} n, FFT {guesses[k]:.5f} n, LSQ {refined[k]:.5f} n")
        assert guesses[k] == pytest.approx(theory, rel=5e-3)
        assert refined[k] == pytest.approx(theory, rel=1e-3)


# --------------------------------------------------------------------------------------------
# 3. rods on: the libration decays, and the energy balance holds

DAMP_ORBITS = 12


@pytest.mark.parametrize("rod_update", ["report", "stage"])
def test_rods_damp_libration_and_work_equals_jacobi_change(rod_update):
    params, config, initial = nwl_circular()
    config = dataclasses.replace(config, dt=20.0, steps_per_save=5, rod_update=rod_update)
    saves = int(round(DAMP_ORBITS * float(params.orbit.period) / (config.dt * config.steps_per_save)))
    state = simulator.initial_state(params, config, **initial)
    final, obs = SIM(params, config, state, saves)
    assert np.all(np.isfinite(np.asarray(final.omega)))
    maxima = per_orbit_max(np.asarray(obs["orbit"]), np.asarray(obs["off_vertical"]))
    print(f"\n{rod_update}: per-orbit max off-vertical {np.round(maxima, 2).tolist()}")
    assert len(maxima) >= DAMP_ORBITS
    # Regression bands, measured with this table and orbit (the damping's size is checked
    # independently at the rod level by the section 3.2 drag test below): the first three orbits
    # peak 35.41 / 35.44 deg and the last three 33.11 / 33.66 deg (report / stage), a decay of
    # 2.30 / 1.78 deg, while the rods take 3.114e-4 / 2.029e-4 J out of the libration. The bands
    # (+-25 % of the decay, +-5 % of the work) fail when a quarter of the damping goes missing.
    decay = max(maxima[:3]) - max(maxima[-3:])
    expected_decay, expected_work = {"report": (2.30, -3.114e-4), "stage": (1.78, -2.029e-4)}[rod_update]
    assert 0.75 * expected_decay < decay < 1.25 * expected_decay
    work = float(final.work)
    assert work == pytest.approx(expected_work, rel=0.05)
    delta_j = float(jacobi_of_state(params, config, final) - jacobi_of_state(params, config, state))
    print(f"{rod_update}: dJ {delta_j:.6e} J, work {work:.6e} J")
    assert work < 0.0  # energy is dissipated
    assert delta_j == pytest.approx(work, rel=1e-3)  # measured 1.2e-4 (report), 5e-6 (stage)
    np.testing.assert_allclose(np.asarray(obs["magnetic_work"])[-1], work, rtol=1e-15)


# --------------------------------------------------------------------------------------------
# 4. section 3.2: the drag torque on a rod turned in a uniform field


def _rod_in_rotating_frame(curves, h0, samples=6000, revolutions=4):
    """Trace a rod whose axis turns at a constant rate, a(theta) = (cos, sin, 0), in a uniform
    field B0 along x (T), H = 1e4 B0 cos theta (Oe). Returns (theta, H, B) of the last
    revolution (closed: samples + 1 points) and B0."""
    b0 = h0 * 1e-4
    theta = 2 * np.pi * np.arange(revolutions * samples + 1) / samples
    h = 1e4 * b0 * np.cos(theta)
    result = hystjax.trace(curves, jnp.asarray(h))
    assert int(result.final.beyond_tip_count) == 0 and int(result.final.overflow_count) == 0
    last = slice((revolutions - 1) * samples, revolutions * samples + 1)
    b = np.asarray(result.b)
    # the loop repeats from one revolution to the next (return-point memory)
    previous = slice((revolutions - 2) * samples, (revolutions - 1) * samples + 1)
    np.testing.assert_allclose(b[previous], b[last], atol=1e-9)
    return theta[last], h[last], b[last], b0


def _major_loop_area(curves):
    """Area (G Oe) of the major loop from curve 1's polynomial, independently of the tracing:
    B_up(H) = P1(H + H_tip), B_down(H) = -P1(H_tip - H)."""
    h_tip = float(curves.h_tip)
    p1 = np.asarray(curves.coefficients[0])
    h = np.linspace(-h_tip, h_tip, 400001)
    b_up = np.polynomial.polynomial.polyval(h + h_tip, p1)
    b_down = -np.polynomial.polynomial.polyval(h_tip - h, p1)
    return float(np.trapezoid(b_down - b_up, h))


def test_rotating_rod_drag_torque_equals_loop_area(curves):
    c = design.rod_moment_per_gauss(1.524, 0.002794)  # the report's 60 in x 0.11 in rod, A m^2/G
    h_tip = float(curves.h_tip)
    a_major = _major_loop_area(curves)
    assert a_major > 0
    areas = {}
    for frac in (0.9, 0.99, 0.999):
        theta, h, b, b0 = _rod_in_rotating_frame(curves, frac * h_tip)
        axis = np.stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)], axis=1)
        torque = np.cross(c * b[:, None] * axis, np.array([b0, 0.0, 0.0]))
        mean_tz = float(np.mean(torque[:-1, 2]))  # one sample per step of the last revolution
        area = float(np.sum(0.5 * (h[1:] + h[:-1]) * np.diff(b)))  # closed-loop integral H dB
        areas[frac] = area
        print(f"\nH0 = {frac} H_tip: loop area {area:.3f} G Oe ({area / a_major:.4f} of the major "
              f"loop), mean torque {mean_tz:.6e} N m")
        assert area > 0
        assert mean_tz < 0  # opposes the rotation (+z)
        assert mean_tz == pytest.approx(-c * 1e-4 * area / (2 * np.pi), rel=1e-6)
        assert np.max(np.abs(torque[:, :2])) == 0.0
    # minor loops grow toward the major loop as H0 -> H_tip (measured 0.979, 0.984, 0.998)
    assert areas[0.9] < areas[0.99] < areas[0.999] < a_major
    assert areas[0.999] == pytest.approx(a_major, rel=0.02)


# --------------------------------------------------------------------------------------------
# 5. convergence under step halving of both rod-update variants

CONV_T = 1800.0  # s, 0.305 of the nwl preset's orbit
CONV_DTS = (40.0, 20.0, 10.0, 5.0)
CONV_REF_DT = 1.25


def _nwl_final_omega(rod_update, dt):
    params, config, initial, _ = _nwl_build()
    config = dataclasses.replace(config, dt=dt, steps_per_save=int(round(CONV_T / dt)), rod_update=rod_update)
    state = simulator.initial_state(params, config, **initial)
    final, _ = SIM(params, config, state, 1)
    assert float(final.t) == pytest.approx(CONV_T, rel=1e-12)
    return np.asarray(final.omega)


def _slope(dts, errors):
    return float(np.polyfit(np.log(dts), np.log(errors), 1)[0])


@pytest.fixture(scope="module")
def report_errors():
    ref = _nwl_final_omega("report", CONV_REF_DT)
    return np.array([np.linalg.norm(_nwl_final_omega("report", dt) - ref) for dt in CONV_DTS])


@pytest.mark.slow
def test_report_variant_is_first_order(report_errors):
    err = report_errors
    pair = np.log2(err[:-1] / err[1:])
    print(f"\nreport: |omega - omega(dt={CONV_REF_DT})| at dt={CONV_DTS}: {err}; "
          f"pairwise orders {pair}; LSQ slope (20, 10, 5 s) {_slope(CONV_DTS[1:], err[1:]):.3f}, "
          f"(40..5 s) {_slope(CONV_DTS, err):.3f}")
    # measured: errors 2.03e-3, 2.02e-3, 1.21e-3, 5.40e-4 rad/s; pairwise orders 0.01, 0.74,
    # 1.17; LSQ slope 0.95 over 20, 10, 5 s (0.65 over 40..5 s: 40 s is not yet asymptotic)
    assert np.all(np.diff(err) < 0)
    assert _slope(CONV_DTS[1:], err[1:]) >= 0.8
    assert pair[-1] >= 0.8


@pytest.mark.slow
def test_stage_variant_converges_faster_than_report(report_errors):
    ref = _nwl_final_omega("stage", CONV_REF_DT)
    err5 = np.linalg.norm(_nwl_final_omega("stage", 5.0) - ref)
    print(f"\nstage: error at dt=5 s {err5:.3e} (report {report_errors[-1]:.3e})")
    # measured: errors 2.07e-5, 2.39e-6, 2.12e-6, 2.90e-7 rad/s at 40, 20, 10, 5 s (pairwise
    # orders 3.1, 0.2, 2.9: the rods' kinks make it irregular), LSQ slope 1.86, and 100x below
    # report at every dt. Before the fix (see the top of the file): 2.06e-3 at 5 s, above
    # report's 5.40e-4, and no convergence (2.8e-2, 2.7e-2, 1.7e-3, 2.1e-3).
    assert err5 < 0.1 * report_errors[-1]
    err = np.array([np.linalg.norm(_nwl_final_omega("stage", dt) - ref) for dt in CONV_DTS[:-1]] + [err5])
    print(f"stage: errors {err}; pairwise orders {np.log2(err[:-1] / err[1:])}; "
          f"LSQ slope {_slope(CONV_DTS, err):.3f}")
    assert np.all(err < 0.1 * report_errors)
    assert _slope(CONV_DTS, err) >= 1.5


@pytest.mark.slow
def test_stage_step_jit_equals_eager():
    """The minimal reproduction of the jit bug described at the top of the file: one 'stage'
    step, jitted and eager, from the same state."""
    params, config, initial, _ = _nwl_build()
    config = dataclasses.replace(config, dt=1.25, rod_update="stage")
    state = simulator.step(params, config, simulator.initial_state(params, config, **initial))

    def peek_now(params, state):
        env = simulator.environment(params, config, state.t)
        h = simulator.rod_fields_oe(params.spacecraft, attitude.dcm(state.q) @ env.b_eci)
        peek = jax.vmap(hystjax.peek_flux_density, in_axes=(None, 0, 0))
        return peek(params.spacecraft.rod_model, state.rods, h)

    # the field now is the field of the last commit: peeking there must return the committed B
    np.testing.assert_allclose(peek_now(params, state), state.rods.b, rtol=1e-12)  # eager: holds
    jitted, eager = STEP(params, config, state), simulator.step(params, config, state)
    np.testing.assert_allclose(jitted.omega, eager.omega, rtol=1e-9, atol=1e-15)  # was -3.828e-4
    # vs -4.406e-4 rad/s in x; and jitted peek gave -9200 G on all rods (committed 6407.25, -1966.22)
    np.testing.assert_allclose(jax.jit(peek_now)(params, state), state.rods.b, rtol=1e-12)


# --------------------------------------------------------------------------------------------
# 6. gradients and vmap

GRAD_CONFIG = dataclasses.replace(_nwl_build()[1], dt=10.0, steps_per_save=12)
GRAD_SAVES = 10  # 1200 s, 0.2 orbit


def _final_sum_omega2(rates, rod0, roll, pitch):
    params, _, _, _ = _nwl_build()
    sc = params.spacecraft
    sc = dataclasses.replace(sc, rod_moment_per_gauss=sc.rod_moment_per_gauss.at[0].set(rod0))
    params = dataclasses.replace(params, spacecraft=sc)
    state = simulator.initial_state(params, GRAD_CONFIG, roll=roll, pitch=pitch, rates_orbital=rates)
    final, _ = simulator.simulate(params, GRAD_CONFIG, state, GRAD_SAVES)
    return jnp.sum(final.omega**2)


@pytest.mark.slow
def test_grad_matches_central_differences():
    params, _, initial, _ = _nwl_build()
    rates = jnp.array([1e-3, -5e-4, 2e-3])
    rod0 = params.spacecraft.rod_moment_per_gauss[0]
    roll, pitch = initial["roll"], initial["pitch"]
    f = jax.jit(_final_sum_omega2)
    g_rates, g_rod = jax.jit(jax.grad(_final_sum_omega2, argnums=(0, 1)))(rates, rod0, roll, pitch)
    h = 1e-7  # rad/s
    fd_rates = np.array([(f(rates.at[i].add(h), rod0, roll, pitch)
                          - f(rates.at[i].add(-h), rod0, roll, pitch)) / (2 * h) for i in range(3)])
    hc = 1e-5 * float(rod0)
    fd_rod = (f(rates, rod0 + hc, roll, pitch) - f(rates, rod0 - hc, roll, pitch)) / (2 * hc)
    print(f"\ngrad rates {np.asarray(g_rates)} fd {fd_rates}; "
          f"grad rod0 {float(g_rod):.6e} fd {float(fd_rod):.6e}")
    # measured relative differences: 2e-7, 4e-7, 3e-8 (rates), 4e-8 (rod constant)
    assert np.all(np.abs(np.asarray(g_rates)) > 1e-3)  # not a trivially zero gradient
    np.testing.assert_allclose(np.asarray(g_rates), fd_rates, rtol=1e-4)
    assert abs(float(g_rod)) > 1e-3
    assert float(g_rod) == pytest.approx(float(fd_rod), rel=1e-4)


#: One nwl set-up shared by the vmap, IGRF and health tests (one compile of the dipole run):
#: 20 s steps, a save every 600 s, 40 saves = 4 orbits of the preset's orbit.
SHARED_CONFIG = dataclasses.replace(_nwl_build()[1], dt=20.0, steps_per_save=30)
SHARED_SAVES = 40


@pytest.mark.slow
@pytest.mark.parametrize("branching", [True, False])
def test_vmap_over_initial_conditions_equals_loop(branching):
    """A vmapped batch equals each run alone, with the rods' short path taken by a select per
    member (rod_branching True) or the full path alone (False, as the sweep runs)."""
    # 0.2 orbit: over several orbits the light roll axis of the nwl vehicle amplifies the
    # rounding differences between batched and single code (6e-12 relative after 4 orbits)
    params, _, _, _ = _nwl_build()
    rolls = jnp.array([0.0, 10.0, -20.0, 30.0]) * DEG
    pitches = jnp.array([5.0, -15.0, 25.0, 0.0]) * DEG
    batch_config = dataclasses.replace(GRAD_CONFIG, rod_branching=branching)

    def run(roll, pitch):
        state = simulator.initial_state(params, batch_config, roll=roll, pitch=pitch)
        return simulator.simulate(params, batch_config, state, GRAD_SAVES)

    batched_final, batched_obs = jax.jit(jax.vmap(run))(rolls, pitches)
    for k in range(4):
        state = simulator.initial_state(params, GRAD_CONFIG, roll=rolls[k], pitch=pitches[k])
        final, obs = SIM(params, GRAD_CONFIG, state, GRAD_SAVES)
        np.testing.assert_allclose(batched_final.omega[k], final.omega, rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(batched_final.q[k], final.q, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(batched_final.rods.b[k], final.rods.b, rtol=1e-12, atol=1e-9)
        np.testing.assert_array_equal(batched_final.rods.depth[k], final.rods.depth)
        np.testing.assert_allclose(batched_final.work[k], final.work, rtol=1e-12, atol=1e-20)
        # off_vertical is an arccos (ill-conditioned near 0): compare to 1e-9 deg
        np.testing.assert_allclose(batched_obs["off_vertical"][k], obs["off_vertical"], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(batched_obs["omega"][k], obs["omega"], rtol=0,
                                   atol=1e-12 * np.max(np.abs(np.asarray(obs["omega"]))))
    # the four runs differ from each other
    assert np.min(np.abs(np.diff(np.asarray(batched_final.omega[:, 1])))) > 1e-7


@pytest.mark.slow
def test_num_valid_stops_the_run_after_that_many_steps():
    """simulate(..., num_valid=n) is the run of n steps: the final state is that of n single
    steps; the save of the block that is cut short, and every later one, is the state after step
    n; the saves before it are the uncut run's."""
    params, config, initial, _ = _nwl_build()
    config = dataclasses.replace(config, dt=20.0, steps_per_save=5)
    state = simulator.initial_state(params, config, **initial)
    final, obs = jax.jit(simulator.simulate, static_argnums=(1, 3))(params, config, state, 4, 13)
    s = state
    after = []
    for _ in range(13):
        s = STEP(params, config, s)
        after.append(s)
    np.testing.assert_allclose(final.omega, s.omega, rtol=1e-12)
    np.testing.assert_allclose(final.rods.b, s.rods.b, rtol=1e-12)
    assert float(final.t) == 13 * 20.0
    np.testing.assert_allclose(obs["t"], [100.0, 200.0, 260.0, 260.0])
    np.testing.assert_allclose(obs["rod_B"][1], after[9].rods.b, rtol=1e-12)
    np.testing.assert_allclose(obs["rod_B"][3], s.rods.b, rtol=1e-12)


# --------------------------------------------------------------------------------------------
# 7. IGRF field


@pytest.mark.slow
def test_igrf_field_differs_from_the_dipole_and_changes_the_motion():
    """field="igrf" reaches the rods and the dynamics (its values along an orbit are checked
    against ppigrf in test_oracles.test_simulator_field_along_an_orbit_matches_ppigrf)."""
    params, _, initial, _ = _nwl_build()
    start = simulator.initial_state(params, SHARED_CONFIG, **initial)
    _, od = SIM(params, SHARED_CONFIG, start, SHARED_SAVES)
    igrf = dataclasses.replace(SHARED_CONFIG, field="igrf")
    saves = 4  # 2400 s
    fi, oi = SIM(params, igrf, simulator.initial_state(params, igrf, **initial), saves)
    assert np.all(np.isfinite(np.asarray(fi.omega))) and np.all(np.isfinite(np.asarray(oi["omega"])))
    b_d, b_i = np.asarray(od["field_body"])[:saves], np.asarray(oi["field_body"])
    # the same order of magnitude (tens of uT at 350-1100 km), but a different field
    assert np.all((np.linalg.norm(b_i, axis=1) > 1e4) & (np.linalg.norm(b_i, axis=1) < 7e4))
    assert np.max(np.linalg.norm(b_i - b_d, axis=1)) > 1e3  # nT
    w_d, w_i = np.asarray(od["omega"])[saves - 1], np.asarray(oi["omega"])[-1]
    assert np.linalg.norm(w_i - w_d) > 1e-2 * np.linalg.norm(w_d)
    assert not np.allclose(np.asarray(oi["rod_B"]), np.asarray(od["rod_B"])[:saves])


# --------------------------------------------------------------------------------------------
# 8. health


@pytest.mark.slow
def test_health_catches_a_step_far_too_large_for_a_tumble():
    params, config, initial, _ = presets.build(presets.get("quetzal1"))  # 25 deg/s on each axis
    config = dataclasses.replace(config, dt=200.0, steps_per_save=5)
    state = simulator.initial_state(params, config, **initial)
    final, _ = SIM(params, config, state, 6)
    h = health(final)
    assert h["nonfinite_state"] is True
    with pytest.raises(FloatingPointError, match="non-finite"):
        raise_health(h)


@pytest.mark.slow
def test_health_warns_on_stack_overflow():
    params, _, initial, _ = _nwl_build()
    tiny = dataclasses.replace(SHARED_CONFIG, capacity=4)
    final, obs = SIM(params, tiny, simulator.initial_state(params, tiny, **initial), SHARED_SAVES)
    assert final.rods.capacity == 4
    h = health(final)
    assert h["nonfinite_state"] is False
    assert min(h["overflow_count"]) > 0  # measured 9, 9, 7, 7 over 4 orbits
    np.testing.assert_array_equal(np.asarray(obs["overflow_count"])[-1], h["overflow_count"])
    with pytest.warns(RuntimeWarning, match="overflowed"):
        raise_health(h)
    # the same run with the default capacity is healthy
    start = simulator.initial_state(params, SHARED_CONFIG, **initial)
    final, _ = SIM(params, SHARED_CONFIG, start, SHARED_SAVES)
    assert final.rods.capacity == simulator.DEFAULT_CAPACITY
    assert health(final) == {"overflow_count": [0, 0, 0, 0], "beyond_tip_count": [0, 0, 0, 0],
                             "nonfinite_state": False}


# --------------------------------------------------------------------------------------------
# 10. the rod constants of section 3.3


def test_report_rod_constants():
    length, diameter = 60 * 0.0254, 0.11 * 0.0254  # the report's rods, m
    per_gauss = design.rod_moment_per_gauss(length, diameter)
    assert round(per_gauss, 7) == 5.428e-4  # A m^2/G = 0.5428 dyne cm/(Oe G), as printed
    assert per_gauss * 1e3 == pytest.approx(0.5428, abs=5e-5)
    assert round(design.rod_volume_cm3(length, diameter) / math.pi, 3) == 2.974  # 2.974 pi cm^3
    volume = design.rod_volume_cm3(length, diameter)
    assert per_gauss == pytest.approx(0.73 * volume / (4 * math.pi) * 1e-3, rel=1e-14)
    h_dc = design.a_m2_per_gauss_to_ft_lb_per_oe_kg(2 * per_gauss)
    # The report prints 80.067e-6 ft lb/(Oe kG) for the pair. The exact conversion
    # (1 ft lbf = 1.3558179483 N m) gives 80.0699e-6, 3.6e-5 above the printed figure, which the
    # report's 0.5428 x 2 cannot produce with any exact factor (80.0697e-6): the report's own
    # rounding of the ft lb conversion. Checked to 1e-4 (80.07 at 4 significant figures).
    assert h_dc == pytest.approx(80.067e-6, rel=1e-4)
    assert h_dc == pytest.approx(2 * 0.5428 * 1e3 * 1e-7 / 1.3558179483314004, rel=1e-4)
    # and back: torque [ft lb] = H_DC x B [kG] x H [Oe]  ==  moment [A m^2] x B_field [T]
    b_g, h_oe = 5000.0, 0.3
    torque_si = 2 * per_gauss * b_g * (h_oe * 1e-4)  # N m (free-space B = 1e-4 T per Oe)
    assert h_dc * (b_g / 1e3) * h_oe * 1.3558179483314004 == pytest.approx(torque_si, rel=1e-12)


def test_initial_state_takes_an_orbital_frame_quaternion():
    """q_orbital gives the state the angles give where both apply (to rounding), and stays exact
    at roll = 90 deg, where roll/pitch/yaw lose a degree of freedom: a quarter turn about the
    along-track axis P (body Y) turns the boom (body X) from the local vertical R to -Q, 90 deg
    off vertical, and body Z from Q up to R (orbital axes R, P, Q)."""
    params, config, _, _ = _nwl_build()
    angles = dict(roll=0.3, pitch=-0.7, yaw=2.0)
    q_bo = attitude.quat_from_dcm(attitude.rpy_dcm(*(jnp.asarray(a) for a in angles.values())))
    by_angles = simulator.initial_state(params, config, **angles, rates_orbital=(1e-3, 0, 0))
    by_q = simulator.initial_state(params, config, q_orbital=q_bo, rates_orbital=(1e-3, 0, 0))
    np.testing.assert_allclose(attitude.dcm(by_q.q), attitude.dcm(by_angles.q), atol=1e-15)
    np.testing.assert_allclose(by_q.omega, by_angles.omega, rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(by_q.rods.b, by_angles.rods.b, rtol=1e-12)
    half = math.sqrt(0.5)  # a quarter turn about body Y (= P at zero attitude)
    state = simulator.initial_state(params, config, q_orbital=jnp.array([half, 0.0, half, 0.0]))
    out = simulator.observe(params, config, state)
    assert float(out["off_vertical"]) == pytest.approx(90.0, abs=1e-12)
    env = simulator.environment(params, config, 0.0)
    c_oi = orbit_mod.orbital_frame(env.r_eci, env.v_eci)
    c_bo = attitude.dcm(state.q) @ c_oi.T
    np.testing.assert_allclose(c_bo, [[0, 0, -1], [0, 1, 0], [1, 0, 0]], atol=1e-15)
    with pytest.raises(ValueError, match="not both"):
        simulator.initial_state(params, config, roll=0.1, q_orbital=q_bo)
