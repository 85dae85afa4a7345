"""Attitude simulator: a rigid satellite in a Keplerian orbit under gravity-gradient and magnetic
torques, damped by hysteresis rods, stepped by fixed-step RK4 inside ``lax.scan``; the
solar-radiation-pressure (:mod:`hystjax.solar_pressure`) and aerodynamic
(:mod:`hystjax.aerodynamics`) torques on the spacecraft's facets are switched on in
:class:`SimConfig`.

The GE program (section 4.1) integrated Euler's equations with the gravity-gradient torque (eq.
4.1.11: inverse-square field), the magnetic torque of the rods and of a residual moment (eqs.
40-44: T = M x H, the rod moment = conversion constant x the flux density at the rod's centre),
and advanced the rod histories only at accepted integration steps, with the torques inside a step
using the flux density of the most recent accepted step (section 4.2.1). This module rebuilds
that in modern form:

* one pure-functional state :class:`SimState` (time, attitude quaternion, body rates, the rods'
  rod model's state (:mod:`hystjax.rodmodel`) stacked over rods, and the accumulated magnetic
  work);
* trainable numbers in :class:`SimParams` (spacecraft and orbit pytrees), static settings in the
  hashable :class:`SimConfig`;
* :func:`step` (one RK4 step plus the rod commit), :func:`advance` (a block of steps as one
  ``lax.scan``, with the run's invariants computed once by :func:`prepare` and the environment
  of every stage of the block computed at once, before the scan, since it depends on time
  only), :func:`simulate` (nested ``lax.scan``: each block of ``steps_per_save`` steps is
  wrapped in ``jax.checkpoint``, so reverse-mode memory grows with the number of saves, not
  steps), and :func:`observe` (the outputs).

Two rod-coupling variants (``SimConfig.rod_update``):

* ``"stage"`` (the default): every stage evaluates B along the present curve at that stage's
  field (:func:`~hystjax.hysteresis.peek_flux_density`) without committing history; the history
  is committed once per step at its end, as the report does. Order about 3.5 in the magnetic
  work (nwl, 5 orbits: relative error 1.7e-4 at dt 10 s, 1.4e-5 at 5 s;
  ``benchmarks/study_rod_coupling.py``).
* ``"report"`` (the 1964 scheme, section 4.2.1): every RK4 stage uses the rods' flux density
  from the last accepted step; the histories advance once per step, at its end. First order in
  dt, and biased: on the same run it takes 5.3 % too much energy out of the libration at dt 10 s
  and 2.0 % at 5 s. Select it to reproduce the report.

Units: SI throughout (s, rad, kg m^2, N m, A m^2, T), except the rods' field H (Oe) and flux
density B (G), which the hysteresis model uses. In free space H [Oe] = 1e4 x B_earth [T].
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp

from . import _pytree, aerodynamics, atmosphere, attitude, rodmodel, solar_pressure, sun, vec3
from . import environment as env_mod
from . import orbit as orbit_mod
from .environment import Environment
from .hysteresis import DEFAULT_CAPACITY

OE_PER_TESLA = 1.0e4  # free-space field strength in Oe per tesla of flux density


@_pytree.dataclass
class Spacecraft:
    """The vehicle: all fields are arrays (trainable, vmappable).

    Attributes:
        inertia: (3, 3) inertia tensor about the centre of mass in body axes, kg m^2 (products
            of inertia allowed; symmetric positive definite).
        residual_moment: (3,) fixed magnetic moment in body axes (permanent magnet plus residual),
            A m^2 (the report's H_CX, H_CY, H_CZ).
        rod_axes: (n, 3) unit vector of each rod's axis in body axes.
        rod_moment_per_gauss: (n,) magnetic moment of each rod per unit flux density at its centre,
            A m^2 / G (the report's H_DC for a pair of 60 in rods is 80.067e-6 ft lb / (Oe kG) =
            1.0856e-3 A m^2 / G).
        rod_model: the rod material's model, shared by all rods (:mod:`hystjax.rodmodel`: a
            GE :class:`~hystjax.curves.ReferenceCurves` table, or a
            :class:`~hystjax.rodmodel.RodModel` such as Flatley-Henretty); H in Oe, B in G.
        facets: the outer surface (:class:`hystjax.surface.Facets`, m and m^2, body axes) for
            the solar-radiation-pressure and aerodynamic torques, or None.
    """

    inertia: jax.Array
    residual_moment: jax.Array
    rod_axes: jax.Array
    rod_moment_per_gauss: jax.Array
    rod_model: rodmodel.Model
    facets: object = None

    @property
    def num_rods(self) -> int:
        return self.rod_axes.shape[-2]


@_pytree.dataclass
class SimParams:
    """Everything trainable: the spacecraft and the orbit."""

    spacecraft: Spacecraft
    orbit: orbit_mod.Orbit


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Static settings (hashable; changing one recompiles).

    Attributes:
        dt: integration step, s.
        steps_per_save: accepted steps between saved observations.
        field: "dipole" (tilted centred dipole from IGRF's first-degree terms),
            "axial-dipole" (IGRF's g10 term alone: the untilted dipole) or "igrf" (IGRF-14, to
            degree 13 unless ``field_degree`` says otherwise), each with its secular variation
            (:mod:`hystjax.environment`).
        field_degree: the IGRF expansion's degree, 1 to 13 (None: 13); "igrf" only.
        field_file: a Gauss-coefficient file (IAGA SHC or hystjax-igrf/1 JSON,
            :mod:`hystjax.shc`) flown instead of the packaged IGRF-14; "igrf" only.
        dipole_gauss_nT: (g10, g11, h11), nT: fly a centred dipole of these Gauss
            coefficients, constant in time, instead of IGRF's (None: IGRF's); "dipole" only.
        earth_rotation: False holds the Earth-fixed frame at its orientation at the epoch (for
            comparisons with tools that keep the planet frame inertial).
        rod_update: "stage" (default) or "report" (see the module docstring).
        capacity: reversal-stack capacity per rod.
        gravity_gradient: include the gravity-gradient torque.
        magnetic: include the magnetic torques (rods and residual moment).
        solar_pressure: include the solar-radiation-pressure torque on the spacecraft's facets
            (:mod:`hystjax.solar_pressure`, with the Earth's shadow); needs
            ``Spacecraft.facets``.
        aerodynamic: include the aerodynamic torque of free-molecular flow on the facets
            (:mod:`hystjax.aerodynamics`, the air turning with the Earth); needs
            ``Spacecraft.facets``.
        solar_flux_sfu: the solar activity F10.7 that sets the air's density
            (:mod:`hystjax.atmosphere`), sfu, 65 to 250 (default 140, ECSS's moderate activity).
        rod_branching: the rod update takes the full path of eqs. (62)-(68) only in steps where
            a rod's field passes an end point of its curve or a push finds its stack full, and a
            short path from the curves it can follow otherwise (:func:`hystjax.hysteresis.
            update_rods`). The same results to rounding; about 3x faster for one trajectory on
            a CPU. Set it False when the run is vmapped over members (a sweep does): under
            ``vmap`` a branch on a member's value runs both sides, so the full path alone is
            cheaper there.
    """

    dt: float = 10.0
    steps_per_save: int = 6
    field: str = "dipole"
    field_degree: int | None = None
    field_file: str | None = None
    dipole_gauss_nT: tuple[float, float, float] | None = None
    earth_rotation: bool = True
    rod_update: str = "stage"
    capacity: int = DEFAULT_CAPACITY
    gravity_gradient: bool = True
    magnetic: bool = True
    solar_pressure: bool = False
    aerodynamic: bool = False
    solar_flux_sfu: float = atmosphere.ACTIVITY_SFU["moderate"]
    rod_branching: bool = True

    def __post_init__(self):
        if not (isinstance(self.dt, (int, float)) and self.dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {self.dt!r}")
        if not (isinstance(self.steps_per_save, int) and self.steps_per_save >= 1):
            raise ValueError(f"steps_per_save must be a positive integer, got {self.steps_per_save!r}")
        env_mod.check_field(self.field, self.field_degree, self.dipole_gauss_nT, self.field_file)
        if not isinstance(self.earth_rotation, bool):
            raise ValueError(f"earth_rotation must be True or False, got {self.earth_rotation!r}")
        if self.rod_update not in ("report", "stage"):
            raise ValueError(f"rod_update must be 'report' or 'stage', got {self.rod_update!r}")
        atmosphere.check_activity(self.solar_flux_sfu)


@_pytree.dataclass
class SimState:
    """The pure-functional simulation state.

    Attributes:
        t: time since the orbit's epoch, s.
        q: (4,) unit quaternion taking ECI components to body components (scalar first).
        omega: (3,) body angular velocity relative to inertial space, body axes, rad/s.
        rods: the rod model's state with a leading axis over the rods.
        work: magnetic work done on the body relative to the orbiting frame, J:
            the integral of tau_mag . (omega - omega_orbit). In a circular orbit it equals the
            change of the gravity-gradient Jacobi integral.
    """

    t: jax.Array
    q: jax.Array
    omega: jax.Array
    rods: object
    work: jax.Array


@_pytree.dataclass
class Prepared:
    """What a step needs that does not change in a run, computed once by :func:`prepare` (outside
    the integration loop, inside the caller's trace, so gradients flow through it).

    Attributes:
        environment: :class:`hystjax.environment.EnvironmentPlan` of the orbit and field.
        inverse_inertia: (3, 3) inverse of the inertia tensor, 1 / (kg m^2).
    """

    environment: env_mod.EnvironmentPlan
    inverse_inertia: jax.Array


def environment_plan(params: SimParams, config: SimConfig) -> env_mod.EnvironmentPlan:
    """The environment plan (:func:`hystjax.environment.plan`) of the orbit and the field
    settings of ``config``."""
    return env_mod.plan(params.orbit, config.field, degree=config.field_degree,
                        dipole_gauss_nT=config.dipole_gauss_nT, field_file=config.field_file,
                        earth_rotation=config.earth_rotation, sun=config.solar_pressure,
                        solar_flux_sfu=config.solar_flux_sfu if config.aerodynamic else None)


def prepare(params: SimParams, config: SimConfig) -> Prepared:
    """The run's invariants: the environment plan (:func:`environment_plan`) and the inverse
    inertia tensor."""
    return Prepared(environment=environment_plan(params, config),
                    inverse_inertia=jnp.linalg.inv(params.spacecraft.inertia))


def environment(params: SimParams, config: SimConfig, t) -> Environment:
    """Position, velocity and geomagnetic field (ECI, SI) at time t (s after the epoch)."""
    return env_mod.at(environment_plan(params, config), t)


def rod_fields_oe(spacecraft: Spacecraft, b_body_t):
    """Applied field along each rod, Oe, from the body-frame flux density (T)."""
    return OE_PER_TESLA * vec3.matvec(spacecraft.rod_axes, b_body_t)


def _torques(params, config, env, q, omega, rod_b_g):
    sc = params.spacecraft
    c_bi = attitude.dcm(q)
    b_body = vec3.matvec(c_bi, env.b_eci)
    rr = vec3.dot(env.r_eci, env.r_eci)
    r_norm = jnp.sqrt(rr)
    r_hat_b = vec3.matvec(c_bi, env.r_eci) / r_norm
    zero = jnp.zeros(3, dtype=omega.dtype)
    tau_gg = (3.0 * orbit_mod.MU_EARTH / (rr * r_norm)
              * vec3.cross(r_hat_b, vec3.matvec(sc.inertia, r_hat_b)))
    moment = sc.residual_moment + vec3.vecmat(sc.rod_moment_per_gauss * rod_b_g, sc.rod_axes)
    tau_mag = vec3.cross(moment, b_body)
    tau_gg = tau_gg if config.gravity_gradient else zero
    tau_mag = tau_mag if config.magnetic else zero
    tau_srp = tau_aero = zero
    if (config.solar_pressure or config.aerodynamic) and sc.facets is None:
        raise ValueError(f"{'solar_pressure' if config.solar_pressure else 'aerodynamic'} needs "
                         "the spacecraft's facets (Spacecraft.facets, hystjax.surface)")
    if config.solar_pressure:
        to_sun = env.sun_eci - env.r_eci
        distance = jnp.sqrt(vec3.dot(to_sun, to_sun))
        _, tau_srp = solar_pressure.force_and_torque(
            sc.facets, vec3.matvec(c_bi, to_sun / distance),
            solar_pressure.pressure(distance, env.sun_visible))
    if config.aerodynamic:
        _, tau_aero = aerodynamics.force_and_torque(sc.facets, vec3.matvec(c_bi, env.v_air_eci),
                                                    env.density)
    return tau_gg, tau_mag, tau_srp, tau_aero, b_body, c_bi


def _derivatives(params, config, env, q, omega, rod_b_g, inverse_inertia=None):
    inertia = params.spacecraft.inertia
    if inverse_inertia is None:
        inverse_inertia = jnp.linalg.inv(inertia)
    tau_gg, tau_mag, tau_srp, tau_aero, _, c_bi = _torques(params, config, env, q, omega, rod_b_g)
    gyro = vec3.cross(omega, vec3.matvec(inertia, omega))
    omega_dot = vec3.matvec(inverse_inertia, tau_gg + tau_mag + tau_srp + tau_aero - gyro)
    q_dot = attitude.quat_derivative(q, omega)
    h = vec3.cross(env.r_eci, env.v_eci)
    omega_orbit_b = vec3.matvec(c_bi, h / vec3.dot(env.r_eci, env.r_eci))  # orbit.orbital_rate
    work_dot = vec3.dot(tau_mag, omega - omega_orbit_b)
    return q_dot, omega_dot, work_dot


def _stage_rod_b(params, config, env, q, rods, rod_cache):
    if config.rod_update == "report" or not config.magnetic:
        return rods.b
    b_body = vec3.matvec(attitude.dcm(q), env.b_eci)
    h = rod_fields_oe(params.spacecraft, b_body)
    return rodmodel.peek_rods(params.spacecraft.rod_model, rods, h, rod_cache,
                              branching=config.rod_branching)


def _advance_one(params, config, prepared, state, t, envs):
    """One RK4 step from ``state`` at time ``t`` (s) with the environment at t, t + dt/2 and
    t + dt given, then the rod commit (see :func:`step`)."""
    dt = config.dt
    inv = prepared.inverse_inertia
    model = params.spacecraft.rod_model
    # what the rod model computes once from the committed state for the stages and the commit
    rod_cache = (rodmodel.step_cache(model, state.rods, branching=config.rod_branching)
                 if config.magnetic else None)

    def f(env, q, omega, first=False):
        # the first stage is at the accepted state itself, where B is the committed value
        rod_b = (state.rods.b if first
                 else _stage_rod_b(params, config, env, q, state.rods, rod_cache))
        return _derivatives(params, config, env, q, omega, rod_b, inv)

    q0, w0 = state.q, state.omega
    k1 = f(envs[0], q0, w0, first=True)
    k2 = f(envs[1], q0 + 0.5 * dt * k1[0], w0 + 0.5 * dt * k1[1])
    k3 = f(envs[1], q0 + 0.5 * dt * k2[0], w0 + 0.5 * dt * k2[1])
    k4 = f(envs[2], q0 + dt * k3[0], w0 + dt * k3[1])
    comb = lambda i: (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) * (dt / 6.0)  # noqa: E731
    q1 = attitude.quat_normalize(q0 + comb(0))
    w1 = w0 + comb(1)
    work = state.work + comb(2)
    rods = state.rods
    if config.magnetic:
        h1 = rod_fields_oe(params.spacecraft, vec3.matvec(attitude.dcm(q1), envs[2].b_eci))
        rods = rodmodel.update_rods(model, rods, h1, rod_cache, branching=config.rod_branching)
    return SimState(t=t + dt, q=q1, omega=w1, rods=rods, work=work)


def step(params: SimParams, config: SimConfig, state: SimState, prepared: Prepared | None = None
         ) -> SimState:
    """One accepted RK4 step of length ``config.dt``, then the rod histories are committed at the
    new field (section 4.2.3.2: the curve-tracing logic runs at accepted steps only).

    ``prepared``: the run's invariants from :func:`prepare`; computed here when not given.
    A loop of steps should call :func:`advance`, which computes them once and the environment
    of all its steps at once.
    """
    if prepared is None:
        prepared = prepare(params, config)
    t = state.t
    envs = [env_mod.at(prepared.environment, t + c * config.dt) for c in (0.0, 0.5, 1.0)]
    return _advance_one(params, config, prepared, state, t, envs)


def advance(params: SimParams, config: SimConfig, state: SimState, num_steps: int, *,
            prepared: Prepared | None = None, num_valid=None, first_step=0, clock=None
            ) -> SimState:
    """``num_steps`` (static) steps of :func:`step` from ``state``, as one ``lax.scan``.

    The environment depends on time only, so it is computed for every stage of the block first,
    as one vectorised evaluation at the 2 ``num_steps`` + 1 times t0, t0 + dt/2, ..., t0 +
    num_steps dt; the scan's body is then the attitude and rod arithmetic alone. The results are
    those of repeated :func:`step` calls, except that step j's time is t0 + j dt rather than a
    running sum of dt (the same number wherever dt and t0 are multiples of a power of two).

    Args:
        prepared: the run's invariants (:func:`prepare`); computed here when not given.
        num_valid: optional (may be traced): only steps with ``first_step + j < num_valid``
            advance the state; later ones repeat it.
        first_step: index of this block's first step in the run (may be traced), for
            ``num_valid``.
        clock: optional time t0 (s) to use instead of ``state.t``. A vmapped sweep whose
            members share the orbit and start together passes the block's time as an
            unbatched number, so the environment is computed once for all members.
    """
    if prepared is None:
        prepared = prepare(params, config)
    dt = config.dt
    t0 = state.t if clock is None else jnp.asarray(clock, state.t.dtype)
    offsets = jnp.arange(2 * num_steps + 1, dtype=state.t.dtype) * (0.5 * dt)
    env = env_mod.at(prepared.environment, t0 + offsets)
    envs = [jax.tree_util.tree_map(lambda a: a[0:-1:2], env),
            jax.tree_util.tree_map(lambda a: a[1::2], env),
            jax.tree_util.tree_map(lambda a: a[2::2], env)]

    # Each step is checkpointed: reverse mode stores only the state between steps and recomputes
    # a step's intermediates when it differentiates that step, instead of stacking every
    # intermediate of the block (one write and one read per intermediate and step). The forward
    # program is the same.
    @functools.partial(jax.checkpoint, prevent_cse=False)
    def one(s, xs):
        j, e0, e1, e2 = xs
        new = _advance_one(params, config, prepared, s, t0 + j * dt, (e0, e1, e2))
        if num_valid is not None:
            keep = first_step + j < num_valid
            new = jax.tree_util.tree_map(lambda a, b: jnp.where(keep, a, b), new, s)
        return new, None

    state, _ = jax.lax.scan(one, state, (jnp.arange(num_steps), *envs))
    return state


def initial_state(
    params: SimParams,
    config: SimConfig,
    *,
    roll=None,
    pitch=None,
    yaw=None,
    q_orbital=None,
    rates_orbital=None,
    q_inertial=None,
    rates_inertial=None,
) -> SimState:
    """The state at t = 0 from an attitude and rates relative to the orbital frame, or
    relative to inertial space.

    The attitude is given one way: roll/pitch/yaw, ``q_orbital`` or ``q_inertial`` (none: the
    orbital frame); the rates one way: ``rates_orbital`` or ``rates_inertial`` (none: zero
    relative to the orbital frame).

    Args:
        roll, pitch, yaw: attitude relative to the orbital (local-vertical) frame, rad, in the
            sense of :func:`hystjax.attitude.rpy_dcm` (zero: boom X up the local vertical);
            each defaults to 0.
        q_orbital: instead of the angles, the attitude relative to the orbital frame as a unit
            quaternion (4,), scalar first, orbital to body in the sense of
            :func:`hystjax.attitude.dcm` (no conversion to angles, so it is exact at every
            attitude, roll = +-90 deg included).
        rates_orbital: (3,) body angular velocity relative to the orbital frame, body axes, rad/s
            (zero, the default: the body turns with the local vertical, once per orbit).
        q_inertial: the attitude as the unit quaternion (4,) taking ECI components to body
            components, scalar first (:attr:`SimState.q`); divided by its norm.
        rates_inertial: (3,) body angular velocity relative to inertial space, body axes,
            rad/s (:attr:`SimState.omega`).

    The rods start on their major loops at the initial field along each rod (rule 1), on the
    branch given by the sign of dH/dt at t = 0 (eqs. 11-32: attitude motion, orbital motion and
    Earth spin together), computed exactly by forward-mode differentiation.
    """
    sc = params.spacecraft
    env = environment(params, config, 0.0)
    c_oi = orbit_mod.orbital_frame(env.r_eci, env.v_eci)
    ways = [name for name, given in (("roll/pitch/yaw", any(a is not None for a in (roll, pitch, yaw))),
                                     ("q_orbital", q_orbital is not None),
                                     ("q_inertial", q_inertial is not None)) if given]
    if len(ways) > 1:
        both = "both" if len(ways) == 2 else "all of"
        raise ValueError(f"initial_state: give the attitude one way, not {both} {' and '.join(ways)}")
    if rates_orbital is not None and rates_inertial is not None:
        raise ValueError("initial_state: give the rates as rates_orbital or as rates_inertial, not both")
    if q_inertial is not None:
        q = jnp.asarray(q_inertial)
        q = q / jnp.linalg.norm(q)
        c_bi = attitude.dcm(q)
    else:
        if q_orbital is None:
            angles = [jnp.asarray(0.0 if a is None else a) for a in (roll, pitch, yaw)]
            c_bo = attitude.rpy_dcm(*angles)
        else:
            c_bo = attitude.dcm(jnp.asarray(q_orbital))
        c_bi = c_bo @ c_oi
        q = attitude.quat_from_dcm(c_bi)
    if rates_inertial is not None:
        omega = jnp.asarray(rates_inertial) + jnp.zeros(3, q.dtype)
    else:
        rates = jnp.zeros(3, q.dtype) if rates_orbital is None else jnp.asarray(rates_orbital)
        omega = rates + c_bi @ orbit_mod.orbital_rate(env.r_eci, env.v_eci)

    def fields_at(t, q):
        return rod_fields_oe(sc, attitude.dcm(q) @ environment(params, config, t).b_eci)

    t0 = jnp.zeros_like(env.r_eci[0])
    h0, dh_dt = jax.jvp(fields_at, (t0, q), (jnp.ones_like(t0), attitude.quat_derivative(q, omega)))
    rods = jax.vmap(lambda h, d: rodmodel.init(sc.rod_model, h, d, capacity=config.capacity))(
        h0, dh_dt)
    return SimState(t=t0, q=q, omega=omega, rods=rods, work=jnp.zeros((), t0.dtype))


def observe(params: SimParams, config: SimConfig, state: SimState) -> dict:
    """The outputs at one state (see :data:`OUTPUT_UNITS` for names and units)."""
    env = environment(params, config, state.t)
    tau_gg, tau_mag, tau_srp, tau_aero, b_body, c_bi = _torques(
        params, config, env, state.q, state.omega, state.rods.b)
    c_oi = orbit_mod.orbital_frame(env.r_eci, env.v_eci)
    c_bo = c_bi @ c_oi.T
    th1, th2, th3 = attitude.classical_euler_angles(c_bo)
    roll, pitch, yaw = attitude.rpy_from_dcm(c_bo)
    lat, lon, alt = orbit_mod.geodetic(env.c_ei @ env.r_eci)
    inertia = params.spacecraft.inertia
    deg = jnp.rad2deg
    sun_eci = sun.sun_position_eci(params.orbit.epoch + state.t / 86400.0)
    to_sun = sun_eci - env.r_eci
    return {
        "t": state.t,
        "orbit": state.t / params.orbit.period,
        "theta1": deg(th1),
        "theta2": deg(th2),
        "theta3": deg(th3),
        "roll": deg(roll),
        "pitch": deg(pitch),
        "yaw": deg(yaw),
        "off_vertical": deg(th2),
        "omega": deg(state.omega),
        "rod_H": rod_fields_oe(params.spacecraft, b_body),
        "rod_B": state.rods.b,
        "rod_depth": state.rods.depth,
        "torque_gg": tau_gg,
        "torque_mag": tau_mag,
        "torque_srp": tau_srp,
        "torque_aero": tau_aero,
        "field_body": b_body * 1e9,
        "field_orbital": c_oi @ env.b_eci * 1e9,
        "latitude": deg(lat),
        "longitude": deg(lon),
        "altitude": alt * 1e-3,
        "magnet_field_angle": deg(_angle_between(params.spacecraft.residual_moment, b_body)),
        "kinetic_energy": 0.5 * state.omega @ inertia @ state.omega,
        "magnetic_work": state.work,
        "overflow_count": state.rods.overflow_count,
        "beyond_tip_count": state.rods.beyond_tip_count,
        "quaternion": state.q,
        "position_eci": env.r_eci,
        "velocity_eci": env.v_eci,
        "sun_body": c_bi @ (to_sun / jnp.linalg.norm(to_sun)),
        "shadow_fraction": sun.shadow_fraction(env.r_eci, sun_eci),
        "density": atmosphere.density(atmosphere.geodetic_altitude(env.r_eci),
                                      atmosphere.log_density_nodes(config.solar_flux_sfu)),
    }


def _angle_between(a, b):
    """Angle between two vectors, rad, in [0, pi]; NaN when ``a`` is zero. Written with atan2 and
    double ``where``s so that its gradient is finite wherever the angle is defined."""
    cross = jnp.cross(a, b)
    sq = jnp.sum(cross**2)
    ok = sq > 0
    sin = jnp.where(ok, jnp.sqrt(jnp.where(ok, sq, 1.0)), 0.0)
    return jnp.where(jnp.any(a != 0), jnp.arctan2(sin, jnp.dot(a, b)), jnp.nan)


#: Name -> (unit, description) of every output of :func:`observe`.
OUTPUT_UNITS = {
    "t": ("s", "time since the epoch"),
    "orbit": ("orbits", "time in Keplerian periods"),
    "theta1": ("deg", "classical Euler angle theta1 (report 4.1.14; NaN where singular)"),
    "theta2": ("deg", "classical Euler angle theta2 = angle between boom X and local vertical"),
    "theta3": ("deg", "classical Euler angle theta3 (report 4.1.14; NaN where singular)"),
    "roll": ("deg", "roll about the along-track axis, relative to the orbital frame"),
    "pitch": ("deg", "pitch about the orbit normal, relative to the orbital frame"),
    "yaw": ("deg", "yaw about the local vertical, relative to the orbital frame"),
    "off_vertical": ("deg", "angle between the boom (+X) and the local vertical (zenith)"),
    "omega": ("deg/s", "body rates relative to inertial space, body axes"),
    "rod_H": ("Oe", "applied field along each rod"),
    "rod_B": ("G", "flux density at each rod's centre"),
    "rod_depth": ("1", "reversal-stack depth J of each rod"),
    "torque_gg": ("N m", "gravity-gradient torque, body axes"),
    "torque_mag": ("N m", "magnetic torque (rods and residual moment), body axes"),
    "torque_srp": ("N m", "solar-radiation-pressure torque, body axes (zero unless switched on)"),
    "torque_aero": ("N m", "aerodynamic torque, body axes (zero unless switched on)"),
    "field_body": ("nT", "geomagnetic field, body axes"),
    "field_orbital": ("nT", "geomagnetic field, orbital axes (x: R zenith, y: P along-track, z: Q normal)"),
    "latitude": ("deg", "geodetic latitude"),
    "longitude": ("deg", "longitude"),
    "altitude": ("km", "altitude above the WGS-84 ellipsoid"),
    "magnet_field_angle": ("deg", "angle between the fixed magnetic moment and the geomagnetic "
                           "field (0: along it); NaN without a fixed moment"),
    "kinetic_energy": ("J", "rotational kinetic energy (inertial rates)"),
    "magnetic_work": ("J", "magnetic work relative to the orbiting frame since t = 0"),
    "overflow_count": ("1", "reversal-stack overflows of each rod so far"),
    "beyond_tip_count": ("1", "accepted steps at or beyond the major-loop tip, each rod"),
    "quaternion": ("1", "attitude quaternion taking ECI components to body components (s, x, y, z)"),
    "position_eci": ("m", "position in ECI (x to the vernal equinox, z to the north pole)"),
    "velocity_eci": ("m/s", "velocity in ECI"),
    "sun_body": ("1", "unit vector from the satellite to the Sun, body axes (hystjax.sun)"),
    "shadow_fraction": ("1", "fraction of the Sun's disc not hidden by the Earth (1: sunlit, 0: umbra)"),
    "density": ("kg/m^3", "the air's mass density at the configured solar activity (hystjax.atmosphere)"),
}


def simulate(params: SimParams, config: SimConfig, state: SimState, num_saves: int, num_valid=None,
             *, start_time=None):
    """Run ``num_saves * config.steps_per_save`` steps from ``state``.

    Returns ``(final_state, observations)``; each observation array has a leading axis of
    length ``num_saves`` (the state after each block of ``steps_per_save`` steps). The inner
    block is checkpointed: reverse-mode memory grows with ``num_saves``, not with steps.
    Pure and traceable (``num_saves`` static): jit it, vmap it over initial states or params.

    ``num_valid`` (optional, may be traced): only the first ``num_valid`` steps advance the
    state; later ones repeat it. A driver runs chunks of one compiled length this way and ends a
    run on any step, not only at the end of a block: the observation of a block that is cut
    short is the state after its last valid step.

    ``start_time`` (optional, s): the time of ``state``, given as a number outside the state.
    Members of a vmapped batch that start at the same time and share the orbit pass it
    unbatched; the environment (a function of time only) is then computed once per block for
    all of them instead of once per member (see :func:`advance`'s ``clock``).
    """
    from . import integrate  # the driver sits on top of this module's step

    plan = integrate.Plan(num_saves, 1, "block")
    final, outputs, _ = integrate.run(params, config, state, plan, observe, integrate.Stack(1),
                                      num_valid=num_valid, start_time=start_time)
    return final, outputs
