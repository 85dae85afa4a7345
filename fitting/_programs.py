"""The cache of compiled programs (calibrations, envelopes and model fits), kept for reuse between
calls."""

from __future__ import annotations

import collections
import hashlib

import jax
import numpy as np

# Compiled programs, kept for reuse: a calibration, envelope or fit repeated with the same layout and
# the same data (a notebook cell run again) runs the programs compiled the first time. The data
# are compiled in as constants, so a repeated call gives the same numbers bit for bit.
_PROGRAMS: collections.OrderedDict = collections.OrderedDict()
_PROGRAMS_KEPT = 8


def _fingerprint(*trees) -> str:
    """A digest of pytrees' structure and leaves (types, shapes, dtypes and bytes)."""
    leaves, treedef = jax.tree_util.tree_flatten(trees)
    h = hashlib.sha256(str(treedef).encode())
    for leaf in leaves:
        a = np.asarray(leaf)
        h.update(f"{type(leaf).__name__}:{a.dtype}:{a.shape}:".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _cached_program(key, build, *, store: collections.OrderedDict = _PROGRAMS,
                    kept: int = _PROGRAMS_KEPT):
    """The value stored under ``key``, made by ``build()`` the first time: a compiled program
    in :data:`_PROGRAMS` (the last :data:`_PROGRAMS_KEPT` are kept), or in ``store``, of which
    the last ``kept`` are kept."""
    if key in store:
        store.move_to_end(key)
    else:
        store[key] = build()
        while len(store) > kept:
            store.popitem(last=False)
    return store[key]
