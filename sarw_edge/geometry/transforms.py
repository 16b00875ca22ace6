"""Rigid transforms as 4x4 homogeneous matrices, one ``(4, 4)`` or a batch ``(n, 4, 4)``.

Convention (docs/architecture.md, "Frames and conventions"): ``T_a_b`` is
the pose of frame ``b`` in frame ``a``; it maps points from ``b`` to ``a`` (``p_a = T_a_b @ p_b``), and chains
cancel inner indices: ``T_r_i = T_r_h @ T_h_i``. A pose is ``(position (3,),
quat_xyzw (4,))``; batch forms carry a leading ``n``.

Converters are named ``<to>_from_<from>`` (pytransform3d's style); plural
names are the batch forms.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import GeometryError
from sarw_edge.geometry.quaternions import (
    check_quat,
    matrix_from_quat,
    quat_from_matrix,
    quat_from_yaw,
    quat_slerp,
)
from sarw_edge.protocol.frames import Pose, TransformStamped

Array = NDArray[np.float64]


def check_transform(T: ArrayLike, field: str = "transform") -> Array:
    """``T`` as a float64 ``(..., 4, 4)`` array; raises :class:`GeometryError`
    when the shape, the last row or finiteness is wrong."""
    a = np.asarray(T, dtype=np.float64)
    if a.shape[-2:] != (4, 4):
        raise GeometryError(f"{field}: expected shape (..., 4, 4), got {a.shape}", field=field)
    if not np.all(np.isfinite(a)):
        raise GeometryError(f"{field}: expected finite values", field=field)
    if not np.allclose(a[..., 3, :], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise GeometryError(f"{field}: expected last row (0, 0, 0, 1), got {a[..., 3, :].tolist()}", field=field)
    return a


def check_points(pts: ArrayLike, field: str = "points") -> Array:
    """``pts`` as float64 ``(n, 3)`` (a single ``(3,)`` point becomes ``(1, 3)``)."""
    a = np.asarray(pts, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3:
        raise GeometryError(f"{field}: expected shape (n, 3), got {a.shape}", field=field)
    return a


def matrix_from_rotation_translation(rotation: ArrayLike, translation: ArrayLike) -> Array:
    """``(..., 4, 4)`` from rotations ``(..., 3, 3)`` and translations ``(..., 3)``."""
    r = np.asarray(rotation, dtype=np.float64)
    t = np.asarray(translation, dtype=np.float64)
    shape = np.broadcast_shapes(r.shape[:-2], t.shape[:-1])
    T = np.zeros((*shape, 4, 4))
    T[..., :3, :3] = r
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def matrix_from_pose(position: ArrayLike, quat_xyzw: ArrayLike) -> Array:
    """``T_parent_child`` ``(4, 4)`` (or ``(..., 4, 4)``) from a position and a quaternion (x, y, z, w)."""
    return matrix_from_rotation_translation(matrix_from_quat(quat_xyzw), position)


def matrices_from_poses(positions: ArrayLike, quats_xyzw: ArrayLike) -> Array:
    """Batch form: ``(n, 4, 4)`` from positions ``(n, 3)`` and quaternions ``(n, 4)``."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(quats_xyzw, dtype=np.float64).reshape(-1, 4)
    if p.shape[0] != q.shape[0]:
        raise GeometryError(f"poses: {p.shape[0]} positions but {q.shape[0]} quaternions", field="quats_xyzw")
    return matrix_from_pose(p, q)


def pose_from_matrix(T: ArrayLike) -> tuple[Array, Array]:
    """``(position (3,), quat_xyzw (4,))`` of ``T`` (batch shapes pass through)."""
    a = check_transform(T)
    return a[..., :3, 3].copy(), quat_from_matrix(a[..., :3, :3])


def poses_from_matrices(Ts: ArrayLike) -> tuple[Array, Array]:
    """Batch form: ``(positions (n, 3), quats_xyzw (n, 4))`` of ``(n, 4, 4)``."""
    a = check_transform(Ts).reshape(-1, 4, 4)
    return pose_from_matrix(a)


def invert_transform(T: ArrayLike) -> Array:
    """``T_b_a`` from ``T_a_b`` (rigid inverse, no matrix inversion); batch-aware."""
    a = np.asarray(T, dtype=np.float64)
    r_t = np.swapaxes(a[..., :3, :3], -1, -2)
    t = a[..., :3, 3]
    return matrix_from_rotation_translation(r_t, -np.einsum("...ij,...j->...i", r_t, t))


invert_transforms = invert_transform


def concat(*Ts: ArrayLike) -> Array:
    """``T_0 @ T_1 @ ...`` (e.g. ``concat(T_map_base, T_base_cam)`` is ``T_map_cam``)."""
    if not Ts:
        return np.eye(4)
    out = np.asarray(Ts[0], dtype=np.float64)
    for T in Ts[1:]:
        out = out @ np.asarray(T, dtype=np.float64)
    return out


def transform_points(T_a_b: ArrayLike, pts_b: ArrayLike) -> Array:
    """Points ``(n, 3)`` in ``b`` -> ``(n, 3)`` in ``a``. ``T_a_b`` is ``(4, 4)``."""
    T = np.asarray(T_a_b, dtype=np.float64)
    p = np.asarray(pts_b, dtype=np.float64)
    out: Array = p @ T[:3, :3].T + T[:3, 3]
    return out


def transform_points_f32(T_a_b: ArrayLike, pts_b: NDArray[np.float32]) -> NDArray[np.float32]:
    """:func:`transform_points` in float32 (sensor clouds): ``(n, 3)`` -> ``(n, 3)``."""
    T = np.asarray(T_a_b, dtype=np.float32)
    out: NDArray[np.float32] = pts_b @ T[:3, :3].T
    out += T[:3, 3]
    return out


def rotate_vectors(T_a_b: ArrayLike, v_b: ArrayLike) -> Array:
    """Directions ``(n, 3)`` in ``b`` -> ``(n, 3)`` in ``a`` (rotation only)."""
    T = np.asarray(T_a_b, dtype=np.float64)
    out: Array = np.asarray(v_b, dtype=np.float64) @ T[:3, :3].T
    return out


def matrix_from_yaw(yaw: float, translation: ArrayLike = (0.0, 0.0, 0.0)) -> Array:
    """A gravity-aligned transform: rotation ``yaw`` about +z, then ``translation``."""
    return matrix_from_pose(translation, quat_from_yaw(yaw))


def yaw_of_transform(T: ArrayLike) -> float:
    """Heading of ``T``'s x axis projected on the floor (radians)."""
    a = np.asarray(T, dtype=np.float64)
    return float(np.arctan2(a[1, 0], a[0, 0]))


def level_transform(T: ArrayLike) -> Array:
    """``T`` with its rotation reduced to its yaw (pitch and roll dropped)."""
    a = check_transform(T)
    return matrix_from_yaw(yaw_of_transform(a), a[:3, 3])


def interpolate_transform(T0: ArrayLike, T1: ArrayLike, t: float) -> Array:
    """Linear in translation, slerp in rotation; ``t=0`` gives ``T0``, ``t=1`` gives ``T1``."""
    p0, q0 = pose_from_matrix(T0)
    p1, q1 = pose_from_matrix(T1)
    return matrix_from_pose(p0 + (p1 - p0) * t, quat_slerp(q0, q1, t))


def transform_error(T_a: ArrayLike, T_b: ArrayLike) -> tuple[float, float]:
    """``(translation distance m, rotation angle rad)`` between two transforms."""
    a = np.asarray(T_a, dtype=np.float64)
    b = np.asarray(T_b, dtype=np.float64)
    d = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    r = a[:3, :3].T @ b[:3, :3]
    c = (np.trace(r) - 1.0) / 2.0
    return d, float(np.arccos(np.clip(c, -1.0, 1.0)))


# --------------------------------------------------------------------------- protocol values


def matrix_from_pose_msg(pose: Pose) -> Array:
    """``T_parent_child`` ``(4, 4)`` of a protocol :class:`~sarw_edge.protocol.frames.Pose`."""
    return matrix_from_pose(pose.position, check_quat(pose.orientation, "pose.orientation"))


def pose_msg_from_matrix(T: ArrayLike) -> Pose:
    """A protocol :class:`~sarw_edge.protocol.frames.Pose` of ``T`` ``(4, 4)``."""
    p, q = pose_from_matrix(T)
    return Pose(
        position=(float(p[0]), float(p[1]), float(p[2])),
        orientation=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
    )


def _unit_quat(q: tuple[float, float, float, float], field: str) -> tuple[float, float, float, float]:
    """``q`` normalised, in plain floats; a non-finite or zero one is
    :func:`check_quat`'s error."""
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (1e-9 <= n < math.inf):  # False for nan too, and for a norm whose square overflows
        m = max(abs(x), abs(y), abs(z), abs(w))
        if not (0.0 < m < math.inf) or n < 1e-9:
            check_quat(q, field)  # raises, naming what is wrong
        x, y, z, w = x / m, y / m, z / m, w / m  # huge but finite: scaled first
        n = math.sqrt(x * x + y * y + z * z + w * w)
    return x / n, y / n, z / n, w / n


def compose_pose_msgs(a: Pose, b: Pose) -> Pose:
    """The pose of ``T_a @ T_b`` (``b`` given in ``a``'s frame, seen from
    ``a``'s parent), as :func:`pose_msg_from_matrix` of the matrix product
    gives it (the orientation normalised, ``w >= 0``), in plain floats: one
    pose costs a few microseconds here against about 120 through matrices,
    which a hologram move from a headset pays on its way to the coordinator.
    A non-finite or zero orientation is a :class:`GeometryError` naming
    ``pose.orientation``."""
    ax, ay, az, aw = _unit_quat(a.orientation, "pose.orientation")
    bx, by, bz, bw = _unit_quat(b.orientation, "pose.orientation")
    # b's position rotated by a: v + 2w (u x v) + 2 u x (u x v), u the vector part
    vx, vy, vz = b.position
    tx, ty, tz = 2.0 * (ay * vz - az * vy), 2.0 * (az * vx - ax * vz), 2.0 * (ax * vy - ay * vx)
    px = a.position[0] + vx + aw * tx + (ay * tz - az * ty)
    py = a.position[1] + vy + aw * ty + (az * tx - ax * tz)
    pz = a.position[2] + vz + aw * tz + (ax * ty - ay * tx)
    qx = aw * bx + ax * bw + ay * bz - az * by
    qy = aw * by - ax * bz + ay * bw + az * bx
    qz = aw * bz + ax * by - ay * bx + az * bw
    qw = aw * bw - ax * bx - ay * by - az * bz
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if qw < 0.0:
        n = -n
    for v in (px, py, pz):
        if not math.isfinite(v):
            raise GeometryError(f"pose.position: expected finite values, got {[px, py, pz]}", field="pose.position")
    return Pose(position=(px, py, pz), orientation=(qx / n, qy / n, qz / n, qw / n))


def invert_pose_msg(a: Pose) -> Pose:
    """The pose of ``inv(T_a)``, as :func:`compose_pose_msgs` gives poses."""
    x, y, z, w = _unit_quat(a.orientation, "pose.orientation")
    inverse_rotation = Pose(position=(0.0, 0.0, 0.0), orientation=(-x, -y, -z, w))
    p = compose_pose_msgs(inverse_rotation, Pose(position=a.position, orientation=(0.0, 0.0, 0.0, 1.0)))
    return Pose(position=(-p.position[0], -p.position[1], -p.position[2]), orientation=p.orientation)


def matrix_from_transform_msg(ts: TransformStamped) -> Array:
    """``T_parent_child`` of a protocol :class:`~sarw_edge.protocol.frames.TransformStamped`."""
    return matrix_from_pose(ts.translation, check_quat(ts.rotation, "rotation"))


def transform_msg_from_matrix(parent: str, child: str, stamp: float, T_parent_child: ArrayLike) -> TransformStamped:
    """A protocol :class:`~sarw_edge.protocol.frames.TransformStamped` of ``T_parent_child``."""
    p, q = pose_from_matrix(T_parent_child)
    return TransformStamped(
        parent=parent,
        child=child,
        stamp=float(stamp),
        translation=(float(p[0]), float(p[1]), float(p[2])),
        rotation=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
    )
