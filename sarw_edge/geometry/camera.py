"""Cameras: the optical frame convention and a vectorised pinhole model with
OpenCV's distortion (``k1 k2 p1 p2 [k3]``).

Frame convention (REP-103 ``*_optical``): a robot's ``camera`` frame — the one
its clouds, keypoints and images live in — is the *optical* frame: z forward
(the viewing direction), x right, y down. ``T_base_cam`` (a robot's device
file) is the pose of that optical frame on the robot; build it with
:func:`camera_mount`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import GeometryError
from sarw_edge.geometry.quaternions import matrix_from_quat, quat_from_rpy
from sarw_edge.geometry.transforms import matrix_from_rotation_translation
from sarw_edge.protocol.frames import CameraInfo

Array = NDArray[np.float64]

#: ``R_body_optical``: the optical axes (x right, y down, z forward) in a body
#: frame (x forward, y left, z up); its columns are the optical axes
R_BODY_OPTICAL: Array = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def camera_mount(position: ArrayLike, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0) -> NDArray[np.float64]:
    """``T_base_cam`` of an optical frame whose body (x forward, z up) sits at
    ``position`` on the base, turned by ROS roll/pitch/yaw (pitch > 0 looks down)."""
    r_base_body = matrix_from_quat(quat_from_rpy(roll, pitch, yaw))
    return matrix_from_rotation_translation(r_base_body @ R_BODY_OPTICAL, position)


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of an image ``width`` x ``height``; ``distortion`` is OpenCV's
    ``(k1, k2, p1, p2[, k3])`` (empty: none)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise GeometryError(f"camera size: expected > 0, got {self.width}x{self.height}", field="width")
        if not (self.fx > 0 and self.fy > 0):
            raise GeometryError(f"camera fx, fy: expected > 0, got {self.fx}, {self.fy}", field="fx")
        if len(self.distortion) not in (0, 4, 5, 8):
            raise GeometryError(
                f"camera distortion: expected 0, 4, 5 or 8 coefficients, got {len(self.distortion)}",
                field="distortion",
            )

    @classmethod
    def from_info(cls, info: CameraInfo) -> PinholeCamera:
        return cls(info.width, info.height, info.fx, info.fy, info.cx, info.cy, tuple(info.distortion))

    @property
    def matrix(self) -> Array:
        """``M_p`` (3, 3): ``P_s ~ M_p P_c``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def _coeffs(self) -> tuple[float, float, float, float, float]:
        d = [*self.distortion, 0.0, 0.0, 0.0, 0.0, 0.0][:5]
        return d[0], d[1], d[2], d[3], d[4]

    def distort(
        self, x: NDArray[np.floating], y: NDArray[np.floating]
    ) -> tuple[NDArray[np.floating], NDArray[np.floating]]:
        """Normalised coordinates -> distorted normalised coordinates (OpenCV model)."""
        if not self.distortion or not any(self.distortion):
            return x, y
        k1, k2, p1, p2, k3 = self._coeffs()
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return xd, yd

    def undistort(self, xd: Array, yd: Array, iterations: int = 8) -> tuple[Array, Array]:
        """Inverse of :meth:`distort` by fixed-point iteration (as OpenCV's ``undistortPoints``)."""
        if not self.distortion or not any(self.distortion):
            return xd, yd
        k1, k2, p1, p2, k3 = self._coeffs()
        x, y = xd.copy(), yd.copy()
        for _ in range(iterations):
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
            dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
            x = (xd - dx) / radial
            y = (yd - dy) / radial
        return x, y

    def project(self, pts_cam: ArrayLike) -> tuple[NDArray[np.floating], NDArray[np.floating]]:
        """Points ``(n, 3)`` in the optical frame -> ``(uv (n, 2) pixels, z (n,))``.
        Points with ``z <= 0`` get ``uv`` NaN (behind the camera). float32
        points are projected in float32 (sensor-rate paths), others in float64."""
        a = np.asarray(pts_cam)
        p: NDArray[np.floating] = (
            a.reshape(-1, 3) if a.dtype == np.float32 else np.asarray(a, dtype=np.float64).reshape(-1, 3)
        )
        dt = p.dtype
        z: NDArray[np.floating] = p[:, 2]
        with np.errstate(invalid="ignore", divide="ignore"):
            inv: NDArray[np.floating] = np.where(z > 1e-9, 1.0 / z, np.nan).astype(dt, copy=False)
        x, y = self.distort(p[:, 0] * inv, p[:, 1] * inv)
        uv = np.empty((p.shape[0], 2), dt)
        uv[:, 0] = self.fx * x + self.cx
        uv[:, 1] = self.fy * y + self.cy
        return uv, z

    def deproject(self, uv: ArrayLike, depth: ArrayLike) -> Array:
        """Pixels ``(n, 2)`` with depths ``(n,)`` (m along z) -> points ``(n, 3)`` in the optical frame."""
        q = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        z = np.asarray(depth, dtype=np.float64).reshape(-1)
        x, y = self.undistort((q[:, 0] - self.cx) / self.fx, (q[:, 1] - self.cy) / self.fy)
        return np.stack([x * z, y * z, z], axis=1)
