"""Pytree dataclasses: frozen dataclasses whose fields are pytree children (arrays to trace,
differentiate and vmap over), except the fields marked static (hashable settings, part of the
tree's structure)."""

from __future__ import annotations

import dataclasses

import jax


def static_field(**kwargs):
    """A field of a :func:`dataclass` that is a static setting: hashable, never traced, and a
    change of it is a new tree structure (a recompilation under ``jit``)."""
    metadata = {**kwargs.pop("metadata", {}), "static": True}
    return dataclasses.field(metadata=metadata, **kwargs)


def dataclass(cls):
    """``cls`` as a frozen dataclass registered as a pytree: its fields are the children, in
    order, except those made with :func:`static_field`, which are the node's auxiliary data.

    The class is registered as a custom node (``register_pytree_with_keys``) rather than with
    ``jax.tree_util.register_dataclass``: in jaxlib 0.10 the tree structures of two different
    classes registered by ``register_dataclass`` compare equal when they have as many children
    and equal static fields (``PyTreeDef.__eq__`` checks the type of custom nodes only), while
    their hashes differ. JAX's compiled-program caches look signatures up by hash and confirm by
    equality, so a program compiled for one class (a Keplerian ``Orbit``) could be run for
    another of the same leaf shapes (an SGP4 ``Elements``): 124 of 800 calls gave another
    class's program in a measured case. A custom node's structure includes its type.
    """
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    data = tuple(f.name for f in fields if not f.metadata.get("static", False))
    meta = tuple(f.name for f in fields if f.metadata.get("static", False))
    keys = tuple(jax.tree_util.GetAttrKey(name) for name in data)

    def flatten(obj):
        return [getattr(obj, name) for name in data], tuple(getattr(obj, name) for name in meta)

    def flatten_with_keys(obj):
        return ([(key, getattr(obj, name)) for key, name in zip(keys, data)],
                tuple(getattr(obj, name) for name in meta))

    def unflatten(aux, children):
        return cls(**dict(zip(meta, aux)), **dict(zip(data, children)))

    jax.tree_util.register_pytree_with_keys(cls, flatten_with_keys, unflatten, flatten)
    return cls
