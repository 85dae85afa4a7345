"""Optimiser plumbing shared by the joint fit (:mod:`fitting.joint`) and the calibration
(:mod:`fitting.calibrate`)."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import optax


def strongly_typed(tree):
    """``tree`` with every leaf a strongly typed array of its dtype. optax's initial L-BFGS
    state holds weakly typed scalars (its line-search information), which a step returns
    strongly typed; a jitted step given the initial state would otherwise compile a second
    program for the first step."""
    return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=jnp.result_type(x)), tree)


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
