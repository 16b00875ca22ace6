"""Unity <-> ROS axes (ros-sharp ``TransformExtensions.cs``).

Unity is left-handed, y up, z forward; ROS is right-handed, x forward, z up.
The axis change is a reflection (determinant -1), so a converted mesh also
swaps its triangle winding to keep its outward normals outward. All functions
broadcast over ``(..., 3)`` / ``(..., 4)``, except the ``pose_*`` pair, which
takes one pose in plain floats (a gateway converts one per message)::

    position   Unity -> ROS: (z_u, -x_u, y_u)        ROS -> Unity: (-y_r, z_r, x_r)
    quaternion Unity -> ROS: (-z_u, x_u, -y_u, w_u)  ROS -> Unity: (y_r, -z_r, -x_r, w_r)
    scale      Unity -> ROS: (z_u, x_u, y_u)         ROS -> Unity: (y_r, z_r, x_r)

Only the gateway calls these; nothing inside the runtime sees Unity axes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import GeometryError

Array = NDArray[np.float64]

#: the linear map of positions, ``p_ros = UNITY_TO_ROS @ p_unity`` (det -1)
UNITY_TO_ROS: Array = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _vec(v: ArrayLike, n: int, field: str) -> Array:
    a = np.asarray(v, dtype=np.float64)
    if a.shape[-1:] != (n,):
        raise GeometryError(f"{field}: expected shape (..., {n}), got {a.shape}", field=field)
    return a


def position_ros_from_unity(p_u: ArrayLike) -> Array:
    a = _vec(p_u, 3, "position")
    return np.stack([a[..., 2], -a[..., 0], a[..., 1]], axis=-1)


def position_unity_from_ros(p_r: ArrayLike) -> Array:
    a = _vec(p_r, 3, "position")
    return np.stack([-a[..., 1], a[..., 2], a[..., 0]], axis=-1)


def quat_ros_from_unity(q_u: ArrayLike) -> Array:
    """Unity (x, y, z, w) -> ROS (x, y, z, w)."""
    a = _vec(q_u, 4, "quaternion")
    return np.stack([-a[..., 2], a[..., 0], -a[..., 1], a[..., 3]], axis=-1)


def quat_unity_from_ros(q_r: ArrayLike) -> Array:
    """ROS (x, y, z, w) -> Unity (x, y, z, w)."""
    a = _vec(q_r, 4, "quaternion")
    return np.stack([a[..., 1], -a[..., 2], -a[..., 0], a[..., 3]], axis=-1)


Vec3 = tuple[float, float, float]
Quat4 = tuple[float, float, float, float]


def pose_ros_from_unity(p_u: tuple[float, ...], q_u: tuple[float, ...]) -> tuple[Vec3, Quat4]:
    """One pose's position and quaternion, Unity -> ROS, in plain floats."""
    (x, y, z), (qx, qy, qz, qw) = map(float, p_u), map(float, q_u)
    return (z, -x, y), (-qz, qx, -qy, qw)


def pose_unity_from_ros(p_r: tuple[float, ...], q_r: tuple[float, ...]) -> tuple[Vec3, Quat4]:
    """One pose's position and quaternion, ROS -> Unity, in plain floats."""
    (x, y, z), (qx, qy, qz, qw) = map(float, p_r), map(float, q_r)
    return (-y, z, x), (qy, -qz, -qx, qw)


def scale_ros_from_unity(s_u: ArrayLike) -> Array:
    a = _vec(s_u, 3, "scale")
    return np.stack([a[..., 2], a[..., 0], a[..., 1]], axis=-1)


def scale_unity_from_ros(s_r: ArrayLike) -> Array:
    a = _vec(s_r, 3, "scale")
    return np.stack([a[..., 1], a[..., 2], a[..., 0]], axis=-1)


def _faces(faces: ArrayLike) -> NDArray[np.int64]:
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3:
        raise GeometryError(f"faces: expected shape (m, 3), got {f.shape}", field="faces")
    return f.astype(np.int64)


def mesh_ros_from_unity(vertices_u: ArrayLike, faces_u: ArrayLike) -> tuple[Array, NDArray[np.int64]]:
    """A Unity mesh ``(n, 3)`` vertices, ``(m, 3)`` faces -> the ROS mesh, winding swapped."""
    f = _faces(faces_u)
    return position_ros_from_unity(vertices_u), f[:, [0, 2, 1]]


def mesh_unity_from_ros(vertices_r: ArrayLike, faces_r: ArrayLike) -> tuple[Array, NDArray[np.int64]]:
    """A ROS mesh -> the Unity mesh, winding swapped."""
    f = _faces(faces_r)
    return position_unity_from_ros(vertices_r), f[:, [0, 2, 1]]
