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
    order, except those made with :func:`static_field`."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    jax.tree_util.register_dataclass(
        cls,
        data_fields=[f.name for f in fields if not f.metadata.get("static", False)],
        meta_fields=[f.name for f in fields if f.metadata.get("static", False)],
    )
    return cls
