"""Vectorised rotation helpers (numpy only).

Rotation matrices are ``(..., 3, 3)`` acting on column vectors; quaternions are ``(..., 4)`` in
``w, x, y, z`` order (Blender / mathutils).
"""

from __future__ import annotations

import numpy as np

EPS = 1e-12


def normalize(v: np.ndarray, axis: int = -1) -> np.ndarray:
    """Unit vectors along ``axis``; zero vectors stay zero."""
    n = np.linalg.norm(v, axis=axis, keepdims=True)
    return v / np.maximum(n, EPS)


def frame(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Orthonormal frames ``(..., 3, 3)`` with columns ``x, y, z``.

    ``y`` is ``primary``; ``x`` is ``secondary`` made perpendicular to ``y``; ``z = x × y``.
    """
    y = normalize(primary)
    x = secondary - np.sum(secondary * y, axis=-1, keepdims=True) * y
    x = normalize(x)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def swing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotations ``(..., 3, 3)`` turning directions ``a`` onto ``b``.

    For (nearly) opposite directions the 180° turn is about an axis perpendicular to ``a``.
    """
    a = normalize(a)
    b = normalize(b)
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    s = np.linalg.norm(v, axis=-1)
    # axis for the degenerate opposite case: a × X, or a × Y when a is close to X
    helper = np.where(np.abs(a[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    alt = normalize(np.cross(a, helper))
    opposite = (s < 1e-9) & (c < 0)
    axis = np.where(opposite[..., None], alt, v / np.maximum(s, EPS)[..., None])
    angle = np.arctan2(s, c)
    angle = np.where(opposite, np.pi, angle)
    return axis_angle_matrix(axis, angle)


def axis_angle_matrix(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation matrices about unit ``axis`` ``(..., 3)`` by ``angle`` ``(...)``."""
    angle = np.asarray(angle, dtype=np.float64)
    axis = np.broadcast_to(axis, np.broadcast_shapes(axis.shape, angle.shape + (3,)))
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    c = np.cos(angle)
    s = np.sin(angle)
    t = 1.0 - c
    m = np.empty(axis.shape[:-1] + (3, 3))
    m[..., 0, 0] = t * x * x + c
    m[..., 0, 1] = t * x * y - s * z
    m[..., 0, 2] = t * x * z + s * y
    m[..., 1, 0] = t * x * y + s * z
    m[..., 1, 1] = t * y * y + c
    m[..., 1, 2] = t * y * z - s * x
    m[..., 2, 0] = t * x * z - s * y
    m[..., 2, 1] = t * y * z + s * x
    m[..., 2, 2] = t * z * z + c
    return m


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` -> unit quaternions ``(..., 4)`` (w, x, y, z), w ≥ 0.

    Each component's magnitude comes from the diagonal, its sign from the off-diagonal terms (a
    small component is then accurate to ~1e-8, far below what animation needs).
    """
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    q = np.empty(m.shape[:-2] + (4,))
    q[..., 0] = np.sqrt(np.maximum(1.0 + m00 + m11 + m22, 0.0))
    q[..., 1] = np.copysign(
        np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 0.0)), m[..., 2, 1] - m[..., 1, 2]
    )
    q[..., 2] = np.copysign(
        np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 0.0)), m[..., 0, 2] - m[..., 2, 0]
    )
    q[..., 3] = np.copysign(
        np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 0.0)), m[..., 1, 0] - m[..., 0, 1]
    )
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` (w, x, y, z; normalised here) -> rotation matrices ``(..., 3, 3)``."""
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), EPS)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - w * z)
    m[..., 0, 2] = 2 * (x * z + w * y)
    m[..., 1, 0] = 2 * (x * y + w * z)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - w * x)
    m[..., 2, 0] = 2 * (x * z - w * y)
    m[..., 2, 1] = 2 * (y * z + w * x)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def continuous_quats(q: np.ndarray) -> np.ndarray:
    """Flip signs along axis 0 (time) so consecutive quaternions have a non-negative dot product."""
    if q.shape[0] < 2:
        return q
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.concatenate([np.ones((1,) + dots.shape[1:]), np.where(dots < 0, -1.0, 1.0)])
    return q * np.cumprod(flips, axis=0)[..., None]


def rotation_power(r: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """``r`` raised to fractional power ``t`` (same axis, angle scaled by ``t``)."""
    q = matrix_to_quat(r)
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)  # shortest arc
    s = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    axis = q[..., 1:] / np.maximum(s, EPS)[..., None]
    axis = np.where((s < 1e-12)[..., None], [0.0, 1.0, 0.0], axis)
    return axis_angle_matrix(axis, angle * t)


def twist_angle(r: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Signed twist angle (radians) of rotations ``r`` about unit ``axis`` (swing-twist split)."""
    q = matrix_to_quat(r)
    proj = np.sum(q[..., 1:] * axis, axis=-1)
    return wrap_angle(2.0 * np.arctan2(proj, q[..., 0]))


def wrap_angle(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def mv(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``(T, 3, 3) @ (3,)`` -> ``(T, 3)`` (einsum: twice as fast as matmul here)."""
    return np.einsum("tij,j->ti", m, v)


def mvt(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``(T, 3, 3) @ (T, 3)`` -> ``(T, 3)``."""
    return np.einsum("tij,tj->ti", m, v)
