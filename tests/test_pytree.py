"""hystjax's pytree dataclasses: a tree's structure names its class, so that JAX's caches of
compiled programs never hand one class's program to another."""

import dataclasses

import jax
import jax.numpy as jnp
import pytest

from hystjax import _pytree, sgp4

ISS = ("1 25544U 98067A   20119.50000000  .00001264  00000-0  30780-4 0  9993",
       "2 25544  51.6445 190.2093 0001363 264.4587  95.6274 15.49349755224384")


@_pytree.dataclass
class _Left:
    a: jax.Array
    b: jax.Array
    how: str = _pytree.static_field(default="same")


@_pytree.dataclass
class _Right:
    a: jax.Array
    b: jax.Array
    how: str = _pytree.static_field(default="same")


def _structures():
    elements = sgp4.parse_tle(*ISS)
    return {"Orbit": elements.kepler(), "sgp4.Elements": elements,
            "_Left": _Left(jnp.zeros(3), 1.0), "_Right": _Right(jnp.zeros(3), 1.0)}


def test_two_classes_of_the_same_leaves_have_unequal_structures():
    """Python's rule for dict keys: equal objects have equal hashes. A Keplerian orbit and an
    SGP4 element set both have eight scalar leaves; their structures must differ, and differ
    consistently with their hashes, or a cache keyed on the structure can return the other's
    program (jaxlib 0.10's register_dataclass nodes compare equal across classes)."""
    trees = _structures()
    for name, tree in trees.items():
        for other_name, other in trees.items():
            s, t = jax.tree_util.tree_structure(tree), jax.tree_util.tree_structure(other)
            assert (s == t) == (name == other_name), (name, other_name)
            if s == t:
                assert hash(s) == hash(t)


def test_static_fields_are_structure_and_the_rest_are_leaves():
    left = _Left(jnp.arange(3.0), 2.0, how="one")
    leaves, treedef = jax.tree_util.tree_flatten(left)
    assert [leaf.tolist() if hasattr(leaf, "tolist") else leaf for leaf in leaves] == [[0.0, 1.0, 2.0], 2.0]
    assert treedef != jax.tree_util.tree_structure(_Left(jnp.arange(3.0), 2.0, how="two"))
    back = jax.tree_util.tree_unflatten(treedef, [jnp.ones(3), 5.0])
    assert isinstance(back, _Left) and back.how == "one" and back.b == 5.0
    paths = [jax.tree_util.keystr(p) for p, _ in jax.tree_util.tree_flatten_with_path(left)[0]]
    assert paths == [".a", ".b"]
    doubled = jax.jit(lambda t: jax.tree_util.tree_map(lambda x: 2 * x, t))(left)
    assert isinstance(doubled, _Left) and doubled.how == "one" and float(doubled.b) == 4.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        left.a = 1.0
