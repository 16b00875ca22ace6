"""Geometry of the scene's primitives: a headset's view frustum, a model as a
mesh, a pose message as a primitive pose."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sarw_edge.holograms import HologramModel
from sarw_edge.protocol.frames import Pose, TransformStamped
from sarw_edge.sceneview.primitives import Color, Mesh, Pose3, Transform
from sarw_edge.vpt.fov import Fov


def frustum_points(fov: Fov, far: float, near: float = 0.0) -> NDArray[np.float64]:
    """The edges of a rectangular view frustum in the head frame (x forward,
    y left, z up) as a line list: four rays from the eye (or from the near
    plane) to the far plane and the far plane's rectangle (16 points)."""
    th, tv = fov.tan_half

    def corners(d: float) -> list[tuple[float, float, float]]:
        return [(d, d * th, d * tv), (d, -d * th, d * tv), (d, -d * th, -d * tv), (d, d * th, -d * tv)]

    far_c = corners(far)
    near_c = corners(near) if near > 0 else [(0.0, 0.0, 0.0)] * 4
    pts: list[tuple[float, float, float]] = []
    for a, b in zip(near_c, far_c, strict=True):
        pts += [a, b]
    for i in range(4):
        pts += [far_c[i], far_c[(i + 1) % 4]]
    return np.asarray(pts, dtype=np.float64)


def model_mesh(model: HologramModel, color: Color) -> Mesh:
    """A hologram model as a mesh in its own frame, with its own colours."""
    return Mesh(
        vertices=np.ascontiguousarray(model.vertices, dtype=np.float32),
        faces=np.ascontiguousarray(model.faces, dtype=np.uint32),
        color=color,
        vertex_colors=np.ascontiguousarray(model.vertex_colors, dtype=np.uint8),
        override_color=False,
    )


def tinted(mesh: Mesh, color: Color, override: bool) -> Mesh:
    """The same arrays in another colour (no copy)."""
    return Mesh(mesh.vertices, mesh.faces, color, mesh.pose, mesh.vertex_colors, override)


def pose3(pose: Pose) -> Pose3:
    return Pose3(tuple(map(float, pose.position)), tuple(map(float, pose.orientation)))  # type: ignore[arg-type]


def transform_of(parent: str, child: str, stamp: float, pose: Pose) -> Transform:
    p = pose3(pose)
    return Transform(parent, child, stamp, p.position, p.orientation)


def transform_from_msg(t: TransformStamped) -> Transform:
    return Transform(
        t.parent,
        t.child,
        float(t.stamp),
        tuple(map(float, t.translation)),  # type: ignore[arg-type]
        tuple(map(float, t.rotation)),  # type: ignore[arg-type]
    )


def transform_from_matrix(parent: str, child: str, stamp: float, T: NDArray[np.float64]) -> Transform:
    from sarw_edge.geometry import pose_from_matrix

    p, q = pose_from_matrix(T)
    return Transform(parent, child, stamp, tuple(map(float, p)), tuple(map(float, q)))  # type: ignore[arg-type]


def finite(values: tuple[float, ...]) -> bool:
    return all(math.isfinite(v) for v in values)
