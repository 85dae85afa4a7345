"""One sweep member: what it draws from the seed and how it runs, reduced on the fly.

Member ``i`` of a sweep with seed ``s`` draws each field from ``fold_in(fold_in(key(s), i),
FIELD_ID)`` (:data:`~hystjax.sweep.distributions.FIELDS`), in aligned blocks of
:data:`DRAW_BLOCK` members, so its numbers depend only on the seed, ``i`` and that field's
distribution. :func:`simulate_member` runs it (pure; vmap it over the draws) and keeps only
:data:`MEMBER_FIELDS`: per-orbit envelopes, settling times and health counters, nothing of the
trajectory. Units as the names say: s, deg, deg/s, A m^2, days.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import _pytree, attitude, integrate, overrides, sgp4, simulator
from .. import orbit as orbit_mod
from ..simulator import SimConfig, SimParams, SimState
from .distributions import FIELDS, AttitudeDist, sample_so3, sample_vertical
from .settling import settle_init, settle_update
from .spec import Base, SweepSpec, _Static

#: Members drawn together in one compiled shape; a member's draws never depend on the chunking.
DRAW_BLOCK = 256

_DEG = math.pi / 180.0


# ------------------------------------------------------------------------------------------------
# Draws


@_pytree.dataclass
class Draws:
    """What one member (or, with a leading axis, many) starts from.

    Attributes:
        member: int64 member index.
        q_bo: (4,) initial attitude, unit quaternion taking orbital components to body
            components (scalar first), at t = 0.
        rates_deg_s: (3,) body rates relative to the orbital frame, body axes, deg/s.
        inertia_scale: (3,) factors on I_xx, I_yy, I_zz (I' = D I D, D = diag(sqrt(scale))).
        rod_moment_scale: factor on every rod's moment per gauss.
        flux_stretch: F, factor on the table's B axis and B tip.
        field_stretch: S, factor on the table's H axis and H tip.
        residual_moment_A_m2: (3,) fixed moment, body axes, A m^2.
        epoch_offset_days: added to the orbit's epoch, days.

    All but the first three are the :class:`hystjax.overrides.Overrides` of the member
    (:meth:`overrides`), in the vocabulary of :data:`hystjax.overrides.NAMES`.
    """

    member: jax.Array
    q_bo: jax.Array
    rates_deg_s: jax.Array
    inertia_scale: jax.Array
    rod_moment_scale: jax.Array
    flux_stretch: jax.Array
    field_stretch: jax.Array
    residual_moment_A_m2: jax.Array
    epoch_offset_days: jax.Array

    def overrides(self, varied=None) -> overrides.Overrides:
        """The member's changes to the base parameters. ``varied``: the names a sweep varies
        (:data:`~hystjax.sweep.distributions.FIELDS`); the fields of the names it does not vary
        are left None, so that under ``vmap`` they stay the base's, shared by every member.
        None: every field."""
        fields = {"rod_moment_scale": self.rod_moment_scale, "flux_stretch": self.flux_stretch,
                  "field_stretch": self.field_stretch,
                  "residual_moment_A_m2": self.residual_moment_A_m2,
                  "inertia_scale": self.inertia_scale, "epoch_offset_days": self.epoch_offset_days}
        if varied is not None:  # the Overrides fields the varied names address (NAMES)
            touched = {overrides.NAMES[n].field for n in varied if n in overrides.NAMES}
            fields = {k: v for k, v in fields.items() if k in touched}
        return overrides.Overrides(**fields)


def _draw_one(spec_vary, defaults, seed_key, member):
    """The draws of one member (traceable in ``member``)."""
    key = jax.random.fold_in(seed_key, member)
    sub = {name: jax.random.fold_in(key, fid) for name, fid in FIELDS.items()}

    def scalar(name, default):
        d = spec_vary.get(name)
        return jnp.asarray(default, float) if d is None else d.sample(sub[name]).astype(float)

    att = spec_vary.get("attitude", AttitudeDist("so3"))
    if att.kind == "so3":
        q = sample_so3(sub["attitude"])
    elif att.kind == "vertical":
        q = sample_vertical(sub["attitude"], att.spread_deg)
    else:
        rpy = [scalar(f"{a}_deg", defaults[a]) * _DEG for a in ("roll", "pitch", "yaw")]
        q = attitude.quat_from_dcm(attitude.rpy_dcm(*rpy))
    rates = jnp.asarray(defaults["rates_deg_s"], float)
    if "rates_deg_s" in spec_vary:
        rates = spec_vary["rates_deg_s"].sample(sub["rates_deg_s"], (3,)).astype(float)
    rates = jnp.stack(
        [
            scalar(f"rate_{a}_deg_s", rates[i]) if f"rate_{a}_deg_s" in spec_vary else rates[i]
            for i, a in enumerate("xyz")
        ]
    )
    inertia = jnp.stack([scalar(f"inertia_{a}{a}_scale", 1.0) for a in "xyz"])
    residual = jnp.stack(
        [scalar(f"residual_moment_{a}_A_m2", defaults["residual"][i]) for i, a in enumerate("xyz")]
    )
    return Draws(
        member=member,
        q_bo=q,
        rates_deg_s=rates,
        inertia_scale=inertia,
        rod_moment_scale=scalar("rod_moment_scale", 1.0),
        flux_stretch=scalar("flux_stretch", 1.0),
        field_stretch=scalar("field_stretch", 1.0),
        residual_moment_A_m2=residual,
        epoch_offset_days=scalar("epoch_offset_days", 0.0),
    )


_draw_block_cache: dict = {}
_block_memo: dict = {}


def _draw_block_fn(vary_items, defaults_items):
    key = (vary_items, defaults_items)
    fn = _draw_block_cache.get(key)
    if fn is None:
        vary, defaults = dict(vary_items), {k: v for k, v in defaults_items}

        def block(seed, start):
            seed_key = jax.random.key(seed)
            members = start + jnp.arange(DRAW_BLOCK, dtype=jnp.uint32)
            return jax.vmap(lambda m: _draw_one(vary, defaults, seed_key, m))(members)

        fn = _draw_block_cache[key] = jax.jit(block)
    return fn


def _defaults(spec: SweepSpec):
    ini, sc = spec.preset["initial"], spec.preset["spacecraft"]
    return (
        ("roll", float(ini["roll_deg"])),
        ("pitch", float(ini["pitch_deg"])),
        ("yaw", float(ini["yaw_deg"])),
        ("rates_deg_s", tuple(float(x) for x in ini["rates_orbital_deg_s"])),
        ("residual", tuple(float(x) for x in sc["residual_moment_A_m2"])),
    )


def draw(spec: SweepSpec, members) -> Draws:
    """The draws of the given member indices (numpy arrays with a leading member axis),
    bit-identical however the indices are grouped (computed in aligned blocks of
    :data:`DRAW_BLOCK`)."""
    members = np.asarray(members, np.int64).reshape(-1)
    if members.size and (members.min() < 0 or members.max() >= 2**32 - DRAW_BLOCK):
        raise ValueError(
            f"member indices must be in [0, 2**32 - {DRAW_BLOCK}), "
            f"got {members.min()}..{members.max()}"
        )
    if not members.size:
        raise ValueError("draw: no member indices")
    fn = _draw_block_fn(tuple(sorted(spec.vary.items())), _defaults(spec))
    ids = np.unique(members // DRAW_BLOCK)
    blocks = []
    for b in ids:
        memo = (fn, spec.seed, int(b))
        if memo not in _block_memo:
            if len(_block_memo) >= 8:
                _block_memo.pop(next(iter(_block_memo)))
            out = fn(np.uint32(spec.seed), np.uint32(b * DRAW_BLOCK))
            _block_memo[memo] = jax.tree_util.tree_map(np.asarray, out)
        blocks.append(_block_memo[memo])
    pos = np.searchsorted(ids, members // DRAW_BLOCK) * DRAW_BLOCK + members % DRAW_BLOCK
    stacked = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs)[pos], *blocks)
    return dataclasses.replace(stacked, member=members)


# ------------------------------------------------------------------------------------------------
# One member, reduced on the fly


def member_params(base: SimParams, d: Draws, *, shared_orbit: bool = False,
                  varied=None) -> SimParams:
    """The member's parameters: :func:`hystjax.overrides.apply` of its draws
    (:meth:`Draws.overrides`, with ``varied``) to the base (the base's orbit itself with
    ``shared_orbit``, when the epoch is not drawn)."""
    o = d.overrides(varied)
    if shared_orbit:
        o = dataclasses.replace(o, epoch_offset_days=None)
    return overrides.apply(base, o)


def member_initial_state(params: SimParams, config: SimConfig, d: Draws) -> SimState:
    """The member's state at t = 0 (:func:`hystjax.simulator.initial_state` from its draws)."""
    return simulator.initial_state(params, config, q_orbital=d.q_bo,
                                   rates_orbital=d.rates_deg_s * _DEG)


def off_vertical_deg(params: SimParams, state: SimState):
    """Angle between the boom (+X) and the local vertical (zenith), deg, in [0, 180]."""
    if isinstance(params.orbit, sgp4.Elements):  # an element set: its SGP4 position
        r, _ = sgp4.position_velocity(sgp4.initialize(params.orbit), state.t)
    else:
        r, _ = orbit_mod.state_eci(params.orbit, state.t)
    boom = attitude.dcm(state.q)[0]  # body X in ECI components
    cross = jnp.cross(boom, r)
    sq = jnp.sum(cross**2)
    ok = sq > 0
    sin = jnp.where(ok, jnp.sqrt(jnp.where(ok, sq, 1.0)), 0.0)  # double where: finite gradients
    return jnp.rad2deg(jnp.arctan2(sin, jnp.dot(boom, r)))


def _rate_deg_s(state: SimState):
    w = jnp.rad2deg(state.omega)
    sq = jnp.sum(w**2)
    ok = sq > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, sq, 1.0)), 0.0), jnp.abs(w)


class _MemberReducer:
    """What a sweep member keeps of its samples (:func:`hystjax.integrate.run`): per orbit the
    largest and smallest off-vertical angle and the largest rates (reset at each orbit's end),
    and over the run the deepest stack and the two settling accumulators (thresholds in deg and
    deg/s, window the orbit period in s)."""

    def __init__(self, threshold_deg, rate_threshold_deg_s, period_s, dtype):
        self._thr_a, self._thr_r, self._period = threshold_deg, rate_threshold_deg_s, period_s
        ninf, pinf = jnp.asarray(-jnp.inf, dtype), jnp.asarray(jnp.inf, dtype)
        self._fresh = {"max_ang": ninf, "min_ang": pinf, "max_rate": ninf,
                       "max_axes": jnp.full(3, ninf)}
        self._dtype = dtype

    def start(self, first):
        """The accumulator with the sample at the initial state folded in."""
        acc = dict(self._fresh, depth=first["depth"], settle_a=settle_init(self._dtype),
                   settle_r=settle_init(self._dtype))
        return self.update(acc, first)

    def init(self, shapes):
        raise TypeError("a sweep member's accumulator starts from its initial sample (start)")

    def update(self, acc, x):
        return {
            "max_ang": jnp.maximum(acc["max_ang"], x["ang"]),
            "min_ang": jnp.minimum(acc["min_ang"], x["ang"]),
            "max_rate": jnp.maximum(acc["max_rate"], x["rate"]),
            "max_axes": jnp.maximum(acc["max_axes"], x["axes"]),
            "depth": jnp.maximum(acc["depth"], x["depth"]),
            "settle_a": settle_update(acc["settle_a"], x["t"], x["ang"], self._thr_a, self._period),
            "settle_r": settle_update(acc["settle_r"], x["t"], x["rate"], self._thr_r, self._period),
        }

    def emit(self, acc):
        out = (acc["max_ang"], acc["min_ang"], acc["max_rate"], acc["max_axes"])
        return dict(acc, **self._fresh), out


def simulate_member(base: Base, static: _Static, d: Draws) -> dict:
    """Run one member for ``static.orbits`` whole orbits and ``static.tail_blocks`` more blocks
    and reduce its samples to :data:`MEMBER_FIELDS` (pure; vmap it over ``d``). The tail's
    samples feed the settling tests, the stack depth and the health counters; the per-orbit
    envelopes and the ``final_*`` results cover the whole orbits only."""
    config = static.config
    params = member_params(base.params, d, shared_orbit=static.shared_orbit, varied=static.varied)
    state = member_initial_state(params, config, d)
    period, thr_a, thr_r = base.period_s, base.angle_threshold_deg, base.rate_threshold_deg_s

    dtype = state.t.dtype
    reducer = _MemberReducer(thr_a, thr_r, period, dtype)

    def sample(params, config, s):
        rate, axes = _rate_deg_s(s)
        return {"ang": off_vertical_deg(params, s), "rate": rate, "axes": axes,
                "depth": s.rods.depth, "t": s.t}

    first = sample(params, config, state)
    acc0 = reducer.start(first)  # the initial sample belongs to the first orbit
    start = jnp.zeros((), dtype) if static.shared_orbit else None  # one clock for all members
    orbits = integrate.Plan(static.orbits, static.blocks_per_orbit, "block")
    whole, (env_max, env_min, env_rate, env_axes), acc = integrate.run(
        params, config, state, orbits, sample, reducer, acc=acc0, start_time=start)
    final = whole
    if static.tail_blocks:  # the blocks after the last whole orbit: settling and depth only
        tail = integrate.Plan(1, static.tail_blocks, "block")
        final, _, acc = integrate.run(
            params, config, whole, tail, sample, reducer, acc=acc,
            first_block=static.orbits * static.blocks_per_orbit, start_time=start)
    finite = jnp.all(
        jnp.stack(
            [
                jnp.all(jnp.isfinite(x))
                for x in (final.q, final.omega, *jax.tree_util.tree_leaves(final.rods))
            ]
        )
    )
    settle_a, settle_r = acc["settle_a"].settle, acc["settle_r"].settle
    inverted = env_min[-1] >= 180.0 - thr_a
    return {
        "settling_time_s": settle_a,
        "settling_time_orbits": settle_a / period,
        "rate_settling_time_s": settle_r,
        "rate_settling_time_orbits": settle_r / period,
        "final_amplitude_deg": env_max[-1],
        "final_min_off_vertical_deg": env_min[-1],
        "final_amplitude_about_captured_deg": jnp.where(inverted, 180.0 - env_min[-1], env_max[-1]),
        "inverted": inverted,
        "final_rate_deg_s": env_rate[-1],
        "envelope_max_off_vertical_deg": env_max,
        "envelope_min_off_vertical_deg": env_min,
        "envelope_max_rate_deg_s": env_rate,
        "envelope_max_axis_rate_deg_s": env_axes,
        "initial_off_vertical_deg": first["ang"],
        "initial_rate_deg_s": first["rate"],
        "overflow_count": final.rods.overflow_count,
        "beyond_tip_count": final.rods.beyond_tip_count,
        "max_stack_depth": acc["depth"],
        "nonfinite": ~finite,
    }


#: Name -> (unit, description) of every per-member result (also the draws, from :class:`Draws`).
MEMBER_FIELDS = {
    "member": ("1", "member index"),
    "settling_time_s": (
        "s",
        (
            "first time the off-vertical angle stays below the threshold for a "
            "whole orbit; inf if never within the run (a partial last orbit included)"
        ),
    ),
    "settling_time_orbits": ("orbits", "the same in orbit periods"),
    "rate_settling_time_s": (
        "s",
        (
            "first time |omega| stays below the rate threshold for a whole orbit; inf if never "
            "within the run (a partial last orbit included)"
        ),
    ),
    "rate_settling_time_orbits": ("orbits", "the same in orbit periods"),
    "final_amplitude_deg": ("deg", "max off-vertical angle over the last whole orbit"),
    "final_min_off_vertical_deg": ("deg", "min off-vertical angle over the last whole orbit"),
    "final_amplitude_about_captured_deg": (
        "deg",
        "max distance from the captured vertical (upright or inverted) over the last whole orbit",
    ),
    "inverted": (
        "bool",
        "boom captured upside-down: off-vertical >= 180 - threshold over the last whole orbit",
    ),
    "final_rate_deg_s": ("deg/s", "max |omega| (inertial body rate) over the last whole orbit"),
    "envelope_max_off_vertical_deg": (
        "deg",
        "(whole orbits,) max off-vertical angle in each whole orbit (a partial one has none)",
    ),
    "envelope_min_off_vertical_deg": (
        "deg",
        "(whole orbits,) min off-vertical angle in each whole orbit",
    ),
    "envelope_max_rate_deg_s": ("deg/s", "(whole orbits,) max |omega| in each whole orbit"),
    "envelope_max_axis_rate_deg_s": (
        "deg/s",
        "(whole orbits, 3) max |omega_x|, |omega_y|, |omega_z| in each whole orbit",
    ),
    "initial_off_vertical_deg": ("deg", "off-vertical angle at release"),
    "initial_rate_deg_s": ("deg/s", "|omega| (inertial) at release"),
    "overflow_count": ("1", "(rods,) reversal-stack overflows of each rod"),
    "beyond_tip_count": ("1", "(rods,) accepted steps at or beyond the major-loop tip, each rod"),
    "max_stack_depth": ("1", "(rods,) deepest reversal stack of each rod, at the block ends"),
    "nonfinite": ("bool", "the state became NaN or inf"),
    "q_bo": ("1", "(4,) initial attitude quaternion, orbital -> body, scalar first"),
    "rates_deg_s": ("deg/s", "(3,) initial body rates relative to the orbital frame"),
    "inertia_scale": ("1", "(3,) factors on I_xx, I_yy, I_zz"),
    "rod_moment_scale": ("1", "factor on the rods' moment per gauss"),
    "flux_stretch": ("1", "F, factor on the table's B axis and B tip"),
    "field_stretch": ("1", "S, factor on the table's H axis and H tip"),
    "residual_moment_A_m2": ("A m^2", "(3,) fixed moment, body axes"),
    "epoch_offset_days": ("days", "offset of the orbit's epoch"),
}
