"""``camera``: a robot's camera images without ROS, from a video file, a folder
of images, or a local camera device (OpenCV), so that the human detector and
the augmentation nodes run on real images.

``source`` says where from:

* a folder: its images (``.png .jpg .jpeg .bmp .tif .tiff``) in name order;
  ``depth`` may name a second folder of depth images registered to them,
  matched by name without suffix (``0001.png`` with ``0001.png`` or
  ``0001.npy``): 16-bit PNG in millimetres (published ``16UC1``) or ``.npy``
  float metres (``32FC1``);
* a video file (anything OpenCV's FFmpeg backend reads: ``.mp4 .avi .mkv``);
* ``device:N``: the local camera OpenCV opens as index N (``/dev/videoN``).

In a device file ``source`` and ``depth`` are relative to the device file,
and ``sarw-edge check`` refuses a folder or file that is missing or cannot
be read, a folder without images, and ``depth`` without a folder source
(:func:`check_source`, :func:`check_depth`: the node's start runs the same
checks). ``device:N`` is no path; a path whose last part is ``device:N`` and
which names nothing reads as ``device:N`` too.

Outputs (for ``robot_id``, in ``frame_id``, default ``<robot_id>/camera``,
stamped when read): ``robot.color`` (Image ``bgr8`` or ``rgb8``), ``robot.depth``
(when a depth image matches) and, when ``intrinsics`` ``[fx, fy, cx, cy]`` are
given, ``robot.camera_info`` with every frame. ``width`` and ``height``
resize files' frames (depth with nearest neighbours) and ask a device for
that size; the intrinsics are those of the published size.

At ``fps`` frames per second (a video file with ``fps: 0`` plays at its own
rate). At the end of a file or folder the node starts again with ``loop``,
else it finishes (``stop_device_on_exit`` then stops the device). A frame
that does not read is skipped and counted (``camera:read``); a depth image
that does not read or fit, likewise (``camera:depth``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ConfigError, ValidationError
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.params import check_file, check_folder, file_param
from sarw_edge.protocol.frames import CameraInfo, Image

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
DEPTH_SUFFIXES = (".png", ".npy", ".tif", ".tiff")
DEVICE = "device:"


def is_device(source: str) -> bool:
    """Whether ``source`` is written ``device:...``: a local camera, no path."""
    return source.startswith(DEVICE)


def source_device(source: str) -> int | None:
    """N of a ``device:N`` source; None when ``source`` names a folder or a
    file. A path whose last part is ``device:N`` and which names nothing is
    ``device:N`` too."""
    name = os.path.basename(source)
    if not is_device(name) or (name != source and os.path.exists(source)):
        return None
    idx = name.removeprefix(DEVICE)
    if not idx.isdigit():
        raise ConfigError(f"source: expected device:N with N a number, got {name!r}", field="source")
    return int(idx)


def image_files(folder: Path) -> list[Path]:
    """The images of a folder source, in name order (at least one)."""
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise ConfigError(f"source: no images ({' '.join(IMAGE_SUFFIXES)}) in {str(folder)!r}", field="source")
    return files


def check_source(value: str, p: CameraParams) -> None:
    """``source`` is ``device:N``, a folder with images, or a readable file
    (whether OpenCV decodes it, and whether the device opens, the node's
    start finds out)."""
    if not value:
        raise ConfigError("source: expected a folder, a video file or device:N", field="source")
    if source_device(value) is not None:
        return
    path = Path(value)
    if path.is_dir():
        image_files(check_folder(value, "source"))
    elif path.exists():
        check_file(value, "source")
    else:
        raise ConfigError(f"source: {value!r} is no folder, file or device:N", field="source")


def check_depth(value: str, p: CameraParams) -> None:
    """``depth``, when given, is a readable folder beside a folder ``source``."""
    if not value:
        return
    if not p.source or source_device(p.source) is not None or not Path(p.source).is_dir():
        raise ConfigError("depth: only with a folder source", field="depth")
    check_folder(value, "depth")


@dataclass(frozen=True)
class CameraParams:
    robot_id: str = "r1"
    #: a folder of images, a video file or ``device:N``
    source: str = file_param("", check_source, literal=is_device)
    #: a folder of depth images named as the colour ones (with a folder source)
    depth: str = file_param("", check_depth)
    fps: float = 15.0
    loop: bool = False
    encoding: str = "bgr8"
    frame_id: str = ""
    intrinsics: list[float] = field(default_factory=list)
    distortion: list[float] = field(default_factory=list)
    width: int = 0
    height: int = 0


class _Folder:
    """Images of a folder in name order, with their depth images by stem."""

    def __init__(self, folder: Path, depth: Path | None) -> None:
        self.files = image_files(folder)
        self.depths: dict[str, Path] = {}
        if depth is not None:
            for p in sorted(depth.iterdir()):
                if p.suffix.lower() in DEPTH_SUFFIXES:
                    self.depths.setdefault(p.stem, p)
        self.i = 0

    def next(self) -> tuple[Path, Path | None] | None:
        if self.i >= len(self.files):
            return None
        p = self.files[self.i]
        self.i += 1
        return p, self.depths.get(p.stem)

    def rewind(self) -> None:
        self.i = 0


def read_depth(path: Path) -> tuple[str, NDArray[Any]]:
    """A depth image file as ``(encoding, pixels)``: 16-bit PNG/TIFF in mm, or ``.npy`` float metres."""
    if path.suffix.lower() == ".npy":
        try:
            a = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as err:
            raise ValidationError("depth", "a .npy array", f"{path.name}: {err}", cause="camera:depth") from err
        if a.ndim != 2 or a.dtype.kind != "f":
            raise ValidationError("depth", "(h, w) float metres", f"{a.shape} {a.dtype}", cause="camera:depth")
        return "32FC1", np.ascontiguousarray(a, dtype=np.float32)
    d = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if d is None or d.ndim != 2 or d.dtype != np.uint16:
        got = "unreadable" if d is None else f"{d.shape} {d.dtype}"
        raise ValidationError(
            "depth", "a 16-bit single-channel image (mm)", f"{path.name}: {got}", cause="camera:depth"
        )
    return "16UC1", d


class Camera(Node[CameraParams]):
    KIND = "camera"
    Params = CameraParams
    USES = Uses(publishes=("robot.color(robot_id)", "robot.depth(robot_id)", "robot.camera_info(robot_id)"))

    def start(self) -> None:
        p = self.params
        if p.encoding not in ("bgr8", "rgb8"):
            raise ConfigError(f"encoding: expected 'bgr8' or 'rgb8', got {p.encoding!r}", field="encoding")
        if p.intrinsics and len(p.intrinsics) != 4:
            raise ConfigError(f"intrinsics: expected [fx, fy, cx, cy], got {p.intrinsics}", field="intrinsics")
        if p.intrinsics and not (p.intrinsics[0] > 0 and p.intrinsics[1] > 0):
            raise ConfigError(f"intrinsics: expected fx, fy > 0, got {p.intrinsics[:2]}", field="intrinsics")
        if len(p.distortion) not in (0, 4, 5, 8):
            raise ConfigError(f"distortion: expected 0, 4, 5 or 8 numbers, got {len(p.distortion)}", field="distortion")
        if p.fps < 0:
            raise ConfigError(f"fps: expected >= 0 (0: a video file's own rate), got {p.fps}", field="fps")
        if p.width < 0 or p.height < 0 or (p.width > 0) != (p.height > 0):
            raise ConfigError(f"width, height: expected both > 0 or both 0, got {p.width}, {p.height}", field="width")
        self.folder: _Folder | None = None
        self.cap: Any = None
        src = p.source
        fps = p.fps
        check_source(src, p)
        check_depth(p.depth, p)
        idx = source_device(src)
        if idx is not None:
            self.cap = self._open(idx, src)
            if p.width:
                self.cap.set(cv2.CAP_PROP_FRAME_WIDTH, p.width)
                self.cap.set(cv2.CAP_PROP_FRAME_HEIGHT, p.height)
            fps = fps or 30.0
        elif Path(src).is_dir():
            self.folder = _Folder(Path(src), Path(p.depth) if p.depth else None)
            fps = fps or 15.0
        else:
            self.cap = self._open(src, src)
            fps = fps or float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0) or 15.0
        self.frame_id = p.frame_id or f"{p.robot_id}/camera"
        self.finished = False
        self.tick_hz = fps

    @staticmethod
    def _open(what: int | str, src: str) -> Any:
        cap = cv2.VideoCapture(what)
        if not cap.isOpened():
            raise ConfigError(f"source: OpenCV cannot open {src!r}", field="source")
        return cap

    def stop(self) -> None:
        if self.cap is not None:
            self.cap.release()

    def _next(self) -> tuple[NDArray[np.uint8] | None, Path | None, bool]:
        """The next colour frame (None: unreadable), its depth file, and whether the source ended."""
        if self.folder is not None:
            got = self.folder.next()
            if got is None:
                return None, None, True
            img = cv2.imread(str(got[0]), cv2.IMREAD_COLOR)
            return (None if img is None else np.asarray(img, dtype=np.uint8)), got[1], False
        ok, frame = self.cap.read()
        if not ok:
            live = source_device(self.params.source) is not None
            return None, None, not live
        return np.asarray(frame, dtype=np.uint8), None, False

    def tick(self, now: float) -> None:
        if self.finished:
            return
        p = self.params
        img, depth_path, ended = self._next()
        if ended:
            if not p.loop:
                self.finished = True
                return
            if self.folder is not None:
                self.folder.rewind()
            else:
                self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            img, depth_path, ended = self._next()
        if img is None or img.size == 0:
            self.rejections.record(
                p.source, ValidationError("frame", "an image", "unreadable", cause="camera:read"), now
            )
            return
        if p.width and img.shape[:2] != (p.height, p.width):
            img = np.asarray(cv2.resize(img, (p.width, p.height), interpolation=cv2.INTER_AREA), dtype=np.uint8)
        h, w = img.shape[:2]
        hdr = self.header(self.frame_id, stamp=now, stream="camera")
        rid = p.robot_id
        if p.intrinsics:
            fx, fy, cx, cy = p.intrinsics
            self.publish(
                self.key("robot.camera_info", robot_id=rid),
                CameraInfo(hdr, rid, w, h, fx, fy, cx, cy, list(p.distortion)),
            )
        if depth_path is not None:
            self._publish_depth(depth_path, hdr, w, h, now)
        elif self.folder is not None and self.folder.depths:
            self.count("no_depth")
        pixels = np.ascontiguousarray(img[..., ::-1]) if p.encoding == "rgb8" else img
        self.publish(self.key("robot.color", robot_id=rid), Image(hdr, rid, p.encoding, pixels))
        self.count("frames")

    def _publish_depth(self, path: Path, hdr: Any, w: int, h: int, now: float) -> None:
        try:
            enc, d = read_depth(path)
        except ValidationError as err:
            self.rejections.record(str(path), err, now)
            return
        if d.shape != (h, w):
            if not self.params.width:
                bad = ValidationError("depth", f"{w} x {h} as the colour image", d.shape[::-1], cause="camera:depth")
                self.rejections.record(str(path), bad, now)
                return
            d = cv2.resize(d, (w, h), interpolation=cv2.INTER_NEAREST)
        rid = self.params.robot_id
        self.publish(self.key("robot.depth", robot_id=rid), Image(hdr, rid, enc, d))


NODE = Camera
