"""A Preisach model's Everett table identified from measured branches by regularised linear least
squares (:func:`design`, then :func:`solve`).

With no demagnetising factor, the flux density a :class:`hystjax.Preisach` model traces along
any given field path is B = H + (a linear function of its Everett table): the reversal and
wiping-out decisions depend on the field alone, and every branch is J_r + 2 E(H, H_r) with E
bilinear in the table (:mod:`hystjax.preisach`). So the table that best reproduces the measured
branches, each replayed as the experiment that made it (:mod:`fitting.models`), is the solution
of a linear least-squares problem, found in one solve with no starting point and no iteration.
The Jacobian of the traced B with respect to the table is the model's own (``jax.jacfwd`` of
the trace), so the fit and the model cannot disagree about the branch formulas.

The unknowns are the table's entries above the diagonal, E(x_i, x_j) for i > j (the rest is
the antisymmetric extension, E(x, x) = 0), tied in pairs by the symmetry of a loop about the
origin, E(alpha, beta) = E(-beta, -alpha) (``symmetric``). The branches measure E only along
the curves the data ran (the reversal curves at their reversal fields), so the table between
them is set by a smoothness penalty: the sum of squared second differences along both axes of
the table, over B_tip^2, weighted by ``smoothing`` against the mean squared error over B_tip^2.
This interpolates between neighbouring measured curves (and extends them to the diagonal)
nearly linearly, which is how the classical identification from first-order reversal curves
interpolates (Mayergoyz 1991, section 1.3).

Units: H in Oe (the field of the experiments), B and E in G.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from hystjax.preisach import Preisach

#: Grid nodes per axis of a fitted table (41: a node every 1/20 of the tip field; the grid's
#: bilinear error on the surrogate's loop is 55 G of 8027 G at 41 nodes, 15 G at 81).
NODES = 41
#: Weight of the smoothness penalty against the mean squared error (both over B_tip^2).
SMOOTHING = 1e-4


def unknowns(nodes: int, *, symmetric: bool = True) -> np.ndarray:
    """(N*N, P) the map from the P unknowns to the flattened antisymmetric table: each unknown
    is E at one node above the diagonal (and at its mirror image -beta, -alpha when
    ``symmetric``), entered +1 there and -1 at the transposed node."""
    n = nodes
    key = {}
    for i in range(n):
        for j in range(i):
            mirror = (n - 1 - j, n - 1 - i)
            key[(i, j)] = min((i, j), mirror) if symmetric else (i, j)
    columns = {k: c for c, k in enumerate(sorted(set(key.values())))}
    m = np.zeros((n * n, len(columns)))
    for (i, j), k in key.items():
        m[i * n + j, columns[k]] = 1.0
        m[j * n + i, columns[k]] = -1.0
    return m


def smoothness(nodes: int) -> np.ndarray:
    """(R, N*N) the second differences of the table along both axes."""
    n = nodes
    d2 = np.zeros((n - 2, n))
    for k in range(n - 2):
        d2[k, k:k + 3] = (1.0, -2.0, 1.0)
    eye = np.eye(n)
    return np.vstack([np.kron(d2, eye), np.kron(eye, d2)])


@dataclasses.dataclass(frozen=True)
class Design:
    """The linear map from a table's unknowns to the experiments' traced B: B = offset + jac
    theta (G), with ``m`` the unknowns' map to the table (:func:`unknowns`)."""

    jac: np.ndarray
    offset: np.ndarray
    m: np.ndarray
    nodes: int
    h_t: float


def design(traced: Callable, fields, direction, h_t: float, *, nodes: int = NODES,
           symmetric: bool = True, window=None, centred=None) -> Design:
    """The :class:`Design` of the experiments.

    Args:
        traced: ``traced(model, fields, direction) -> (E, L) B`` (G), the experiments' replay
            (:func:`fitting.models.traced`).
        fields: (E, L) each experiment's field path, Oe.
        direction: (E,) +1 rising or -1 falling at the first field.
        h_t: the grid's half-width, Oe: the tip of the data's major loop.
        nodes, symmetric: see :data:`NODES` and the module docstring.
        window, centred: (E, L) and (E,): the experiments whose ``centred`` is 1 are compared
            less their mean over the samples where ``window`` is 1 (rig loops,
            :func:`fitting.models.rig_experiments`); that is linear too. None: none is.
    """
    m = unknowns(nodes, symmetric=symmetric)
    jac, offset = _linearised(traced, jnp.asarray(m), jnp.asarray(fields), jnp.asarray(direction),
                              jnp.asarray(float(h_t)))
    jac, offset = np.asarray(jac), np.asarray(offset)
    if centred is not None:
        e, length = np.shape(fields)
        w = np.asarray(window, dtype=float)
        c = np.asarray(centred, dtype=float)[:, None]

        def centre(a):  # a: (E * L, ...) rows, each experiment less c times its window mean
            a = a.reshape(e, length, -1)
            mean = np.einsum("el,elk->ek", w, a) / np.sum(w, axis=1)[:, None]
            return (a - c[:, :, None] * mean[:, None, :]).reshape(e * length, -1)

        jac, offset = centre(jac), centre(offset[:, None])[:, 0]
    return Design(jac, offset, m, nodes, float(h_t))


@functools.partial(jax.jit, static_argnums=0)
def _linearised(traced, m, fields, direction, h_t):
    """(jac, offset): the traced B of a zero table and its Jacobian in the unknowns."""
    nodes = math.isqrt(m.shape[0])

    def b_of(theta):
        table = (m @ theta).reshape(nodes, nodes)
        return traced(Preisach(table, h_t, jnp.zeros_like(h_t)), fields, direction).ravel()

    theta0 = jnp.zeros(m.shape[1], m.dtype)
    return jax.jacfwd(b_of)(theta0), b_of(theta0)


_PENALTIES: dict = {}


def _penalty(nodes: int, m: np.ndarray) -> np.ndarray:
    """The smoothness rows of the unknowns ``m``, :func:`smoothness` @ m, kept by the table's
    size and unknown count (the map :func:`unknowns` makes for them)."""
    key = (nodes, m.shape[1])
    if key not in _PENALTIES:
        _PENALTIES[key] = smoothness(nodes) @ m
    return _PENALTIES[key]


def solve(d: Design, measured, weight, b_tip: float, *, smoothing: float = SMOOTHING) -> Preisach:
    """The Preisach model (no demagnetisation) whose traced B best fits ``measured`` (E, L; G)
    with the sample weights ``weight`` (E, L; 0: not fitted), residuals and penalty over
    ``b_tip`` (G) squared."""
    w = np.asarray(weight, dtype=float).ravel()
    keep = w > 0
    root_w = np.sqrt(w[keep] / float(np.sum(w[keep])))
    rows = root_w[:, None] * d.jac[keep]
    rhs = root_w * (np.asarray(measured, dtype=float).ravel()[keep] - d.offset[keep])
    reg = _penalty(d.nodes, d.m)
    reg = reg * np.sqrt(smoothing / reg.shape[0])
    a = np.vstack([rows, reg]) / b_tip
    y = np.concatenate([rhs, np.zeros(reg.shape[0])]) / b_tip
    theta, *_ = np.linalg.lstsq(a, y, rcond=None)
    table = (d.m @ theta).reshape(d.nodes, d.nodes)
    return Preisach(jnp.asarray(table), jnp.asarray(d.h_t), jnp.zeros(()))
