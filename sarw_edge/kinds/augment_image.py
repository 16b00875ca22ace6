"""``augment-image``: holograms drawn into a robot's colour images (paper III-B, 2D).

Inputs (for the robot ``robot_id``), besides those of ``augment-cloud``
(robot poses, hologram states, models by hash; see
:mod:`sarw_edge.kinds.augment_cloud`):

* ``robot.color`` (Image ``rgb8`` or ``bgr8``, or a JPEG/PNG CompressedImage,
  drawn on as ``bgr8``);
* ``robot.depth`` (Image ``16UC1`` mm or ``32FC1`` m, registered to the
  colour camera), paired with a colour frame when their stamps are within
  ``depth_sync_s``;
* ``robot.camera_info`` (intrinsics and OpenCV distortion of the colour camera).

Outputs: ``robot.color_aug`` (Image, the input's encoding, holograms drawn
solid, hidden behind nearer real surfaces) and ``robot.labels`` (Image
``labels16``: 0 none, ``i`` for ``label_ids[i - 1]``). A colour frame waits for
its depth frame until the next colour frame; then it is drawn without the
depth test (counted ``no_depth``), unless ``require_depth``, when it is
dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ValidationError
from sarw_edge.geometry.camera import PinholeCamera
from sarw_edge.geometry.head import depth_image_m
from sarw_edge.kinds.augment_cloud import AUGMENT, AugmentNode, AugmentParams
from sarw_edge.node.uses import Uses
from sarw_edge.perception import SplatParams, project_holograms
from sarw_edge.protocol.frames import CameraInfo, CompressedImage, Frame, Image

COLOR_ENCODINGS = ("rgb8", "bgr8")


@dataclass(frozen=True)
class AugmentImageParams(AugmentParams):
    depth_sync_s: float = 0.05
    require_depth: bool = False
    depth_tolerance_m: float = 0.03
    max_splat_px: int = 4
    splat_coverage: float = 2.2


class AugmentImage(AugmentNode[AugmentImageParams]):
    KIND = "augment-image"
    Params = AugmentImageParams
    USES = AUGMENT + Uses(
        subscribes=("robot.camera_info(robot_id)", "robot.depth(robot_id)", "robot.color(robot_id)"),
        publishes=("robot.color_aug(robot_id)", "robot.labels(robot_id)"),
    )

    def start(self) -> None:
        super().start()
        p = self.params
        rid = p.robot_id
        self.splat = SplatParams(
            max_radius=p.max_splat_px, coverage=p.splat_coverage, depth_tolerance=p.depth_tolerance_m
        )
        self.camera: PinholeCamera | None = None
        self._depths: list[tuple[float, NDArray[np.float32]]] = []
        self._pending: Image | None = None
        self.subscribe(self.key("robot.camera_info", robot_id=rid), CameraInfo, self._on_info)
        self.subscribe(self.key("robot.depth", robot_id=rid), Image, self._on_depth)
        self.subscribe(self.key("robot.color", robot_id=rid), None, self._on_any_color)

    def _on_info(self, key: str, frame: CameraInfo) -> None:
        self.camera = PinholeCamera.from_info(frame)

    def _on_depth(self, key: str, frame: Image) -> None:
        d = depth_image_m(frame.pixels, frame.encoding)
        self._depths.append((frame.header.stamp, d))
        del self._depths[:-4]  # the newest few
        pending = self._pending
        if pending is not None and abs(pending.header.stamp - frame.header.stamp) <= self.params.depth_sync_s:
            self._pending = None
            self._draw(pending, d)

    def _depth_for(self, stamp: float) -> NDArray[np.float32] | None:
        best: tuple[float, NDArray[np.float32]] | None = None
        for t, d in self._depths:
            if abs(t - stamp) <= self.params.depth_sync_s and (best is None or abs(t - stamp) < abs(best[0] - stamp)):
                best = (t, d)
        return None if best is None else best[1]

    def _on_any_color(self, key: str, frame: Frame) -> None:
        if isinstance(frame, CompressedImage):
            frame = self._decompress(frame)
        if not isinstance(frame, Image):
            raise ValidationError("frame", "an Image or a CompressedImage", type(frame).__name__)
        self._on_color(key, frame)

    def _decompress(self, frame: CompressedImage) -> Image:
        if frame.format not in ("jpeg", "png"):
            raise ValidationError("format", "'jpeg' or 'png'", frame.format)
        bgr = cv2.imdecode(np.frombuffer(frame.data, np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValidationError("data", f"{frame.format} bytes", f"{len(frame.data)} undecodable bytes")
        return Image(frame.header, self.params.robot_id, "bgr8", np.ascontiguousarray(bgr, dtype=np.uint8))

    def _on_color(self, key: str, frame: Image) -> None:
        if frame.encoding not in COLOR_ENCODINGS:
            raise ValidationError("encoding", f"one of {', '.join(COLOR_ENCODINGS)}", frame.encoding)
        if frame.pixels.ndim != 3 or frame.pixels.shape[2] != 3:
            raise ValidationError("pixels", "shape (h, w, 3)", frame.pixels.shape)
        if self._pending is not None:  # its depth never came
            late, self._pending = self._pending, None
            if self.params.require_depth:
                self.count("dropped_no_depth")
            else:
                self.count("no_depth")
                self._draw(late, None)
        depth = self._depth_for(frame.header.stamp)
        if depth is None:
            self._pending = frame
            return
        self._draw(frame, depth)

    def _draw(self, frame: Image, depth: NDArray[np.float32] | None) -> None:
        cam = self.camera
        if cam is None:
            self.count("dropped_no_camera_info")
            return
        h, w = frame.pixels.shape[:2]
        if (h, w) != (cam.height, cam.width):
            raise ValidationError("pixels", f"shape ({cam.height}, {cam.width}, 3) as camera_info says", (h, w))
        if depth is not None and depth.shape != (h, w):
            self.count("depth_size_mismatch")
            depth = None
        placed = self.placed_at(frame.header.stamp, frame.header.frame_id)
        if placed is None:
            return
        img = project_holograms(placed, cam, frame.pixels, depth, self.splat, bgr=frame.encoding == "bgr8")
        rid = self.params.robot_id
        stamp = frame.header.stamp
        fid = frame.header.frame_id
        self.publish(
            self.key("robot.color_aug", robot_id=rid),
            Image(self.header(fid, stamp=stamp, stream="color_aug"), rid, frame.encoding, img.image, img.label_ids),
        )
        self.publish(
            self.key("robot.labels", robot_id=rid),
            Image(self.header(fid, stamp=stamp, stream="labels"), rid, "labels16", img.labels, img.label_ids),
        )
        self.count("images")
        self.count("hologram_pixels", float(img.drawn.sum()))


NODE = AugmentImage
