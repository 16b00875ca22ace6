"""People in a simulated camera's images, as a photograph of a real person.

A simulated human is drawn into the colour and depth images of
:func:`sarw_edge.sim.camera.render` as a flat, upright photograph of a real
person's upper body (:class:`PersonPhoto`, shipped in ``data/people``: a cut
out of scikit-image's ``astronaut.png`` with her eyes, nose, ears and neck
labelled), so that a real person detector sees a person where the human is.

Placement: the photograph stands in the plane through the head's eyes
across its facing (the head's yaw; pitch and roll are not shown), its
labelled eye midpoint on the head's, at the scale its labelled eyes give
(63 mm apart). It turns with the head: seen obliquely, it is foreshortened
as a flat picture is; when the camera is more than ``max_facing_deg`` (60
by default) off the head's facing, the person is not drawn at all (a
photograph has no profile, and the detector is to find nobody then).

Depth matches the picture: every pixel the photograph covers gets the
distance to its plane, nearer surfaces of the room hide it (depth test per
pixel), and the point cloud is rebuilt from the final depth. Far people are
drawn from a copy of the photograph shrunk with area averaging to about
their size in the image, so a person 4 m away is not an aliased scatter of
pixels.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cache
from importlib import resources

import cv2
import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ValidationError

FloatArray = NDArray[np.float64]

#: beyond this angle between the head's facing and the camera, nobody is drawn
MAX_FACING_DEG = 60.0


@dataclass(frozen=True, eq=False)
class PersonPhoto:
    """An RGBA photograph of a person (``rgba`` (h, w, 4) uint8, alpha 255 on
    the person), ``points``: labelled pixels (x, y) by name (``left_eye``,
    ``right_eye``, ``nose``, ``left_ear``, ``right_ear``, ``neck``),
    ``metres_per_pixel`` at the eyes' plane."""

    rgba: NDArray[np.uint8]
    points: dict[str, tuple[float, float]]
    metres_per_pixel: float

    @property
    def eye_middle(self) -> tuple[float, float]:
        (lx, ly), (rx, ry) = self.points["left_eye"], self.points["right_eye"]
        return ((lx + rx) / 2, (ly + ry) / 2)

    def offset_m(self, x: float, y: float) -> tuple[float, float]:
        """Pixel (x, y) of the photograph as (left, up) metres from the eyes'
        middle (the image's right is the person's left)."""
        ex, ey = self.eye_middle
        s = self.metres_per_pixel
        return ((x - ex) * s, -(y - ey) * s)


@cache
def astronaut() -> PersonPhoto:
    """The shipped photograph (``data/people/astronaut_upper.png``)."""
    folder = resources.files("sarw_edge.data") / "people"
    raw = np.frombuffer((folder / "astronaut_upper.png").read_bytes(), np.uint8)
    bgra = cv2.imdecode(raw, cv2.IMREAD_UNCHANGED)
    if bgra is None or bgra.ndim != 3 or bgra.shape[2] != 4:
        raise ValidationError("data/people/astronaut_upper.png", "an RGBA PNG", None if bgra is None else bgra.shape)
    meta = json.loads((folder / "astronaut_upper.json").read_text())
    points = {str(k): (float(v[0]), float(v[1])) for k, v in meta["points"].items()}
    rgba = np.ascontiguousarray(cv2.cvtColor(bgra, cv2.COLOR_BGRA2RGBA), dtype=np.uint8)
    return PersonPhoto(rgba, points, float(meta["metres_per_pixel"]))


def facing_deg(T_map_head: FloatArray, camera_position: FloatArray) -> float:
    """The horizontal angle between the head's facing and the direction from
    the head to the camera (0: looking straight at it)."""
    R, t = T_map_head[:3, :3], T_map_head[:3, 3]
    yaw = math.atan2(R[1, 0], R[0, 0])
    d = camera_position[:2] - t[:2]
    if not np.any(d):
        return 180.0
    off = math.atan2(float(d[1]), float(d[0])) - yaw
    return abs(math.degrees(math.atan2(math.sin(off), math.cos(off))))


def _yaw_frame(T_map_head: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(R, t) of the head's upright frame: its yaw only, at its eyes."""
    R = T_map_head[:3, :3]
    yaw = math.atan2(R[1, 0], R[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.asarray(T_map_head[:3, 3], np.float64)


def photo_point_in_map(photo: PersonPhoto, T_map_head: FloatArray, x: float, y: float) -> FloatArray:
    """Where pixel (x, y) of the photograph is in ``map`` when it stands for
    the head at ``T_map_head``."""
    R, t = _yaw_frame(T_map_head)
    left, up = photo.offset_m(x, y)
    return np.asarray(t + R @ np.array([0.0, left, up]), np.float64)


def draw_people(
    rgb: NDArray[np.uint8],
    depth_mm: NDArray[np.uint16],
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    T_map_cam: FloatArray,
    heads: dict[str, FloatArray],
    photo: PersonPhoto | None = None,
    max_facing_deg: float = MAX_FACING_DEG,
    min_range: float = 0.1,
) -> list[str]:
    """Draw each head (id -> T_map_head (4, 4)) facing the camera within
    ``max_facing_deg`` into ``rgb`` (h, w, 3) and ``depth_mm`` (h, w), in
    place; the ids drawn (some of them may still be hidden by the room)."""
    photo = photo or astronaut()
    h_img, w_img = depth_mm.shape
    T_cam_map = np.linalg.inv(T_map_cam)
    cam_pos = T_map_cam[:3, 3]
    ph, pw = photo.rgba.shape[:2]
    corners = [(0.0, 0.0), (float(pw), 0.0), (float(pw), float(ph)), (0.0, float(ph))]
    drawn = []
    for hid in sorted(heads):
        T_map_head = heads[hid]
        if facing_deg(T_map_head, cam_pos) > max_facing_deg:
            continue
        c_cam = np.array([T_cam_map[:3, :3] @ photo_point_in_map(photo, T_map_head, x, y) for x, y in corners])
        c_cam += T_cam_map[:3, 3]
        if np.any(c_cam[:, 2] <= min_range):
            continue
        uv = np.stack([fx * c_cam[:, 0] / c_cam[:, 2] + cx, fy * c_cam[:, 1] / c_cam[:, 2] + cy], axis=1)
        x0, y0 = max(math.floor(uv[:, 0].min()), 0), max(math.floor(uv[:, 1].min()), 0)
        x1, y1 = min(math.ceil(uv[:, 0].max()) + 1, w_img), min(math.ceil(uv[:, 1].max()) + 1, h_img)
        if x1 <= x0 or y1 <= y0:
            continue
        # shrink the photograph to about its size in the image before warping
        scale = max(float(np.linalg.norm(uv[1] - uv[0])) / pw, float(np.linalg.norm(uv[3] - uv[0])) / ph)
        src = photo.rgba
        if scale < 0.75:
            size = (max(round(pw * scale), 2), max(round(ph * scale), 2))
            src = np.asarray(cv2.resize(photo.rgba, size, interpolation=cv2.INTER_AREA), np.uint8)
        sh, sw = src.shape[:2]
        src_corners = np.array([(0, 0), (sw, 0), (sw, sh), (0, sh)], np.float32)
        dst = (uv - np.array([x0, y0])).astype(np.float32)
        H = cv2.getPerspectiveTransform(src_corners, dst)
        patch = cv2.warpPerspective(
            src, H, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        # the distance to the photograph's plane along each pixel's ray
        R, t = _yaw_frame(T_map_head)
        n_cam = T_cam_map[:3, :3] @ (R @ np.array([1.0, 0.0, 0.0]))
        p_cam = T_cam_map[:3, :3] @ t + T_cam_map[:3, 3]
        u, v = np.meshgrid(np.arange(x0, x1, dtype=np.float64), np.arange(y0, y1, dtype=np.float64))
        denom = n_cam[0] * (u - cx) / fx + n_cam[1] * (v - cy) / fy + n_cam[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            z = float(n_cam @ p_cam) / denom
        z_mm = np.where(np.isfinite(z) & (z > min_range), np.round(z * 1000.0), 0.0)
        room = depth_mm[y0:y1, x0:x1].astype(np.float64)
        show = (patch[..., 3] >= 128) & (z_mm > 0) & ((room == 0) | (z_mm < room))
        rgb[y0:y1, x0:x1][show] = patch[..., :3][show]
        depth_mm[y0:y1, x0:x1][show] = z_mm[show].astype(np.uint16)
        drawn.append(hid)
    return drawn
