"""Optimiser plumbing shared by the joint fit (:mod:`fitting.joint`), the rod-model fits
(:mod:`fitting.models`) and the calibration (:mod:`fitting.calibrate`)."""

from __future__ import annotations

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


class HostObjective:
    """A scalar objective of one float64 vector (n,), evaluated on the host by a compiled
    value-and-gradient program and wrapped for optax as ``fn`` (``jax.pure_callback`` with a
    ``jax.custom_vjp`` whose gradient is the program's). An optimiser's jitted step then holds
    only the callback, so the objective is compiled once, in its own program, however many
    times the step's line search evaluates it (inlined, optax's zoom line search compiles it
    into each of its loops: 19 s for the joint fit's step against 5 s for its objective).
    ``host(u) -> (value, gradient)`` (numpy) remembers the last few points, so a value and the
    gradient at the same point cost one evaluation."""

    def __init__(self, value_and_grad: Callable, n: int):
        self._vg = value_and_grad
        self._memo: dict = {}
        spec = jax.ShapeDtypeStruct((), jnp.float64)
        gspec = jax.ShapeDtypeStruct((n,), jnp.float64)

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

        @jax.custom_vjp
        def fn(u):
            return jax.pure_callback(lambda x: host(x)[0], spec, u)

        def fwd(u):
            v, g = jax.pure_callback(host, (spec, gspec), u)
            return v, g

        def bwd(g, ct):
            return (g * ct,)

        fn.defvjp(fwd, bwd)
        self.fn = fn


def lbfgs_stepper(objective: Callable) -> tuple[Callable, Callable]:
    """``(init, step)`` for optax L-BFGS (with its zoom line search) on a scalar ``objective``
    of one array: ``init(x) -> state``; ``step(x, state) -> (x_new, state, value at x)``,
    jitted, reusing the value and gradient the line search stored in the state."""
    opt = optax.lbfgs()
    value_and_grad = optax.value_and_grad_from_state(objective)

    @jax.jit
    def step(x, state):
        value, g = value_and_grad(x, state=state)
        updates, state = opt.update(g, state, x, value=value, grad=g, value_fn=objective)
        return optax.apply_updates(x, updates), state, value

    return lambda x: strongly_typed(opt.init(x)), step
