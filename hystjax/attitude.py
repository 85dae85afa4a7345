"""Attitude kinematics: unit quaternions, direction-cosine matrices and the report's angles.

Conventions: a quaternion q = (w, x, y, z), scalar first, represents the rotation that takes
inertial (ECI) components to body components, C_bi = dcm(q). Body rates omega are the body's
angular velocity relative to inertial space in body components (as the report's omega_X1..Z1),
rad/s; the kinematics are q_dot = 1/2 q (x) (0, omega).

The report's [E] matrix (section 4.2.3.1, eq. 10) takes orbital components (R, P, Q) to body
components (X1, Y1, Z1); here ``C_bo``. Its classical Euler angles (section 4.1.14, eqs. 1-8):
theta2 = acos(E11) is the angle between the boom X1 and the local vertical R, and theta1,
theta3 follow from E12, E13 and E21, E31 (the quadrant rules of eqs. 3-8 are atan2).
"""

from __future__ import annotations

import jax.numpy as jnp


def quat_multiply(p, q):
    """Hamilton product p (x) q of scalar-first quaternions."""
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_normalize(q):
    """q / |q| (the norm written as a sum, which XLA fuses with its neighbours)."""
    return q / jnp.sqrt(jnp.sum(q * q, axis=-1, keepdims=True))


def quat_derivative(q, omega_body):
    """dq/dt = 1/2 q (x) (0, omega) for q taking inertial to body components, omega in body
    components (rad/s)."""
    zero = jnp.zeros_like(omega_body[..., :1])
    return 0.5 * quat_multiply(q, jnp.concatenate([zero, omega_body], axis=-1))


def dcm(q):
    """Direction-cosine matrix C_bi (inertial components -> body components) of a unit
    quaternion."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], -1),
            jnp.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], -1),
            jnp.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def quat_from_dcm(c):
    """Unit quaternion of a direction-cosine matrix (inverse of :func:`dcm`), Shepperd's method
    written without branches on traced values."""
    tr = jnp.trace(c, axis1=-2, axis2=-1)
    diag = jnp.stack([c[..., 0, 0], c[..., 1, 1], c[..., 2, 2]], -1)
    candidates = jnp.stack(
        [
            jnp.stack([1 + tr, c[..., 1, 2] - c[..., 2, 1], c[..., 2, 0] - c[..., 0, 2], c[..., 0, 1] - c[..., 1, 0]], -1),
            jnp.stack([c[..., 1, 2] - c[..., 2, 1], 1 + 2 * diag[..., 0] - tr, c[..., 0, 1] + c[..., 1, 0], c[..., 2, 0] + c[..., 0, 2]], -1),
            jnp.stack([c[..., 2, 0] - c[..., 0, 2], c[..., 0, 1] + c[..., 1, 0], 1 + 2 * diag[..., 1] - tr, c[..., 1, 2] + c[..., 2, 1]], -1),
            jnp.stack([c[..., 0, 1] - c[..., 1, 0], c[..., 2, 0] + c[..., 0, 2], c[..., 1, 2] + c[..., 2, 1], 1 + 2 * diag[..., 2] - tr], -1),
        ],
        axis=-2,
    )
    pivot = jnp.argmax(jnp.concatenate([tr[..., None], diag], -1), axis=-1)
    q = jnp.take_along_axis(candidates, pivot[..., None, None], axis=-2)[..., 0, :]
    q = quat_normalize(q)
    return q * jnp.where(q[..., :1] < 0, -1.0, 1.0)


def rpy_dcm(roll, pitch, yaw):
    """C_bo for roll, pitch, yaw (rad) relative to the orbital frame, in the order pitch about
    the orbit normal Q (body Z nominal), then roll about the along-track axis P (body Y
    nominal), then yaw about the local vertical R (body X, the boom, nominal):
    C_bo = R_X(yaw) R_Y(roll) R_Z(pitch). Zero angles: boom X along R (zenith), Y along P,
    Z along Q."""
    return _rx(yaw) @ _ry(roll) @ _rz(pitch)


def rpy_from_dcm(c_bo):
    """Roll, pitch, yaw (rad) of :func:`rpy_dcm` from C_bo (roll in [-pi/2, pi/2])."""
    pitch = jnp.arctan2(c_bo[..., 0, 1], c_bo[..., 0, 0])
    roll = -jnp.arcsin(jnp.clip(c_bo[..., 0, 2], -1.0, 1.0))
    yaw = jnp.arctan2(c_bo[..., 1, 2], c_bo[..., 2, 2])
    return roll, pitch, yaw


def classical_euler_angles(e, *, singular_below=1e-3):
    """The report's classical Euler angles theta1, theta2, theta3 (rad) from E = C_bo (section
    4.1.14, eqs. 1-8). theta2 = acos(E11) in [0, pi]; theta1 = atan2(E12, -E13) and theta3 =
    atan2(E21, E31) reproduce the quadrant rules of eqs. 3-8. Where sin(theta2) <= 0.001 the
    report omits theta1 and theta3 (the singular case); they are NaN there."""
    e11 = jnp.clip(e[..., 0, 0], -1.0, 1.0)
    theta2 = jnp.arccos(e11)
    singular = jnp.sqrt(jnp.maximum(1.0 - e11**2, 0.0)) <= singular_below
    theta1 = jnp.where(singular, jnp.nan, jnp.arctan2(e[..., 0, 1], -e[..., 0, 2]))
    theta3 = jnp.where(singular, jnp.nan, jnp.arctan2(e[..., 1, 0], e[..., 2, 0]))
    return theta1, theta2, theta3


def _rx(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([o, z, z], -1), jnp.stack([z, c, s], -1), jnp.stack([z, -s, c], -1)], -2)


def _ry(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([c, z, -s], -1), jnp.stack([z, o, z], -1), jnp.stack([s, z, c], -1)], -2)


def _rz(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([c, s, z], -1), jnp.stack([-s, c, z], -1), jnp.stack([z, z, o], -1)], -2)
