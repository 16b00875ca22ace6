"""Unit quaternions stored (x, y, z, w), the ROS order.

Every function takes one quaternion ``(4,)`` or a batch ``(..., 4)`` and
broadcasts; results have the matching shape, dtype float64. ``quat_multiply(a,
b)`` is the Hamilton product: the rotation ``b`` first, then ``a`` (as the
matrices ``R(a) @ R(b)``). Rotations returned by this module have ``w >= 0``
where a choice is free (``q`` and ``-q`` are the same rotation).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from sarw_edge.errors import GeometryError

Array = NDArray[np.float64]

#: the identity rotation (x, y, z, w)
IDENTITY_QUAT_XYZW: Array = np.array([0.0, 0.0, 0.0, 1.0])

_EPS = 1e-12


def check_quat(q: ArrayLike, field: str = "quat_xyzw", tol: float | None = None) -> Array:
    """``q`` as a float64 ``(..., 4)`` array normalised to unit length.

    Raises :class:`GeometryError` naming ``field`` when the shape is wrong, a
    value is not finite, a norm is (near) zero, or, with ``tol``, a norm is
    further than ``tol`` from 1.
    """
    a = np.asarray(q, dtype=np.float64)
    if a.shape[-1:] != (4,):
        raise GeometryError(f"{field}: expected shape (..., 4) (x, y, z, w), got {a.shape}", field=field)
    if not np.all(np.isfinite(a)):
        raise GeometryError(f"{field}: expected finite values, got {a.tolist()}", field=field)
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    if np.any(n < 1e-9):
        raise GeometryError(f"{field}: expected a non-zero quaternion, got norm {float(np.min(n)):.3g}", field=field)
    if tol is not None and np.any(np.abs(n - 1.0) > tol):
        raise GeometryError(
            f"{field}: expected a unit quaternion (|q| within {tol} of 1), got norm {float(np.max(np.abs(n))):.6g}",
            field=field,
        )
    out: Array = a / n
    return out


def quat_canonical(q: ArrayLike) -> Array:
    """``q`` with ``w >= 0`` (the same rotation)."""
    a = np.asarray(q, dtype=np.float64)
    sign = np.where(a[..., 3:4] < 0.0, -1.0, 1.0)
    out: Array = a * sign
    return out


def quat_conjugate(q: ArrayLike) -> Array:
    """The inverse rotation of a unit quaternion: ``(-x, -y, -z, w)``."""
    a = np.array(q, dtype=np.float64)
    a[..., :3] *= -1.0
    return a


quat_inverse = quat_conjugate


def quat_multiply(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product ``a * b`` (apply ``b``, then ``a``); broadcasts."""
    p = np.asarray(a, dtype=np.float64)
    q = np.asarray(b, dtype=np.float64)
    x1, y1, z1, w1 = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    x2, y2, z2, w2 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ],
        axis=-1,
    )


def matrix_from_quat(q: ArrayLike) -> Array:
    """Rotation matrices ``(..., 3, 3)`` of quaternions ``(..., 4)`` (normalised
    first); a misshapen, non-finite or zero quaternion is a
    :class:`GeometryError` (as :func:`check_quat` says it).

    scipy's ``Rotation`` computes them (it normalises too): 2.7 times faster
    than the numpy formula on 1,000, 1.5 times on one
    (``tools/bench/geometry.py``)."""
    a = _quats(q)
    r: Array = _rotation(a.reshape(-1, 4)).as_matrix()
    return r.reshape(*a.shape[:-1], 3, 3)


def _quats(q: ArrayLike) -> Array:
    """``q`` as float64 ``(..., 4)``, finite (else :func:`check_quat`'s error);
    scipy normalises, so this does not."""
    a = np.asarray(q, dtype=np.float64)
    if a.shape[-1:] != (4,) or not np.isfinite(a).all():
        check_quat(a)  # raises, naming what is wrong
    return a


def _rotation(a: Array) -> Rotation:
    """scipy's Rotation of finite ``(n, 4)`` or ``(4,)`` quaternions; a zero one
    is :func:`check_quat`'s error."""
    try:
        return Rotation.from_quat(a)
    except ValueError:  # scipy's "zero norm"
        check_quat(a)
        raise


def quat_from_matrix(r: ArrayLike) -> Array:
    """Quaternions ``(..., 4)`` (``w >= 0``) of rotation matrices ``(..., 3, 3)``.

    Shepperd's method, vectorised: each matrix uses the best-conditioned of the
    four formulas.
    """
    m = np.asarray(r, dtype=np.float64)
    if m.shape[-2:] != (3, 3):
        raise GeometryError(f"rotation: expected shape (..., 3, 3), got {m.shape}", field="rotation")
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack([tr, m00, m11, m22], axis=-1)
    k = np.argmax(cand, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        s0 = np.sqrt(np.maximum(1.0 + tr, 0.0)) * 2.0
        q0 = np.stack([(m21 - m12) / s0, (m02 - m20) / s0, (m10 - m01) / s0, 0.25 * s0], axis=-1)
        s1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 0.0)) * 2.0
        q1 = np.stack([0.25 * s1, (m01 + m10) / s1, (m02 + m20) / s1, (m21 - m12) / s1], axis=-1)
        s2 = np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 0.0)) * 2.0
        q2 = np.stack([(m01 + m10) / s2, 0.25 * s2, (m12 + m21) / s2, (m02 - m20) / s2], axis=-1)
        s3 = np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 0.0)) * 2.0
        q3 = np.stack([(m02 + m20) / s3, (m12 + m21) / s3, 0.25 * s3, (m10 - m01) / s3], axis=-1)
    kk = k[..., None]
    q = np.where(kk == 0, q0, np.where(kk == 1, q1, np.where(kk == 2, q2, q3)))
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return quat_canonical(q)


def quat_from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> Array:
    """Rotation by ``angle`` (radians, ``(...)``) about ``axis`` (``(..., 3)``, any length > 0)."""
    ax = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(ax, axis=-1, keepdims=True)
    if np.any(n < _EPS):
        raise GeometryError("axis: expected a non-zero vector", field="axis")
    ax = ax / n
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([ax * np.sin(half), np.cos(half)], axis=-1)


def quat_from_yaw(yaw: ArrayLike) -> Array:
    """Rotation by ``yaw`` radians about +z: ``(0, 0, sin(yaw/2), cos(yaw/2))``."""
    h = 0.5 * np.asarray(yaw, dtype=np.float64)
    z = np.zeros_like(h)
    return np.stack([z, z, np.sin(h), np.cos(h)], axis=-1)


def yaw_from_quat(q: ArrayLike) -> Array | float:
    """Heading (radians, in (-pi, pi]) of the rotated x axis projected on the floor."""
    a = np.asarray(q, dtype=np.float64)
    x, y, z, w = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return float(yaw) if yaw.ndim == 0 else yaw


def quat_from_rpy(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> Array:
    """ROS fixed-axis roll, pitch, yaw: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    qx = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), roll)
    qy = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), pitch)
    qz = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)
    return quat_multiply(qz, quat_multiply(qy, qx))


def rpy_from_quat(q: ArrayLike) -> tuple[Any, Any, Any]:
    """Inverse of :func:`quat_from_rpy`: ``(roll, pitch, yaw)`` radians."""
    a = check_quat(q)
    x, y, z, w = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_rotate(q: ArrayLike, v: ArrayLike) -> Array:
    """Vectors ``v`` (``(..., 3)``) rotated by ``q`` (``(4,)`` or broadcastable
    ``(..., 4)``). scipy's ``Rotation.apply`` (2 times faster than the numpy
    formula on 1,000: ``tools/bench/geometry.py``)."""
    a = _quats(q)
    vec = np.asarray(v, dtype=np.float64)
    if vec.shape[-1:] != (3,):
        raise GeometryError(f"vectors: expected shape (..., 3), got {vec.shape}", field="v")
    if a.ndim == 1:
        one: Array = _rotation(a).apply(_writable(vec.reshape(-1, 3)))
        return one.reshape(vec.shape)
    shape = np.broadcast_shapes(a.shape[:-1], vec.shape[:-1])
    qs = _writable(np.broadcast_to(a, (*shape, 4)).reshape(-1, 4))
    vs = _writable(np.broadcast_to(vec, (*shape, 3)).reshape(-1, 3))
    out: Array = _rotation(qs).apply(vs)
    return out.reshape(*shape, 3)


def _writable(x: Array) -> Array:
    """``x``, or a contiguous writable copy (scipy's Cython wants one)."""
    out: Array = np.require(x, requirements=["C", "W"])
    return out


def quat_angle(a: ArrayLike, b: ArrayLike) -> Array | float:
    """Angle (radians, in [0, pi]) of the rotation that takes ``a`` to ``b``."""
    p = check_quat(a, "a")
    q = check_quat(b, "b")
    d = np.abs(np.sum(p * q, axis=-1))
    ang = 2.0 * np.arccos(np.clip(d, 0.0, 1.0))
    return float(ang) if ang.ndim == 0 else ang


def quat_slerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike) -> Array:
    """Spherical interpolation along the shortest arc: ``t=0`` gives ``q0``,
    ``t=1`` gives ``q1`` (or ``-q1``, the same rotation). Broadcasts ``t``
    ``(...)`` against ``q0``, ``q1`` ``(..., 4)``."""
    a = check_quat(q0, "q0")
    b = check_quat(q1, "q1")
    tt = np.asarray(t, dtype=np.float64)[..., None]
    d = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(d < 0.0, -b, b)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    s = np.sin(theta)
    close = s < 1e-6
    with np.errstate(invalid="ignore", divide="ignore"):
        wa = np.where(close, 1.0 - tt, np.sin((1.0 - tt) * theta) / np.where(close, 1.0, s))
        wb = np.where(close, tt, np.sin(tt * theta) / np.where(close, 1.0, s))
    out = wa * a + wb * b
    out = out / np.linalg.norm(out, axis=-1, keepdims=True)
    res: Array = out
    return res


def quat_mean(qs: ArrayLike, weights: ArrayLike | None = None) -> Array:
    """Weighted mean rotation of ``qs`` ``(n, 4)`` (Markley's eigenvector method)."""
    q = check_quat(qs, "quats")
    if q.ndim != 2 or q.shape[0] == 0:
        raise GeometryError(f"quats: expected shape (n>0, 4), got {q.shape}", field="quats")
    w = np.ones(q.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    m = (q * w[:, None]).T @ q
    vals, vecs = np.linalg.eigh(m)
    return quat_canonical(vecs[:, int(np.argmax(vals))])
