"""Test helpers shared across the suite: the presets built once, pytree comparison."""

from __future__ import annotations

import functools

import jax
import numpy as np

from hystjax import presets


@functools.cache
def scenario(name: str) -> presets.Scenario:
    """The preset ``name`` as :func:`hystjax.presets.build` makes it, built on first use and then
    shared by every test of the session (its arrays are immutable). The conftest fixtures
    ``nwl`` and ``quetzal1`` return these."""
    return presets.build(presets.get(name))


def assert_tree_allclose(actual, desired, *, rtol: float = 0.0, atol: float = 0.0,
                         atol_of_max: float = 0.0, exact: bool = False) -> None:
    """Two pytrees have the same structure and every pair of leaves agrees: bit for bit with
    ``exact``, else within ``rtol`` relative plus an absolute tolerance of ``atol`` and
    ``atol_of_max`` times the largest magnitude of the desired leaf (for leaves whose small
    entries are rounding noise on a large scale). The message names the leaf's path."""
    a_leaves, a_def = jax.tree_util.tree_flatten_with_path(actual)
    d_leaves, d_def = jax.tree_util.tree_flatten_with_path(desired)
    assert a_def == d_def, f"tree structures differ: {a_def} vs {d_def}"
    for (path, a), (_, d) in zip(a_leaves, d_leaves, strict=True):
        a, d = np.asarray(a), np.asarray(d)
        where = jax.tree_util.keystr(path) or "leaf"
        if exact:
            np.testing.assert_array_equal(a, d, err_msg=where)
            continue
        scale = float(np.max(np.abs(d))) if d.size else 0.0
        np.testing.assert_allclose(a, d, rtol=rtol, atol=atol + atol_of_max * scale, err_msg=where)
