"""``human-detector`` and ``camera`` under the lockstep driver: what they
publish, what they refuse (counted by cause, the node goes on), how they fail
to start."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray
from skimage import data

from sarw_edge.errors import ConfigError
from sarw_edge.kinds import node_class
from sarw_edge.kinds.camera import Camera
from sarw_edge.kinds.human_detector import HumanDetector
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol.frames import BodyKeypoints, CameraInfo, CompressedImage, Frame, Header, Image, KeypointSpace

WS = "t"
KEY = f"sarw/{WS}/robot/r1"


def _collect(ls: Lockstep, *streams: str) -> dict[str, list[Any]]:
    probe = ls.network.endpoint(WS, "probe")
    got: dict[str, list[Any]] = {s: [] for s in streams}
    for s in streams:
        probe.subscribe(f"{KEY}/{s}", lambda k, f, s=s: got[s].append(f))
    return got


def test_human_detector_publishes_people_and_refuses_bad_images(astronaut: NDArray[np.uint8]) -> None:
    ls = Lockstep(WS, health=False)
    try:
        node = ls.add(HumanDetector, "det", {"robot_id": "r1"})
        assert node_class("human-detector") is HumanDetector
        got = _collect(ls, "keypoints")
        probe = ls.network.endpoint(WS, "feed")

        def send(frame: Frame) -> None:
            probe.publish(f"{KEY}/color", frame)
            ls.settle()

        def img(enc: str, px: NDArray[Any], stamp: float = 1.0) -> Image:
            return Image(Header(stamp=stamp, frame_id="r1/camera"), "r1", enc, px)

        send(img("16UC1", np.zeros((48, 64), np.uint16)))  # depth is no colour
        send(img("rgb8", np.zeros((48, 64, 3), np.float32)))
        send(img("rgb8", np.zeros((48, 64), np.uint8)))
        send(img("bgra8", np.zeros((48, 64, 3), np.uint8)))
        send(img("rgb8", np.zeros((0, 0, 3), np.uint8)))
        send(img("rgb8", np.zeros((16, 16, 3), np.uint8)))  # below min_side
        send(CompressedImage(Header(stamp=1.0), "r1", "jpeg", b"not a jpeg"))
        send(CompressedImage(Header(stamp=1.0), "r1", "gif", b"GIF89a"))
        assert node.rejections.counts == {
            "image:encoding": 2,
            "image:dtype": 1,
            "image:shape": 2,
            "image:empty": 1,
            "image:size": 1,
            "image:decode": 1,
        }
        assert got["keypoints"] == []

        send(img("rgb8", astronaut, stamp=2.0))
        (frame,) = got["keypoints"]
        assert isinstance(frame, BodyKeypoints) and frame.robot_id == "r1"
        assert frame.header.stamp == 2.0 and frame.header.frame_id == "r1/camera"
        (det,) = frame.detections
        assert det.space == KeypointSpace.PIXEL and det.track == 1
        names = {k.name for k in det.keypoints}
        assert names == {"left_eye", "right_eye", "nose", "left_ear", "right_ear", "neck"}
        assert all(0.0 <= k.score <= 1.0 and k.position[2] == 0.0 for k in det.keypoints)

        # the same person as grey levels, and as a JPEG: still one person, the same track
        grey = cv2.cvtColor(astronaut, cv2.COLOR_RGB2GRAY)
        send(img("mono8", grey, stamp=2.1))
        ok, jpeg = cv2.imencode(".jpg", np.ascontiguousarray(astronaut[..., ::-1]))
        assert ok
        send(CompressedImage(Header(stamp=2.2), "r1", "jpeg", jpeg.tobytes()))
        assert [[d.track for d in f.detections] for f in got["keypoints"][1:]] == [[1], [1]]

        # nobody in the picture: an empty detection, not an error
        send(img("rgb8", np.ascontiguousarray(data.coffee()), stamp=5.0))
        assert got["keypoints"][-1].detections == []

        # camera_info says 640 x 480: a 512 x 512 image is refused
        probe.publish(f"{KEY}/camera_info", CameraInfo(Header(stamp=5.0), "r1", 640, 480, 500, 500, 319.5, 239.5))
        ls.settle()
        send(img("rgb8", astronaut, stamp=6.0))
        assert node.rejections.counts["image:size"] == 2 and len(got["keypoints"]) == 4
        assert node.counters["frames"] == 4 and node.counters["people"] == 3
    finally:
        ls.close()


@pytest.mark.parametrize(
    ("params", "field"),
    [({"max_people": 0}, "max_people"), ({"min_presence": 2.0}, "min_presence"), ({"wait_s": 0.0}, "wait_s")],
)
def test_human_detector_refuses_bad_parameters(params: dict[str, Any], field: str) -> None:
    ls = Lockstep(WS, health=False)
    try:
        with pytest.raises(ConfigError) as err:
            ls.add(HumanDetector, "det", params)
        assert err.value.field == field
    finally:
        ls.close()


def test_human_detector_without_its_runtime_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ai_edge_litert.interpreter", None)  # as if not installed
    ls = Lockstep(WS, health=False)
    try:
        with pytest.raises(ConfigError, match=r"pip install 'sarw-edge\[detector\]'"):
            ls.add(HumanDetector, "det", {})
    finally:
        ls.close()


def _write_folder(tmp: Path) -> tuple[Path, Path]:
    colour, depth = tmp / "colour", tmp / "depth"
    colour.mkdir()
    depth.mkdir()
    for i in range(3):
        cv2.imwrite(str(colour / f"{i:04d}.png"), np.full((48, 64, 3), 40 * i, np.uint8))
    (colour / "0003.png").write_bytes(b"not a png")  # unreadable: skipped and counted
    cv2.imwrite(str(depth / "0000.png"), np.full((48, 64), 1500, np.uint16))
    np.save(depth / "0001.npy", np.full((48, 64), 2.5, np.float32))
    cv2.imwrite(str(depth / "0002.png"), np.full((48, 64), 150, np.uint8))  # 8 bit: refused
    return colour, depth


def test_camera_plays_a_folder_with_depth_and_camera_info_then_finishes(tmp_path: Path) -> None:
    colour, depth = _write_folder(tmp_path)
    ls = Lockstep(WS, health=False)
    try:
        params = {
            "robot_id": "r1",
            "source": str(colour),
            "depth": str(depth),
            "fps": 10.0,
            "intrinsics": [60.0, 60.0, 31.5, 23.5],
            "encoding": "rgb8",
        }
        node = ls.add(Camera, "cam", params)
        assert node_class("camera") is Camera
        got = _collect(ls, "color", "depth", "camera_info")
        ls.run_until(2.0)
        assert node.finished
        assert [int(f.pixels[0, 0, 0]) for f in got["color"]] == [0, 40, 80]
        assert all(f.encoding == "rgb8" and f.header.frame_id == "r1/camera" for f in got["color"])
        assert [(f.encoding, float(f.pixels[0, 0])) for f in got["depth"]] == [("16UC1", 1500.0), ("32FC1", 2.5)]
        assert got["depth"][0].header.stamp == got["color"][0].header.stamp
        info = got["camera_info"][-1]
        assert (info.width, info.height, info.fx, info.cx) == (64, 48, 60.0, 31.5) and len(got["camera_info"]) == 3
        assert node.rejections.counts == {"camera:read": 1, "camera:depth": 1}
    finally:
        ls.close()


def test_camera_loops_a_video_file_and_resizes(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    for i in range(4):
        w.write(np.full((48, 64, 3), 50 * i, np.uint8))
    w.release()
    ls = Lockstep(WS, health=False)
    try:
        node = ls.add(
            Camera, "cam", {"robot_id": "r1", "source": str(path), "fps": 0, "loop": True, "width": 32, "height": 24}
        )
        assert node.tick_hz == 10.0  # the file's own rate
        got = _collect(ls, "color", "camera_info")
        ls.run_until(1.0)
        assert not node.finished and len(got["color"]) >= 9  # 4 frames, over and over
        assert got["color"][0].pixels.shape == (24, 32, 3) and got["camera_info"] == []
        levels = [int(f.pixels[12, 16, 0]) for f in got["color"][:6]]
        assert abs(levels[4] - levels[0]) <= 3 and levels[1] > levels[0] + 30  # it came round again
    finally:
        ls.close()


@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({}, "source"),
        ({"source": "/nonexistent/folder"}, "source"),
        ({"source": "device:zero"}, "source"),
        ({"source": ".", "encoding": "yuv"}, "encoding"),
        ({"source": ".", "intrinsics": [1.0, 2.0]}, "intrinsics"),
        ({"source": ".", "fps": -1.0}, "fps"),
        ({"source": ".", "width": 640}, "width"),
    ],
)
def test_camera_refuses_bad_parameters(params: dict[str, Any], field: str, tmp_path: Path) -> None:
    ls = Lockstep(WS, health=False)
    try:
        with pytest.raises(ConfigError) as err:
            ls.add(Camera, "cam", params)
        assert err.value.field == field
    finally:
        ls.close()


def test_camera_folder_without_images_and_depth_with_a_video(tmp_path: Path) -> None:
    ls = Lockstep(WS, health=False)
    try:
        with pytest.raises(ConfigError, match="no images"):
            ls.add(Camera, "cam", {"source": str(tmp_path)})
        clip = tmp_path / "clip.avi"
        w = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"MJPG"), 10, (32, 24))
        w.write(np.zeros((24, 32, 3), np.uint8))
        w.release()
        with pytest.raises(ConfigError, match="only with a folder"):
            ls.add(Camera, "cam2", {"source": str(clip), "depth": str(tmp_path)})
    finally:
        ls.close()
