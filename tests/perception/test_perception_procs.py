"""augment-cloud and augment-image as real processes over Zenoh, with the real
coordinator serving the model bytes: a tomato 2 m ahead of the camera shows up
in the augmented cloud and image."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from sarw_edge.bus.zenoh_bus import ZenohBus
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import CameraInfo, Header, Image, PointCloud, Pose, RobotPose
from sarw_testkit.procs import free_port, kill_all, open_test_bus, process_log, spawn_node, wait_for, zenoh_router

WS = "pp"
MOUNT = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]  # a level camera 0.5 m up


@pytest.fixture
def net() -> Iterator[tuple[int, ZenohBus]]:
    port = free_port()
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:
        try:
            yield port, bus
        finally:
            kill_all()


def test_augment_nodes_over_zenoh(net: tuple[int, ZenohBus]) -> None:
    port, bus = net
    coord = spawn_node(
        "coordinator",
        "coord",
        port,
        {"holograms": [{"id": "t1", "model": "tomato", "position": [2.0, 0.0, 0.46]}]},
        workspace=WS,
    )
    cloud_node = spawn_node("augment-cloud", "aug", port, {"robot_id": "r1", "camera_mount": MOUNT}, workspace=WS)
    image_node = spawn_node("augment-image", "img", port, {"robot_id": "r1", "camera_mount": MOUNT}, workspace=WS)
    got: dict[str, list[Any]] = {}
    for stream in ("robot.cloud_aug", "robot.labels"):
        bus.subscribe(keys.key(WS, stream, robot_id="r1"), lambda k, f: got.setdefault(k, []).append(f))
    cloud_key = keys.key(WS, "robot.cloud_aug", robot_id="r1")
    labels_key = keys.key(WS, "robot.labels", robot_id="r1")

    def ready() -> bool:
        def has_tomato(k: str) -> bool:
            return any("t1" in f.label_ids for f in got.get(k, []))

        return has_tomato(cloud_key) and has_tomato(labels_key)

    real = np.zeros((50, 3), np.float32)
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and not ready():
        now = time.time()
        bus.publish(keys.key(WS, "robot.pose", robot_id="r1"), RobotPose(Header(stamp=now), "r1", Pose()))
        bus.publish(keys.key(WS, "robot.cloud", robot_id="r1"), PointCloud(Header(stamp=now), "r1", real))
        bus.publish(
            keys.key(WS, "robot.camera_info", robot_id="r1"),
            CameraInfo(Header(stamp=now), "r1", 320, 240, 200.0, 200.0, 159.5, 119.5),
        )
        bus.publish(
            keys.key(WS, "robot.depth", robot_id="r1"),
            Image(Header(stamp=now), "r1", "16UC1", np.zeros((240, 320), np.uint16)),
        )
        bus.publish(
            keys.key(WS, "robot.color", robot_id="r1"),
            Image(Header(stamp=now), "r1", "rgb8", np.zeros((240, 320, 3), np.uint8)),
        )
        wait_for(ready, timeout=0.2, drain=bus)
    logs = "\n".join(process_log(p) for p in (coord, cloud_node, image_node))
    assert ready(), logs[-3000:]
    cloud = next(f for f in reversed(got[cloud_key]) if "t1" in f.label_ids)
    label = cloud.label_ids.index("t1") + 1
    centre = cloud.points[cloud.labels == label].mean(axis=0)
    # the tomato rests at z 0.46 in map, its centre about 4 cm higher: 2 m along the optical z, a little up (-y)
    assert abs(centre[0]) < 0.01 and abs(centre[2] - 2.0) < 0.05 and -0.03 < centre[1] < 0.03
    labels = next(f for f in reversed(got[labels_key]) if "t1" in f.label_ids)
    v, u = np.nonzero(labels.pixels == labels.label_ids.index("t1") + 1)
    assert len(u) > 20 and abs(u.mean() - 159.5) < 2 and abs(v.mean() - 119.5) < 4
