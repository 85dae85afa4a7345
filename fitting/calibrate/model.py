"""The model: the simulated per-interval envelope of a run, for given parameter values.

A run of :mod:`hystjax.simulator` from the initial state is cut into equal intervals of
``interval_s`` seconds starting at t = 0; the observable of interval i is, per axis, the largest
|omega| (deg/s, inertial body rates, ``quantity="rates"``) or the largest angle between the boom
and the local vertical (deg, ``quantity="off_vertical"``), sampled every
``SimConfig.steps_per_save`` steps. It is computed on the fly by
:func:`hystjax.longrun.envelope` (two-level checkpointing), so a week-long run costs a few MB of
reverse-mode memory. Observed intervals may have gaps; unobserved intervals are simulated and
ignored. The compiled program of :func:`simulated_envelope` is kept (the last few), so another
call with other values does not compile again.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from hystjax import longrun
from hystjax.simulator import SimConfig, SimParams, initial_state

from .._programs import _cached_program, _fingerprint
from .observations import Observations
from .parameters import apply_parameters


@dataclasses.dataclass(frozen=True)
class Setup:
    """Static settings of a calibration (hashable: the compiled programs depend on them).

    Attributes:
        config: the simulator settings; ``steps_per_save`` is the sampling interval in steps.
        plan: the long-run layout: one segment per interval.
        quantity: ``"rates"`` or ``"off_vertical"``.
    """

    config: SimConfig
    plan: longrun.Plan
    quantity: str


def make_setup(config: SimConfig, observations: Observations, *, sample_s: float = 5.0,
               checkpoint: str = "two-level") -> Setup:
    """A :class:`Setup` for ``observations``: ``steps_per_save`` is the largest divisor of the
    interval's step count with a sampling interval of at most ``sample_s`` seconds.

    Raises:
        ValueError: the interval is not a whole number of steps of ``config.dt``.
    """
    n = observations.interval_s / config.dt
    steps = round(n)
    if steps < 1 or abs(n - steps) > 1e-9 * max(n, 1.0):
        raise ValueError(f"the interval {observations.interval_s:g} s is not a whole number of steps "
                         f"of dt = {config.dt:g} s")
    if not sample_s > 0:
        raise ValueError(f"sample_s must be positive, got {sample_s!r}")
    k = max([d for d in range(1, steps + 1) if steps % d == 0 and d * config.dt <= sample_s] or [1])
    cfg = dataclasses.replace(config, steps_per_save=k)
    return Setup(cfg, longrun.Plan(observations.num_segments, steps // k, checkpoint), observations.quantity)


def predict(values: Mapping[str, jax.Array], base: SimParams, initial: Mapping, setup: Setup,
            segments) -> jax.Array:
    """The simulated envelope of the intervals ``segments`` ((M,) ints) with the parameter
    ``values`` (physical units) applied to ``base``: (M, 3) deg/s or (M, 1) deg. ``initial``
    holds the keyword arguments of :func:`hystjax.simulator.initial_state` (rad, rad/s).
    Traceable; differentiable in ``values`` (and ``base``)."""
    params = apply_parameters(base, values)
    state = initial_state(params, setup.config, **initial)
    _, env = longrun.envelope(params, setup.config, state, setup.plan, setup.quantity)
    return env.reshape(env.shape[0], -1)[jnp.asarray(segments)]


def simulated_envelope(values: Mapping[str, float], base: SimParams, config: SimConfig,
                       initial: Mapping, quantity: str, interval_s: float, intervals: int, *,
                       sample_s: float = 5.0) -> np.ndarray:
    """The simulated envelope of every interval 0 .. ``intervals`` - 1 with the parameter
    ``values`` (physical units, :data:`PARAMETERS`) applied to ``base``: (intervals, 3) deg/s
    for ``quantity="rates"``, (intervals, 1) deg for ``"off_vertical"``.

    Args:
        values: parameter values, e.g. ``{"rod_moment_scale": 0.7}`` (may be empty).
        base: the simulation parameters.
        config: simulator settings (``dt`` in s; ``steps_per_save`` is replaced as in
            :func:`make_setup`).
        initial: keyword arguments of :func:`hystjax.simulator.initial_state` (rad, rad/s).
        quantity: ``"rates"`` or ``"off_vertical"``.
        interval_s: interval length, s (a whole number of steps of ``config.dt``).
        intervals: how many intervals to simulate from t = 0.
        sample_s: sampling interval of the envelope, s.

    The compiled program is kept: another call with the same layout, ``base``, ``initial`` and
    parameter names, whatever the values, runs it again without compiling.
    """
    q = 3 if quantity == "rates" else 1
    count = int(intervals)
    layout = Observations(quantity, float(interval_s), np.arange(count), np.ones((count, q)))
    setup = make_setup(config, layout, sample_s=sample_s)
    initial = dict(initial)
    values = {k: float(v) for k, v in values.items()}
    key = ("envelope", setup, tuple(values), _fingerprint(base, initial))
    program = _cached_program(key, lambda: jax.jit(
        lambda v: predict(v, base, initial, setup, layout.segment)))
    return np.asarray(program(values))
