"""A simulated RGB-D camera (a Kinect v2 at low resolution) and a simulated
person detector on it.

The camera frame is the optical frame (z forward, x right, y down;
:mod:`sarw_edge.geometry.camera`). Depth is the first hit of a ray through
each pixel centre against the room's real surfaces (holograms are virtual:
the camera does not see them; the augmentation nodes add them). Colour is a
flat shade per surface class (floor, walls, furniture) darkened with
distance: enough for the augmentation and the displays, not a renderer.

Kinect v2 figures (Microsoft's specification, approximate): colour field of
view 84.1 x 53.8 deg, depth range 0.5-4.5 m.

The detector reports, for each human whose eyes the camera sees within its
range and field of view and not hidden by a real surface, the left eye,
right eye, nose and neck in the camera frame with Gaussian noise
(``noise_m``, default 2 cm as in the shared-perception issue's tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sarw_edge.geometry.camera import camera_mount
from sarw_edge.geometry.head import LEFT_EYE, NECK, NOSE, RIGHT_EYE
from sarw_edge.protocol.frames import Detection, Keypoint, KeypointSpace
from sarw_edge.vpt.raycast import RayCaster

FloatArray = NDArray[np.float64]

FLOOR_RGB = np.array([150, 120, 90], dtype=np.float64)
WALL_RGB = np.array([200, 200, 195], dtype=np.float64)
FURNITURE_RGB = np.array([120, 90, 60], dtype=np.float64)


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera of ``width`` x ``height`` pixels with the given
    horizontal field of view (square pixels)."""

    width: int = 64
    height: int = 40
    hfov_deg: float = 84.1
    max_range: float = 4.5
    min_range: float = 0.5

    @property
    def fx(self) -> float:
        return (self.width / 2) / math.tan(math.radians(self.hfov_deg) / 2)

    @property
    def cx(self) -> float:
        return self.width / 2 - 0.5

    @property
    def cy(self) -> float:
        return self.height / 2 - 0.5

    def rays(self) -> FloatArray:
        """(h * w, 3) unit directions in the optical frame, row-major."""
        u, v = np.meshgrid(np.arange(self.width), np.arange(self.height))
        d = np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fx, np.ones_like(u, dtype=np.float64)], -1)
        d = d.reshape(-1, 3)
        return np.asarray(d / np.linalg.norm(d, axis=1, keepdims=True), dtype=np.float64)


#: the camera on a TurtleBot2: 0.45 m up, level (``T_base_cam``)
DEFAULT_MOUNT = camera_mount((0.10, 0.0, 0.45))


@dataclass(frozen=True, eq=False)
class Frame:
    """One RGB-D frame: ``points`` (n, 3) float32 in the camera frame, ``colors``
    (n, 3) uint8, ``depth_mm`` (h, w) uint16 (0: no return), ``rgb`` (h, w, 3)."""

    points: NDArray[np.float32]
    colors: NDArray[np.uint8]
    depth_mm: NDArray[np.uint16]
    rgb: NDArray[np.uint8]


def render(caster: RayCaster, model: CameraModel, T_map_cam: FloatArray, room_height: float) -> Frame:
    """Ray-cast one frame from the camera at ``T_map_cam`` (4, 4)."""
    dirs_cam = model.rays()
    R, t = T_map_cam[:3, :3], T_map_cam[:3, 3]
    dirs_map = dirs_cam @ R.T
    dist = caster.first_hit_distance(t, dirs_map)
    ok = np.isfinite(dist) & (dist >= model.min_range) & (dist <= model.max_range)
    hit_z = t[2] + dist * dirs_map[:, 2]
    shade = np.where(
        hit_z[:, None] < 0.01, FLOOR_RGB, np.where(hit_z[:, None] > room_height - 0.02, WALL_RGB, FURNITURE_RGB)
    )
    # walls: rays that ended far and high are walls; keep it simple, by distance
    shade = np.where((dist[:, None] > 2.0) & (hit_z[:, None] >= 0.01), WALL_RGB, shade)
    fade = np.clip(1.1 - np.nan_to_num(dist, posinf=model.max_range) / (2 * model.max_range), 0.3, 1.0)
    rgb = (shade * fade[:, None]).astype(np.uint8)
    rgb[~ok] = 0
    z_cam = np.where(ok, dist * dirs_cam[:, 2], 0.0)
    depth = np.round(z_cam * 1000.0).astype(np.uint16).reshape(model.height, model.width)
    pts = (dirs_cam[ok] * dist[ok, None]).astype(np.float32)
    return Frame(pts, rgb[ok], depth, rgb.reshape(model.height, model.width, 3))


def head_keypoints(T_map_head: FloatArray) -> dict[str, FloatArray]:
    """Eyes, nose and neck of a head at ``T_map_head`` (4, 4), in ``map``
    (interpupillary distance 63 mm, Dodgson 2004; nose 9 cm forward and 4 cm
    down; neck 16 cm below the eyes and 6 cm back; approximate). The eyes and
    nose turn with the whole head; the neck only with its yaw (it stays below
    the eyes when the head pitches)."""
    R = T_map_head[:3, :3]
    t = T_map_head[:3, 3]
    yaw = math.atan2(R[1, 0], R[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    R_yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return {
        LEFT_EYE: R @ np.array([0.0, 0.0315, 0.0]) + t,
        RIGHT_EYE: R @ np.array([0.0, -0.0315, 0.0]) + t,
        NOSE: R @ np.array([0.09, 0.0, -0.04]) + t,
        NECK: R_yaw @ np.array([-0.06, 0.0, -0.16]) + t,
    }


def detect_heads(
    caster: RayCaster,
    model: CameraModel,
    T_map_cam: FloatArray,
    heads: dict[str, FloatArray],
    rng: np.random.Generator,
    noise_m: float = 0.02,
) -> list[Detection]:
    """Detections of the heads (id -> T_map_head) the camera sees. Anonymous:
    the order is shuffled and no id travels."""
    T_cam_map = np.linalg.inv(T_map_cam)
    out = []
    for hid in sorted(heads):
        kp = head_keypoints(heads[hid])
        eye_mid = (kp[LEFT_EYE] + kp[RIGHT_EYE]) / 2
        p_cam = T_cam_map[:3, :3] @ eye_mid + T_cam_map[:3, 3]
        if not (model.min_range <= p_cam[2] <= model.max_range):
            continue
        u = model.fx * p_cam[0] / p_cam[2] + model.cx
        v = model.fx * p_cam[1] / p_cam[2] + model.cy
        if not (0 <= u < model.width and 0 <= v < model.height):
            continue
        if bool(caster.occluded(T_map_cam[:3, 3], eye_mid[None, :], 0.05)[0]):
            continue
        points = []
        for name in (LEFT_EYE, RIGHT_EYE, NOSE, NECK):
            q = T_cam_map[:3, :3] @ kp[name] + T_cam_map[:3, 3] + rng.normal(0.0, noise_m, 3)
            points.append(Keypoint(name, (float(q[0]), float(q[1]), float(q[2])), 0.9))
        out.append(Detection(points, KeypointSpace.CAMERA))
    order = rng.permutation(len(out))
    return [out[i] for i in order]
