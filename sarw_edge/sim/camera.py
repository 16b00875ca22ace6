"""A simulated RGB-D camera (a Kinect v2 at low resolution) and a simulated
person detector on it.

The camera frame is the optical frame (z forward, x right, y down;
:mod:`sarw_edge.geometry.camera`). Depth is the first hit of a ray through
each pixel centre against the room's real surfaces (holograms are virtual:
the camera does not see them; the augmentation nodes add them). Colour is a
flat shade per surface class (floor, walls, furniture) darkened with
distance: enough for the augmentation and the displays, not a renderer.
Humans passed as ``people`` are drawn as a photograph of a person
(:mod:`sarw_edge.sim.photo`), so that a real person detector finds them.

Kinect v2 figures (Microsoft's specification, approximate): colour field of
view 84.1 x 53.8 deg, depth range 0.5-4.5 m.

The detector reports, for each human whose eyes the camera sees within its
range and field of view and not hidden by a real surface, the left eye,
right eye, nose and neck in the camera frame with Gaussian noise
(``noise_m``, default 2 cm as in the shared-perception issue's tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from sarw_edge.geometry.camera import camera_mount
from sarw_edge.geometry.head import LEFT_EYE, NECK, NOSE, RIGHT_EYE
from sarw_edge.protocol.frames import Detection, Keypoint, KeypointSpace
from sarw_edge.sim.photo import MAX_FACING_DEG, draw_people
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


def render(
    caster: RayCaster,
    model: CameraModel,
    T_map_cam: FloatArray,
    room_height: float,
    people: dict[str, FloatArray] | None = None,
    room_step: int = 1,
    max_facing_deg: float = MAX_FACING_DEG,
) -> Frame:
    """Ray-cast one frame from the camera at ``T_map_cam`` (4, 4).

    ``people`` (id -> T_map_head) are drawn into it at full resolution as a
    photograph of a person (:func:`sarw_edge.sim.photo.draw_people`).
    ``room_step`` > 1 casts the room's rays on every ``room_step``-th pixel
    of each row and column and repeats them (the room is flat shades; a
    detector needs the people sharp, not the walls); the cloud then has one
    point per cast ray, taken from the final image (people included)."""
    s = int(room_step)
    if s < 1 or model.width % s or model.height % s:
        raise ValueError(f"room_step {room_step}: expected a divisor of {model.width} and {model.height}")
    cast = model if s == 1 else replace(model, width=model.width // s, height=model.height // s)
    dirs_cam = cast.rays()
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
    depth = np.round(z_cam * 1000.0).astype(np.uint16).reshape(cast.height, cast.width)
    image = rgb.reshape(cast.height, cast.width, 3)
    if s > 1:
        image = np.ascontiguousarray(np.repeat(np.repeat(image, s, axis=0), s, axis=1))
        depth = np.ascontiguousarray(np.repeat(np.repeat(depth, s, axis=0), s, axis=1))
    drawn = people and draw_people(
        image,
        depth,
        model.fx,
        model.fx,
        model.cx,
        model.cy,
        T_map_cam,
        people,
        max_facing_deg=max_facing_deg,
        min_range=model.min_range,
    )
    if not drawn and s == 1:
        pts = (dirs_cam[ok] * dist[ok, None]).astype(np.float32)
        return Frame(pts, rgb[ok], depth, image)
    # the cloud from the final image, at the cast rays' pixels (their centres
    # in the full image), each ray scaled to that pixel's z
    rows = np.arange(cast.height) * s + s // 2
    cols = np.arange(cast.width) * s + s // 2
    z_mm = depth[np.ix_(rows, cols)].reshape(-1)
    colours = image[np.ix_(rows, cols)].reshape(-1, 3)
    u, v = np.meshgrid(cols.astype(np.float64), rows.astype(np.float64))
    rays = np.stack([(u - model.cx) / model.fx, (v - model.cy) / model.fx, np.ones_like(u)], -1).reshape(-1, 3)
    keep = z_mm > 0
    pts = (rays[keep] * (z_mm[keep].astype(np.float64) / 1000.0)[:, None]).astype(np.float32)
    return Frame(pts, np.ascontiguousarray(colours[keep]), depth, image)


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
