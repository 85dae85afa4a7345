"""fitting._optim: an objective evaluated on the host through a callback, minimised by one
compiled L-BFGS step shared by every objective of the same size."""

import jax
import jax.numpy as jnp
import numpy as np
from helpers import CompileCounter

from fitting._optim import HostObjective, lbfgs_stepper

SCALES = np.array([1.0, 4.0, 9.0])


def _quadratic(centre):
    """0.5 sum(s (u - c)^2) with its gradient, on the host (numpy): minimum 0 at u = c."""
    centre = np.asarray(centre, float)

    def value_and_grad(u):
        d = u - centre
        return 0.5 * float(np.sum(SCALES * d * d)), SCALES * d

    return HostObjective(value_and_grad, centre.size)


def _minimise(objective, steps=12):
    init, step = lbfgs_stepper(objective)
    x = jnp.zeros(objective.n)
    state = init(x)
    for _ in range(steps):
        x, state, _ = step(x, state)
    return np.asarray(x)


def test_each_objective_is_minimised_to_its_own_minimum_by_one_shared_step():
    first, second = _quadratic([1.0, -2.0, 0.5]), _quadratic([-3.0, 0.25, 2.0])
    np.testing.assert_allclose(_minimise(first), [1.0, -2.0, 0.5], atol=1e-8)
    with CompileCounter() as compiles:
        found = _minimise(second)
    assert compiles.count == 0  # the step compiled for the first objective serves the second
    np.testing.assert_allclose(found, [-3.0, 0.25, 2.0], atol=1e-8)


def test_the_wrapped_objective_has_the_hosts_value_and_gradient_under_jit():
    objective = _quadratic([1.0, -2.0, 0.5])
    u = jnp.array([0.5, 0.5, 0.5])
    value, grad = jax.jit(jax.value_and_grad(objective.fn))(u)
    d = np.asarray(u) - [1.0, -2.0, 0.5]
    assert float(value) == 0.5 * float(np.sum(SCALES * d * d))
    np.testing.assert_array_equal(np.asarray(grad), SCALES * d)
