"""Three-vector algebra written component by component.

XLA turns ``a @ b`` and ``jnp.linalg.norm`` into dot and reduce operations, each a kernel of its
own inside a compiled loop; on 3-vectors their launch costs far more than their arithmetic. The
functions here spell the same sums out by components, so that XLA fuses a whole integration
step's vector algebra into a few elementwise kernels. They accept leading batch axes and are
differentiable like any ``jax.numpy`` expression.
"""

from __future__ import annotations

import jax.numpy as jnp


def dot(a, b):
    """a . b over the last axis (length 3)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def norm(a):
    """|a| over the last axis (length 3)."""
    return jnp.sqrt(dot(a, a))


def cross(a, b):
    """a x b over the last axis (length 3)."""
    return jnp.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def matvec(m, v):
    """m @ v for m (..., k, 3) and v (..., 3): (..., k)."""
    return m[..., 0] * v[..., None, 0] + m[..., 1] * v[..., None, 1] + m[..., 2] * v[..., None, 2]


def vecmat(w, m):
    """w @ m for w (..., k) and m (..., k, 3): (..., 3), the sum over the k rows weighted by w
    (k static)."""
    total = w[..., 0, None] * m[..., 0, :]
    for i in range(1, m.shape[-2]):
        total = total + w[..., i, None] * m[..., i, :]
    return total
