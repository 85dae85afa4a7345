"""A user's Gauss coefficients from a file, as :class:`hystjax.geomag.IGRFCoefficients`: the
IAGA SHC format in which IGRF, CHAOS and other spherical-harmonic field models are distributed,
or hystjax's own ``hystjax-igrf/1`` JSON (``hystjax/data/igrf14.json``).

SHC layout (IAGA Working Group V-MOD): ``#`` comment lines; a parameter line
``N_MIN N_MAX N_TIMES SPLINE_ORDER N_STEPS [START END]``; a line of the N_TIMES epochs (decimal
years); then one line per coefficient, ``n m c(epoch_1) ... c(epoch_N_TIMES)`` in nT, where
m >= 0 is the cosine coefficient g_n^m and m < 0 the sine coefficient h_n^|m|. N_MIN must be 1
(the internal field from the dipole up); every (n, m) up to N_MAX must be given once.

In time the coefficients are linear between the file's epochs and, after the last, continue at
the last interval's rate (before the first, at the first's): for an IGRF file, whose last
column is the prediction at the end of its validity, this is IGRF's own convention, so the
packaged IGRF-14 written as SHC gives the packaged field. A file of one epoch is constant.

Units: nT and decimal years.
"""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .geomag import IGRFCoefficients


class GaussFileError(ValueError):
    """A coefficient file that cannot be used: the message is one line naming the file, the
    line and what is wrong."""


def _read_shc(path: Path, text: str):
    rows = [(k + 1, line.split()) for k, line in enumerate(text.splitlines())
            if line.strip() and not line.lstrip().startswith("#")]
    if len(rows) < 3:
        raise GaussFileError(f"{path}: not an SHC file (a parameter line, an epoch line and "
                             "coefficient lines)")
    (k0, head), (k1, times) = rows[0], rows[1]
    try:
        n_min, n_max, n_times = (int(v) for v in head[:3])
        epochs = np.array([float(v) for v in times])
    except ValueError:
        raise GaussFileError(f"{path}: line {k0}-{k1}: expected 'N_MIN N_MAX N_TIMES ...' and "
                             "the epochs (decimal years)") from None
    if n_min != 1 or not 1 <= n_max <= 30 or epochs.size != n_times or n_times < 1:
        raise GaussFileError(f"{path}: line {k0}: N_MIN must be 1, N_MAX 1 to 30 and N_TIMES the "
                             f"number of epochs on line {k1} ({epochs.size}); got {' '.join(head)}")
    if np.any(np.diff(epochs) <= 0) or not np.all(np.isfinite(epochs)):
        raise GaussFileError(f"{path}: line {k1}: the epochs must increase")
    g = np.zeros((n_times, n_max + 1, n_max + 1))
    h = np.zeros_like(g)
    seen = set()
    for k, row in rows[2:]:
        try:
            n, m = int(row[0]), int(row[1])
            values = np.array([float(v) for v in row[2:]])
        except (ValueError, IndexError):
            raise GaussFileError(f"{path}: line {k}: expected 'n m' and {n_times} numbers (nT)") from None
        if values.size != n_times or not np.all(np.isfinite(values)):
            raise GaussFileError(f"{path}: line {k}: {values.size} coefficients, expected "
                                 f"{n_times} finite numbers (one per epoch)")
        if not (1 <= n <= n_max and abs(m) <= n) or (n, m) in seen:
            raise GaussFileError(f"{path}: line {k}: (n, m) = ({n}, {m}) is "
                                 + ("repeated" if (n, m) in seen else f"outside 1 <= n <= {n_max}, |m| <= n"))
        seen.add((n, m))
        (g if m >= 0 else h)[:, n, abs(m)] = values
    expected = n_max * (n_max + 2)
    if len(seen) != expected:
        raise GaussFileError(f"{path}: {len(seen)} coefficients, expected {expected} for degree "
                             f"{n_max}")
    return epochs, g, h


def _from_epochs(epochs, g, h):
    """IGRFCoefficients whose rate after the last epoch is the last interval's (zero for one
    epoch)."""
    if epochs.size > 1:
        dt = epochs[-1] - epochs[-2]
        g_sv, h_sv = (g[-1] - g[-2]) / dt, (h[-1] - h[-2]) / dt
    else:
        g_sv, h_sv = np.zeros_like(g[0]), np.zeros_like(h[0])
    return epochs, g, h, g_sv, h_sv


@functools.lru_cache(maxsize=16)
def _cached(path: str, mtime_ns: int, dtype: str) -> IGRFCoefficients:
    p = Path(path)
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise GaussFileError(f"{p}: cannot be read ({exc})") from None
    if text.lstrip().startswith("{"):
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise GaussFileError(f"{p}: not JSON ({exc.msg} at line {exc.lineno})") from None
        if doc.get("format") != "hystjax-igrf/1":
            raise GaussFileError(f"{p}: format {doc.get('format')!r}, expected 'hystjax-igrf/1'")
        try:
            arrays = tuple(np.asarray(doc[k], np.float64) for k in ("epochs", "g", "h", "g_sv", "h_sv"))
        except (KeyError, ValueError) as exc:
            raise GaussFileError(f"{p}: missing or malformed field {exc}") from None
    else:
        arrays = _from_epochs(*_read_shc(p, text))
    with jax.ensure_compile_time_eval():  # concrete arrays even when first read under jit
        return IGRFCoefficients(*(jnp.asarray(a, dtype) for a in arrays))


def read_gauss_file(path: str | os.PathLike) -> IGRFCoefficients:
    """The Gauss coefficients of an SHC or ``hystjax-igrf/1`` file (see the module docstring),
    in nT, cached by path and modification time. Raises :class:`GaussFileError` naming the file
    and the line."""
    p = Path(path)
    try:
        mtime = p.stat().st_mtime_ns
    except OSError as exc:
        raise GaussFileError(f"{p}: cannot be read ({exc.strerror})") from None
    return _cached(str(p.resolve()), mtime, np.dtype(jnp.result_type(float)).name)
