"""The human head frame from a pose detector's keypoints (paper III-A).

Head frame (docs/architecture.md, "Frames and conventions"): origin between the eyes; z up, against
gravity; x the facing direction levelled to the horizontal (yaw only: pitch
and roll come from the headset); y = z x x, to the person's left.

The facing direction is the sum of two horizontal vectors whose lengths are
their baselines, so each counts by how well it is measured: the eye line
turned a quarter turn, ``(left_eye - right_eye) x up`` (the normal of the
eyes-neck plane, levelled), and, when the nose is seen, ``nose - mid_eyes``
levelled (the nose is in front of the eyes). With keypoint noise ``sigma``
the yaw's standard deviation is about ``sigma * sqrt(2 + 1.5 w^2) / |facing|``
(``w`` the nose's weight), returned
with each estimate so the alignment can weigh it.

Degenerate input is refused with :class:`GeometryError` and a reason:
missing keypoints, coincident eyes, an eye line along gravity, a neck not
below the eyes.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import GeometryError
from sarw_edge.geometry.camera import PinholeCamera
from sarw_edge.geometry.transforms import matrix_from_rotation_translation
from sarw_edge.protocol.frames import Detection, KeypointSpace

Array = NDArray[np.float64]

LEFT_EYE = "left_eye"
RIGHT_EYE = "right_eye"
NECK = "neck"
NOSE = "nose"


@dataclass(frozen=True)
class HeadLimits:
    """What a plausible head looks like (metres) and the keypoint noise assumed."""

    min_eye_distance: float = 0.02
    max_eye_distance: float = 0.20
    min_neck_drop: float = 0.03  # the neck at least this far below the eyes, along up
    max_neck_distance: float = 0.45
    min_score: float = 0.1
    keypoint_sigma: float = 0.02
    nose_weight: float = 1.0


DEFAULT_HEAD_LIMITS = HeadLimits()


@dataclass(frozen=True)
class HeadEstimate:
    """``T_cam_head`` (4, 4) and the yaw's standard deviation (radians)."""

    T_cam_head: Array
    yaw_sigma: float

    @property
    def position(self) -> Array:
        out: Array = self.T_cam_head[:3, 3]
        return out


def up_in_camera(T_map_cam: ArrayLike) -> Array:
    """The map's up (+z, against gravity) expressed in the camera frame: ``(3,)``."""
    T = np.asarray(T_map_cam, dtype=np.float64)
    out: Array = T[2, :3].copy()
    return out


def _level(v: Array, up: Array) -> Array:
    out: Array = v - (v @ up) * up
    return out


def head_from_points(
    left_eye: ArrayLike,
    right_eye: ArrayLike,
    neck: ArrayLike,
    up_cam: ArrayLike,
    nose: ArrayLike | None = None,
    limits: HeadLimits = DEFAULT_HEAD_LIMITS,
) -> HeadEstimate:
    """Head frame from 3D keypoints ``(3,)`` in the camera frame; ``up_cam`` is
    the up direction in the same frame (:func:`up_in_camera`)."""
    le = np.asarray(left_eye, dtype=np.float64)
    re = np.asarray(right_eye, dtype=np.float64)
    nk = np.asarray(neck, dtype=np.float64)
    up = np.asarray(up_cam, dtype=np.float64)
    for name, v in ((LEFT_EYE, le), (RIGHT_EYE, re), (NECK, nk), ("up", up)):
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise GeometryError(f"{name}: expected 3 finite coordinates, got {v.tolist()}", field=name)
    n_up = float(np.linalg.norm(up))
    if n_up < 1e-9:
        raise GeometryError("up: expected a non-zero gravity direction", field="up")
    up = up / n_up
    eye_line = le - re
    d_eyes = float(np.linalg.norm(eye_line))
    if d_eyes < limits.min_eye_distance:
        raise GeometryError(
            f"eyes: coincident (distance {d_eyes:.3f} m < {limits.min_eye_distance} m)",
            field=LEFT_EYE,
            cause="head:eyes",
        )
    if d_eyes > limits.max_eye_distance:
        raise GeometryError(
            f"eyes: too far apart for one head ({d_eyes:.3f} m > {limits.max_eye_distance} m)",
            field=LEFT_EYE,
            cause="head:eyes",
        )
    mid = 0.5 * (le + re)
    drop = float((mid - nk) @ up)
    if drop < limits.min_neck_drop:
        raise GeometryError(
            f"neck: expected at least {limits.min_neck_drop} m below the eyes, got {drop:.3f} m",
            field=NECK,
            cause="head:neck",
        )
    if float(np.linalg.norm(mid - nk)) > limits.max_neck_distance:
        raise GeometryError(
            f"neck: further than {limits.max_neck_distance} m from the eyes", field=NECK, cause="head:neck"
        )
    facing = np.cross(_level(eye_line, up), up)
    spread = 2.0  # variance factor of the facing vector's noise, in keypoint variances
    if nose is not None:
        ns = np.asarray(nose, dtype=np.float64)
        if ns.shape == (3,) and np.all(np.isfinite(ns)):
            facing = facing + limits.nose_weight * _level(ns - mid, up)
            spread += 1.5 * limits.nose_weight**2
    n_f = float(np.linalg.norm(facing))
    if n_f < 0.5 * limits.min_eye_distance:
        raise GeometryError(
            f"eyes: the eye line is along gravity (horizontal baseline {n_f:.3f} m)", field=LEFT_EYE, cause="head:eyes"
        )
    x = facing / n_f
    y = np.cross(up, x)
    R = np.stack([x, y, up], axis=1)
    sigma = float(np.arctan2(limits.keypoint_sigma * np.sqrt(spread), n_f))
    return HeadEstimate(matrix_from_rotation_translation(R, mid), sigma)


def _points(detection: Detection, limits: HeadLimits) -> dict[str, Array]:
    return {
        k.name: np.asarray(k.position, dtype=np.float64) for k in detection.keypoints if k.score >= limits.min_score
    }


def _require(pts: Mapping[str, object]) -> None:
    missing = [n for n in (LEFT_EYE, RIGHT_EYE, NECK) if n not in pts]
    if missing:
        raise GeometryError(
            f"keypoints: missing {', '.join(missing)} (or below the score threshold)",
            field=missing[0],
            cause="head:missing",
        )


def head_from_detection(
    detection: Detection, up_cam: ArrayLike, limits: HeadLimits = DEFAULT_HEAD_LIMITS
) -> HeadEstimate:
    """Head frame from a protocol detection with 3D keypoints (``space`` camera)."""
    if detection.space != KeypointSpace.CAMERA:
        raise GeometryError(
            f"detection.space: expected {KeypointSpace.CAMERA.value!r}, got {detection.space.value!r} "
            "(pixel keypoints need a depth image: head_from_pixels)",
            field="space",
        )
    pts = _points(detection, limits)
    _require(pts)
    return head_from_points(pts[LEFT_EYE], pts[RIGHT_EYE], pts[NECK], up_cam, pts.get(NOSE), limits)


def depth_at(depth_m: NDArray[np.floating], uv: ArrayLike, window: int = 2) -> Array:
    """Robust depth (m) at pixels ``(n, 2)``: the median of the valid (> 0,
    finite) depths in a ``(2 window + 1)^2`` window; NaN where none is valid.
    ``depth_m`` is (h, w) metres."""
    q = np.rint(np.asarray(uv, dtype=np.float64).reshape(-1, 2)).astype(np.int64)
    h, w = depth_m.shape
    offs = np.arange(-window, window + 1)
    us = np.clip(q[:, 0, None, None] + offs[None, None, :], 0, w - 1)
    vs = np.clip(q[:, 1, None, None] + offs[None, :, None], 0, h - 1)
    patch = depth_m[vs, us].astype(np.float64).reshape(len(q), -1)
    inside = (q[:, 0] >= 0) & (q[:, 0] < w) & (q[:, 1] >= 0) & (q[:, 1] < h)
    patch[~np.isfinite(patch) | (patch <= 0.0)] = np.nan
    patch[~inside] = np.nan
    with warnings.catch_warnings():  # all-NaN rows give NaN, as documented
        warnings.simplefilter("ignore", RuntimeWarning)
        out: Array = np.nanmedian(patch, axis=1)
    return out


def depth_image_m(pixels: NDArray[np.generic], encoding: str) -> NDArray[np.float32]:
    """A depth image as metres (h, w) float32 from ``16UC1`` (mm) or ``32FC1`` (m)."""
    if encoding == "16UC1":
        return pixels.astype(np.float32) * np.float32(0.001)
    if encoding == "32FC1":
        return pixels.astype(np.float32, copy=False)
    raise GeometryError(f"depth encoding: expected '16UC1' or '32FC1', got {encoding!r}", field="encoding")


def head_from_pixels(
    detection: Detection,
    depth_m: NDArray[np.floating],
    camera: PinholeCamera,
    up_cam: ArrayLike,
    window: int = 2,
    limits: HeadLimits = DEFAULT_HEAD_LIMITS,
) -> HeadEstimate:
    """Head frame from 2D keypoints (``(u, v, 0)`` pixels) and a depth image
    registered to the colour camera (metres, (h, w))."""
    pts = {
        k.name: np.asarray(k.position[:2], dtype=np.float64) for k in detection.keypoints if k.score >= limits.min_score
    }
    _require(pts)
    names = [n for n in (LEFT_EYE, RIGHT_EYE, NECK, NOSE) if n in pts]
    uv = np.stack([pts[n] for n in names])
    z = depth_at(depth_m, uv, window)
    bad = [n for n, d in zip(names, z, strict=True) if not np.isfinite(d) and n != NOSE]
    if bad:
        raise GeometryError(f"depth: no valid depth near {', '.join(bad)}", field=bad[0], cause="head:depth")
    xyz = camera.deproject(uv, z)
    p = dict(zip(names, xyz, strict=True))
    nose = p.get(NOSE) if NOSE in p and np.all(np.isfinite(p[NOSE])) else None
    return head_from_points(p[LEFT_EYE], p[RIGHT_EYE], p[NECK], up_cam, nose, limits)


#: where a detector finds each keypoint in the head frame (metres): eyes 6.4 cm
#: apart, the nose 3 cm ahead and below, the neck's base 15 cm below and 5 cm behind
HEAD_KEYPOINTS: dict[str, tuple[float, float, float]] = {
    LEFT_EYE: (0.0, 0.032, 0.0),
    RIGHT_EYE: (0.0, -0.032, 0.0),
    NOSE: (0.03, 0.0, -0.03),
    NECK: (-0.05, 0.0, -0.15),
}


def head_keypoints(
    T_cam_head: ArrayLike, names: tuple[str, ...] = (LEFT_EYE, RIGHT_EYE, NECK, NOSE)
) -> dict[str, Array]:
    """The inverse model, for simulators and tests: the keypoints (3,) in the
    camera frame of a head at ``T_cam_head`` (the head model :data:`HEAD_KEYPOINTS`)."""
    T = np.asarray(T_cam_head, dtype=np.float64)
    return {n: T[:3, :3] @ np.asarray(HEAD_KEYPOINTS[n]) + T[:3, 3] for n in names}
