"""``matrix_from_quat`` and ``quat_rotate`` as sarw-edge had them before scipy
computed them (faster: tools/bench/geometry.py): the oracle of the swap
(tests/geometry/test_geometry_scipy.py) and the benchmark's baseline."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.geometry.quaternions import check_quat

Array = NDArray[np.float64]


def matrix_from_quat(q: ArrayLike) -> Array:
    """Rotation matrices ``(..., 3, 3)`` of quaternions ``(..., 4)`` (normalised first)."""
    a = check_quat(q)
    x, y, z, w = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    r = np.empty((*a.shape[:-1], 3, 3))
    r[..., 0, 0] = 1.0 - 2.0 * (yy + zz)
    r[..., 0, 1] = 2.0 * (xy - wz)
    r[..., 0, 2] = 2.0 * (xz + wy)
    r[..., 1, 0] = 2.0 * (xy + wz)
    r[..., 1, 1] = 1.0 - 2.0 * (xx + zz)
    r[..., 1, 2] = 2.0 * (yz - wx)
    r[..., 2, 0] = 2.0 * (xz - wy)
    r[..., 2, 1] = 2.0 * (yz + wx)
    r[..., 2, 2] = 1.0 - 2.0 * (xx + yy)
    return r


def quat_rotate(q: ArrayLike, v: ArrayLike) -> Array:
    """Vectors ``v`` (``(..., 3)``) rotated by ``q`` (``(4,)`` or broadcastable ``(..., 4)``)."""
    a = check_quat(q)
    vec = np.asarray(v, dtype=np.float64)
    u = a[..., :3]
    w = a[..., 3:4]
    t = 2.0 * np.cross(u, vec)
    out: Array = vec + w * t + np.cross(u, t)
    return out
