"""``human-detector``: people in one robot camera's colour images, as the
pixel keypoints the alignment node turns into head frames (paper III-A: the
robot's pose detector; OpenPose there, BlazePose here).

Inputs (for the robot ``robot_id``):

* ``robot.color``: an Image (``rgb8``, ``bgr8``, ``rgba8``, ``bgra8`` or
  ``mono8``, uint8) or a JPEG/PNG CompressedImage; only the newest frame is
  taken when the detector is slower than the camera;
* ``robot.camera_info`` (optional): images of another size are refused.

Output: ``robot.keypoints`` (BodyKeypoints, the image's stamp and frame id),
one Detection per person in ``space`` pixel with ``track`` its track id and
the keypoints ``left_eye``, ``right_eye``, ``nose``, ``left_ear``,
``right_ear`` and ``neck`` (the shoulders' midpoint), each ``(u, v, 0)`` with
its visibility as score; an image with nobody in it gives an empty list.

Refused and counted by cause (the node goes on): an encoding that is no
colour (``image:encoding``), pixels of another dtype (``image:dtype``) or
channel count (``image:shape``), an empty image (``image:empty``), one
smaller than ``min_side`` or larger than ``max_side`` or than camera_info
says (``image:size``), compressed bytes that do not decode (``image:decode``).

The model (BlazePose, Apache-2.0, shipped as package data) runs on LiteRT,
the ``detector`` extra; without it the node stops at start with how to
install it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ConfigError, ValidationError
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.people.blazepose import BlazePose, BlazePoseParams, head_keypoints
from sarw_edge.people.tracker import PersonTracker, TrackerParams
from sarw_edge.protocol.frames import (
    BodyKeypoints,
    CameraInfo,
    CompressedImage,
    Detection,
    Frame,
    Image,
    Keypoint,
    KeypointSpace,
)

#: encoding -> (channels, BGR order)
ENCODINGS: dict[str, tuple[int, bool]] = {
    "rgb8": (3, False),
    "bgr8": (3, True),
    "rgba8": (4, False),
    "bgra8": (4, True),
    "mono8": (1, False),
}
MAX_COMPRESSED_BYTES = 32 * 1024 * 1024


@dataclass(frozen=True)
class HumanDetectorParams:
    robot_id: str = "r1"
    min_detection_score: float = 0.5
    min_presence: float = 0.5
    redetect_s: float = 0.5
    wait_s: float = 2.0
    max_people: int = 4
    num_threads: int = 1
    min_side: int = 32
    max_side: int = 4096


def colour_pixels(frame: Image, min_side: int, max_side: int) -> tuple[NDArray[np.uint8], bool]:
    """A colour image's pixels as (h, w, 3) uint8 and whether they are BGR;
    refuses what the detector cannot take, naming the field."""
    spec = ENCODINGS.get(frame.encoding)
    if spec is None:
        raise ValidationError(
            "encoding", f"a colour encoding ({', '.join(ENCODINGS)})", frame.encoding, cause="image:encoding"
        )
    channels, bgr = spec
    px = frame.pixels
    if px.dtype != np.uint8:
        raise ValidationError("pixels", f"uint8 for {frame.encoding}", str(px.dtype), cause="image:dtype")
    if px.size == 0:
        raise ValidationError("pixels", "a non-empty image", px.shape, cause="image:empty")
    shape_ok = px.ndim == 2 if channels == 1 else px.ndim == 3 and px.shape[2] == channels
    if not shape_ok:
        want = "(h, w)" if channels == 1 else f"(h, w, {channels})"
        raise ValidationError("pixels", f"shape {want} for {frame.encoding}", px.shape, cause="image:shape")
    h, w = px.shape[:2]
    if min(h, w) < min_side or max(h, w) > max_side:
        raise ValidationError("pixels", f"sides between {min_side} and {max_side} px", (h, w), cause="image:size")
    if channels == 1:
        return np.asarray(cv2.cvtColor(px, cv2.COLOR_GRAY2BGR), dtype=np.uint8), True
    if channels == 4:
        return np.ascontiguousarray(px[..., :3]), bgr
    return np.ascontiguousarray(px), bgr


def decompress(frame: CompressedImage, robot_id: str) -> Image:
    """A JPEG or PNG frame as a ``bgr8`` Image."""
    if frame.format not in ("jpeg", "png"):
        raise ValidationError("format", "'jpeg' or 'png'", frame.format, cause="image:encoding")
    if not frame.data:
        raise ValidationError("data", "a non-empty image", "0 bytes", cause="image:empty")
    if len(frame.data) > MAX_COMPRESSED_BYTES:
        raise ValidationError("data", f"at most {MAX_COMPRESSED_BYTES} bytes", len(frame.data), cause="image:size")
    bgr = cv2.imdecode(np.frombuffer(frame.data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValidationError(
            "data", f"{frame.format} bytes", f"{len(frame.data)} undecodable bytes", cause="image:decode"
        )
    return Image(frame.header, robot_id, "bgr8", np.ascontiguousarray(bgr, dtype=np.uint8))


class HumanDetector(Node[HumanDetectorParams]):
    KIND = "human-detector"
    Params = HumanDetectorParams
    USES = Uses(
        subscribes=("robot.camera_info(robot_id)", "robot.color(robot_id)"), publishes=("robot.keypoints(robot_id)",)
    )

    def start(self) -> None:
        p = self.params
        for name in ("min_detection_score", "min_presence"):
            v = getattr(p, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"{name}: expected a number in [0, 1], got {v}", field=name)
        for name in ("max_people", "num_threads", "min_side"):
            if getattr(p, name) < 1:
                raise ConfigError(f"{name}: expected >= 1, got {getattr(p, name)}", field=name)
        if p.max_side < p.min_side:
            raise ConfigError(f"max_side: expected >= min_side ({p.min_side}), got {p.max_side}", field="max_side")
        for name in ("redetect_s", "wait_s"):
            if not getattr(p, name) > 0:
                raise ConfigError(f"{name}: expected > 0, got {getattr(p, name)}", field=name)
        model = BlazePose(BlazePoseParams(min_detection_score=p.min_detection_score), num_threads=p.num_threads)
        self.tracker = PersonTracker(
            model,
            TrackerParams(
                min_presence=p.min_presence, redetect_s=p.redetect_s, wait_s=p.wait_s, max_people=p.max_people
            ),
        )
        self.info: CameraInfo | None = None
        self.frame_ms = 0.0
        rid = p.robot_id
        self.subscribe(self.key("robot.camera_info", robot_id=rid), CameraInfo, self._on_info)
        self.subscribe(self.key("robot.color", robot_id=rid), None, self._on_color, latest=True)

    def _on_info(self, key: str, frame: CameraInfo) -> None:
        self.info = frame

    def _on_color(self, key: str, frame: Frame) -> None:
        p = self.params
        if isinstance(frame, CompressedImage):
            frame = decompress(frame, p.robot_id)
        if not isinstance(frame, Image):
            raise ValidationError("frame", "an Image or a CompressedImage", type(frame).__name__)
        pixels, bgr = colour_pixels(frame, p.min_side, p.max_side)
        info = self.info
        if info is not None and pixels.shape[:2] != (info.height, info.width):
            raise ValidationError(
                "pixels", f"{info.width} x {info.height} as camera_info says", pixels.shape[:2], cause="image:size"
            )
        t0 = time.perf_counter()
        # tracks move on image time; a source that stamps nothing gets the node's clock
        people = self.tracker.step(pixels, frame.header.stamp or self.clock.now(), bgr=bgr)
        ms = (time.perf_counter() - t0) * 1000.0
        self.frame_ms = ms if self.frame_ms == 0.0 else 0.9 * self.frame_ms + 0.1 * ms
        dets = [
            Detection(
                [Keypoint(n, (u, v, 0.0), s) for n, (u, v, s) in head_keypoints(person.pose).items()],
                KeypointSpace.PIXEL,
                person.track,
            )
            for person in people
        ]
        hdr = frame.header
        self.publish(
            self.key("robot.keypoints", robot_id=p.robot_id),
            BodyKeypoints(self.header(hdr.frame_id, stamp=hdr.stamp, stream="keypoints"), p.robot_id, dets),
        )
        self.count("frames")
        self.count("people", len(dets))

    def health_counters(self) -> dict[str, float]:
        return {**self.tracker.counters, "tracks": float(len(self.tracker.active)), "frame_ms": self.frame_ms}


NODE = HumanDetector
