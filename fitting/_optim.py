"""Optimiser plumbing shared by the joint fit (:mod:`fitting.joint`), the rod-model fits
(:mod:`fitting.models`) and the calibration (:mod:`fitting.calibrate`)."""

from __future__ import annotations

import itertools
import weakref
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax


def strongly_typed(tree):
    """``tree`` with every leaf a strongly typed array of its dtype. optax's initial L-BFGS
    state holds weakly typed scalars (its line-search information), which a step returns
    strongly typed; a jitted step given the initial state would otherwise compile a second
    program for the first step."""
    return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=jnp.result_type(x)), tree)


#: The objectives alive, by key: the shared programs below find an objective's host function
#: here from the key they are given as an argument.
_LIVE: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
_KEYS = itertools.count()


class HostObjective:
    """A scalar objective of one float64 vector (n,), evaluated on the host by a compiled
    value-and-gradient program and wrapped for optax as ``fn`` (``jax.pure_callback`` with a
    ``jax.custom_vjp`` whose gradient is the program's). An optimiser's jitted step then holds
    only the callback, so the objective is compiled once, in its own program, however many
    times the step's line search evaluates it (inlined, optax's zoom line search compiles it
    into each of its loops: 19 s for the joint fit's step against 5 s for its objective).
    ``host(u) -> (value, gradient)`` (numpy) remembers the last few points, so a value and the
    gradient at the same point cost one evaluation.

    The callback finds the objective by ``key``, a number passed to the compiled program as an
    argument, so one program of :func:`lbfgs_stepper` serves every objective of the same size
    (the folds of a cross-validation, the models of a comparison, repeated calibrations)."""

    def __init__(self, value_and_grad: Callable, n: int):
        self._vg = value_and_grad
        self._memo: dict = {}
        self.n = int(n)
        self.key = next(_KEYS)
        _LIVE[self.key] = self

        def host(u):
            key = np.asarray(u, np.float64).tobytes()
            if key not in self._memo:
                # callbacks run with the default device set; clear it so that the compiled
                # program of the caller's context is reused, not compiled again
                with jax.default_device(None):
                    v, g = self._vg(np.asarray(u, np.float64))
                if len(self._memo) > 8:
                    self._memo.clear()
                self._memo[key] = (np.float64(v), np.asarray(g, np.float64))
            return self._memo[key]

        self.host = host
        self.fn = lambda u: _keyed(u, jnp.float64(self.key))


def _host_of(key):
    return _LIVE[int(key)].host


@jax.custom_vjp
def _keyed(u, key):
    """The value of the objective ``key`` (:class:`HostObjective`) at u, through a callback."""
    return jax.pure_callback(lambda x, k: _host_of(k)(x)[0],
                             jax.ShapeDtypeStruct((), jnp.float64), u, key)


def _keyed_fwd(u, key):
    v, g = jax.pure_callback(lambda x, k: _host_of(k)(x),
                             (jax.ShapeDtypeStruct((), jnp.float64),
                              jax.ShapeDtypeStruct(u.shape, jnp.float64)), u, key)
    return v, (g, key)


def _keyed_bwd(res, ct):
    g, key = res
    return g * ct, jnp.zeros_like(key)


_keyed.defvjp(_keyed_fwd, _keyed_bwd)

_LBFGS = optax.lbfgs()


@jax.jit
def _lbfgs_step(x, state, key):
    def objective(u):
        return _keyed(u, key)

    value, g = optax.value_and_grad_from_state(objective)(x, state=state)
    updates, state = _LBFGS.update(g, state, x, value=value, grad=g, value_fn=objective)
    return optax.apply_updates(x, updates), state, value


def lbfgs_stepper(objective: HostObjective) -> tuple[Callable, Callable]:
    """``(init, step)`` for optax L-BFGS (with its zoom line search) on a :class:`HostObjective`:
    ``init(x) -> state``; ``step(x, state) -> (x_new, state, value at x)``, reusing the value and
    gradient the line search stored in the state. The step is one compiled program for every
    objective of the same size; the objective's key selects it."""
    key = jnp.float64(objective.key)

    def step(x, state):
        return _lbfgs_step(x, state, key)

    step.objective = objective  # alive (and found in _LIVE) while its step is
    return lambda x: strongly_typed(_LBFGS.init(x)), step
