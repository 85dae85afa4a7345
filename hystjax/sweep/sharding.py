"""A batch of sweep members across devices: one compiled, vmapped program sharded over a
one-axis mesh ``("members",)`` of every device of every process.

The batch is padded to a multiple of the device count (and, with ``batch``, to a fixed size, so
every chunk of a sweep shares one program); each process places its own shards and the results
are gathered to every process.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .members import Draws, simulate_member
from .spec import Setup, _Static


def device_mesh(devices=None) -> Mesh:
    """A one-axis mesh ``("members",)`` over ``devices`` (default every device of every process)."""
    devices = jax.devices() if devices is None else list(devices)
    return Mesh(np.asarray(devices), ("members",))


_runner_cache: dict = {}


def runner(static: _Static, mesh: Mesh):
    """The compiled program ``fn(base, draws)`` of a batch of members: :func:`simulate_member`
    vmapped over the draws' leading axis (a multiple of the device count), sharded over
    ``mesh``; the base is replicated. One per ``(static, mesh)``, cached."""
    key = (static, mesh)
    fn = _runner_cache.get(key)
    if fn is None:
        batch = NamedSharding(mesh, PartitionSpec("members"))
        replicated = NamedSharding(mesh, PartitionSpec())
        fn = jax.jit(
            jax.vmap(lambda b, d: simulate_member(b, static, d), in_axes=(None, 0)),
            in_shardings=(replicated, batch),
            out_shardings=batch,
        )
        _runner_cache[key] = fn
    return fn


def _global(x, sharding):
    x = np.asarray(x)
    return jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])


def _gather(x) -> np.ndarray:
    if jax.process_count() == 1:
        return np.asarray(x)
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.process_allgather(x, tiled=True))


def padded_size(count: int, num_devices: int) -> int:
    """A chunk of ``count`` members padded to a multiple of the device count."""
    return -(-count // num_devices) * num_devices


def run_members(
    setup: Setup, draws: Draws, *, batch: int | None = None, mesh: Mesh | None = None
) -> dict:
    """Simulate the members of ``draws`` (a leading member axis) in one batch sharded over
    ``mesh`` (default every device). ``batch`` pads the batch to that many members before padding
    to the device count (so batches of different sizes share one compiled program). Returns
    numpy arrays: the results of :func:`simulate_member` and the draws, per member."""
    mesh = device_mesh() if mesh is None else mesh
    count = int(np.asarray(draws.member).shape[0])
    size = padded_size(max(count, batch or 0), mesh.devices.size)
    pad = lambda x: np.concatenate([x, np.repeat(x[-1:], size - count, 0)]) if size > count else x
    batch_s = NamedSharding(mesh, PartitionSpec("members"))
    replicated = NamedSharding(mesh, PartitionSpec())
    d = jax.tree_util.tree_map(lambda x: _global(pad(np.asarray(x)), batch_s), draws)
    b = jax.tree_util.tree_map(lambda x: _global(x, replicated), setup.base)
    out = runner(setup.static, mesh)(b, d)
    result = {"member": np.asarray(draws.member)}
    result.update({k: _gather(v)[:count] for k, v in out.items()})
    for f in dataclasses.fields(Draws):
        result[f.name] = np.asarray(getattr(draws, f.name))
    return result
