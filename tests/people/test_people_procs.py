"""camera -> human-detector -> alignment as real processes over Zenoh: the
astronaut photograph, shifted 4 px a frame, played from a folder with a flat
depth image 1.2 m away, becomes a head 1.2 m in front of the robot's camera,
facing it.

The robot stands at the map's origin (its pose published by the test), the
camera level 1.2 m up looking along the map's x; a headset publishes a fixed
pose in its own world, so the alignment takes the only unaligned headset's
sightings (as a lone human in front of a robot) and its head in ``map`` is
where the robot sees it.

Expected, from the hand labels (tests/people/test_people_blazepose.py): the
eyes' midpoint at v = 102 px, u = 265 .. 301 px over the sequence; with
fx = fy = 700, cy = 239.5 that is 0.24 m above the camera and 0.03 .. 0.09 m
to its left. Tolerances: 5 cm along the view (the depth is exact, the head
frame is the eyes' midpoint), 5 cm up, 8 cm across (the sequence's spread
plus the model's 12 px), 20 degrees of facing."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from sarw_edge import geometry as g
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Header, HeadPose, Pose, RobotPose
from sarw_testkit.procs import free_port, kill_all, open_test_bus, process_log, spawn_node, wait_for, zenoh_router
from tests.people.test_people_blazepose import shifted

WS = "pd"
DEPTH_M = 1.2
MOUNT = [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
FX, CX, CY = 700.0, 319.5, 239.5


def _sequence(folder: Path, astronaut: NDArray[np.uint8]) -> tuple[Path, Path]:
    colour, depth = folder / "colour", folder / "depth"
    colour.mkdir()
    depth.mkdir()
    plane = np.full((480, 640), round(DEPTH_M * 1000), np.uint16)
    for i in range(10):
        cv2.imwrite(str(colour / f"{i:03d}.png"), np.ascontiguousarray(shifted(astronaut, 4 * i)[..., ::-1]))
        cv2.imwrite(str(depth / f"{i:03d}.png"), plane)
    return colour, depth


def test_camera_detector_alignment_over_zenoh(tmp_path: Path, astronaut: NDArray[np.uint8]) -> None:
    colour, depth = _sequence(tmp_path, astronaut)
    port = free_port()
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:
        try:
            procs = [
                spawn_node(
                    "camera",
                    "cam",
                    port,
                    {
                        "robot_id": "r1",
                        "source": str(colour),
                        "depth": str(depth),
                        "fps": 8.0,
                        "loop": True,
                        "intrinsics": [FX, FX, CX, CY],
                    },
                    workspace=WS,
                ),
                spawn_node("human-detector", "det", port, {"robot_id": "r1"}, workspace=WS),
                spawn_node("alignment", "align", port, {"pixel_keypoints": True, "camera_mount": MOUNT}, workspace=WS),
            ]
            heads: list[HeadPose] = []
            kps: list[Any] = []
            bus.subscribe(keys.key(WS, "human.head_map", human_id="h1"), lambda k, f: heads.append(f))
            bus.subscribe(keys.key(WS, "robot.keypoints", robot_id="r1"), lambda k, f: kps.append(f))
            deadline = time.monotonic() + 60.0
            n = 0
            while time.monotonic() < deadline and len(heads) < 5:
                now = time.time()
                bus.publish(
                    keys.key(WS, "robot.pose", robot_id="r1"),
                    RobotPose(Header(stamp=now, frame_id="map"), "r1", Pose()),
                )
                bus.publish(
                    keys.key(WS, "human.head", human_id="h1"),
                    HeadPose(Header(stamp=now, frame_id="holo/h1", seq=n), "h1", Pose()),
                )
                n += 1
                wait_for(lambda: len(heads) >= 5, timeout=0.04, drain=bus)
            logs = "\n".join(process_log(p)[-1500:] for p in procs)
            assert len(heads) >= 5, logs
        finally:
            kill_all()
    tracks = {d.track for f in kps for d in f.detections}
    assert tracks == {1}, tracks  # one person, one track, all along
    T = g.matrix_from_pose_msg(heads[-1].pose)
    x, y, z = T[:3, 3]
    assert abs(x - DEPTH_M) < 0.05, (x, y, z)
    assert abs(z - (MOUNT[2] + (CY - 102.0) / FX * DEPTH_M)) < 0.05, (x, y, z)
    assert 0.06 - 0.08 < y < 0.06 + 0.08, (x, y, z)
    facing = math.degrees(math.atan2(T[1, 0], T[0, 0]))  # the head's x axis: towards the robot, -x in map
    assert abs(abs(facing) - 180.0) < 20.0, facing
