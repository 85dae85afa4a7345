"""A sweep run into its folder chunk by chunk, resumable, and read back (:func:`run_sweep`,
:func:`load_sweep`).

Each chunk's file is written atomically when it completes, so an interruption loses at most the
chunk in flight; ``resume=True`` reuses every chunk file written for the same settings and runs
the rest. Only process 0 writes and shows the progress bar. The files: docs/sweep.md.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np
from jax.sharding import Mesh

from ..textfiles import write_text_atomic
from .members import MEMBER_FIELDS, draw
from .plots import plot_sweep
from .sharding import device_mesh, run_members
from .spec import FORMAT_TAG, SweepSpec, prepare, provenance
from .summary import members_csv, summarize


@dataclasses.dataclass
class SweepResult:
    """A finished sweep: per-member arrays (:data:`MEMBER_FIELDS`), the summary, the manifest."""

    members: dict
    summary: dict
    manifest: dict
    out: Path | None = None


def chunk_ranges(n: int, chunk: int) -> list[tuple[int, int]]:
    """Member index ranges [start, stop) of the chunks."""
    return [(s, min(s + chunk, n)) for s in range(0, n, chunk)]


def _chunk_name(i: int) -> str:
    return f"chunk-{i:06d}.npz"


def _key_digest(key: dict) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def _write_npz_atomic(path: Path, arrays: dict) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _read_chunk(path: Path, digest: str, start: int, stop: int) -> dict | None:
    try:
        with np.load(path) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError):
        return None
    if str(data.pop("_digest", "")) != digest:
        return None
    if not np.array_equal(data.get("member"), np.arange(start, stop)):
        return None
    return data


def _barrier(name: str) -> None:
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def load_manifest(out: str | os.PathLike) -> dict | None:
    """The ``manifest.json`` of a sweep folder as a dict, None if there is none; ValueError if it
    is not JSON."""
    path = Path(out) / "manifest.json"
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a sweep manifest ({exc})") from None


def _check_resume(out: Path, old: dict, key: dict) -> None:
    if old.get("format") != FORMAT_TAG:
        raise ValueError(f"resume=True: {out}/manifest.json is not a {FORMAT_TAG} manifest")
    for name, value in key.items():
        if old.get(name) != value:
            if isinstance(value, dict) or isinstance(old.get(name), dict):
                detail = "differs"
            else:
                detail = f"is {old.get(name)!r}, requested {value!r}"
            raise ValueError(
                f"resume=True: {out}/manifest.json was written for other settings: {name} "
                f"{detail}; repeat the original settings or choose another out folder"
            )


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike | None = None,
    *,
    resume: bool = False,
    progress: bool = True,
    mesh: Mesh | None = None,
    on_chunk: Callable[[int, dict], None] | None = None,
    plots: bool = True,
) -> SweepResult:
    """Run (or, with ``resume``, continue) a sweep.

    With ``out``: writes the manifest first, then one chunk file as each chunk completes, and at
    the end ``results.npz``, ``members.csv``, ``summary.json`` and (``plots``) the PNG plots. An
    existing manifest in ``out`` is an error unless ``resume``; with ``resume`` the manifest must
    exist and match ``spec``, every chunk file of it is reused and only the missing chunks run (a
    finished sweep runs none: it is read back and its final files written again).
    Without ``out``: everything stays in memory. ``on_chunk(i, results)`` is called after chunk
    ``i`` is written (a hook for progress or tests). Returns the :class:`SweepResult`.
    """
    setup = prepare(spec)
    mesh = device_mesh() if mesh is None else mesh
    key = spec.manifest_key()
    digest = _key_digest(key)
    ranges = chunk_ranges(spec.n, spec.chunk)
    writer = jax.process_index() == 0
    done: dict[int, dict] = {}
    manifest = dict(
        key,
        digest=digest,
        num_chunks=len(ranges),
        chunks_done=[],
        complete=False,
        devices={
            "count": mesh.devices.size,
            "platform": jax.devices()[0].platform,
            "processes": jax.process_count(),
        },
        member_fields={k: {"unit": u, "description": s} for k, (u, s) in MEMBER_FIELDS.items()},
        provenance=provenance(spec),
    )
    if out is not None:
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise ValueError(f"out={out}: exists and is not a folder")
        old = load_manifest(out)
        if old is not None and not resume:
            raise ValueError(
                f"out={out}: holds a sweep already (manifest.json); pass resume=True to "
                "continue it (a finished sweep is read back) or choose another out folder"
            )
        if resume and old is None:
            raise ValueError(f"resume=True: {out}/manifest.json not found; nothing to resume")
        if old is not None:
            _check_resume(out, old, key)
            for i, (a, b) in enumerate(ranges):
                data = _read_chunk(out / _chunk_name(i), digest, a, b)
                if data is not None:
                    done[i] = data
        _barrier("hystjax-sweep-read")  # every process has read the folder before 0 writes
        if writer:
            out.mkdir(parents=True, exist_ok=True)
            manifest["chunks_done"] = sorted(done)
            write_text_atomic(out / "manifest.json", _dumps(manifest))
    bar = _progress(
        spec.n, progress, initial=sum(b - a for i, (a, b) in enumerate(ranges) if i in done)
    )
    try:
        for i, (a, b) in enumerate(ranges):
            if i in done:
                continue
            draws = draw(spec, np.arange(a, b))
            result = run_members(setup, draws, batch=min(spec.chunk, spec.n), mesh=mesh)
            done[i] = result
            if out is not None and writer:
                _write_npz_atomic(out / _chunk_name(i), dict(result, _digest=np.asarray(digest)))
                manifest["chunks_done"] = sorted(done)
                write_text_atomic(out / "manifest.json", _dumps(manifest))
            bar.update(b - a)
            if on_chunk is not None:
                on_chunk(i, result)
    finally:
        bar.close()
    members = {k: np.concatenate([done[i][k] for i in range(len(ranges))]) for k in done[0]}
    summary = summarize(members, spec)
    manifest["complete"] = True
    if out is not None and writer:
        _write_npz_atomic(out / "results.npz", members)
        write_text_atomic(out / "members.csv", members_csv(members, manifest["provenance"]))
        write_text_atomic(out / "summary.json", _dumps(summary))
        if plots:
            plot_sweep(members, summary, out)
        write_text_atomic(out / "manifest.json", _dumps(manifest))
    return SweepResult(members, summary, manifest, out)


def load_sweep(out: str | os.PathLike) -> SweepResult:
    """Read a sweep folder: the finished results, or the chunks done so far of an unfinished one
    (then the summary covers those members only)."""
    out = Path(out)
    manifest = load_manifest(out)
    if manifest is None:
        raise ValueError(f"{out}: no manifest.json; not a sweep folder")
    if (out / "results.npz").exists() and manifest.get("complete"):
        with np.load(out / "results.npz") as z:
            members = {k: z[k] for k in z.files}
    else:
        digest = str(manifest.get("digest", ""))
        pieces = [
            _read_chunk(out / _chunk_name(i), digest, a, b)
            for i, (a, b) in enumerate(chunk_ranges(manifest["n"], manifest["chunk"]))
        ]
        pieces = [p for p in pieces if p is not None]
        if not pieces:
            raise ValueError(f"{out}: no finished chunks yet")
        members = {k: np.concatenate([p[k] for p in pieces]) for k in pieces[0]}
    summary = summarize(members, None, manifest=manifest)
    return SweepResult(members, summary, manifest, out)


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress(total, enabled, initial=0):
    if not enabled or jax.process_index() != 0:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="member",
        desc="sweep",
        file=sys.stderr,
        leave=False,
        dynamic_ncols=True,
    )


def _dumps(obj) -> str:
    return json.dumps(_json_safe(obj), indent=1) + "\n"


def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (np.ndarray, jax.Array)):
        return _json_safe(np.asarray(x).tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None  # JSON has no inf/NaN: null
    return x
