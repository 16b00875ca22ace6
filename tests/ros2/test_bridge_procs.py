"""The ros2-bridge as a real process with real rclpy peers in a network
namespace of their own: sensors in and augmented clouds back, the pose on the
bus from odometry and localisation, goals out to Nav2's topic, the map in,
bad messages counted while the bridge goes on."""

from __future__ import annotations

import math
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from sarw_edge.bus.zenoh_bus import ZenohBus
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import GoalState, GoalStatus, Header, NodeHealth, OccupancyMap, RobotCommand, RobotPose
from sarw_testkit.procs import kill_all, process_log, spawn_node, stop_process, wait_for
from tests.ros2.netns import NetNs, Peer, bridge_command, netns, netns_available, ros2_available, router_with_socket

pytestmark = pytest.mark.skipif(
    not (netns_available() and ros2_available()), reason="needs the ros2 extra and unshare/nsenter"
)

WS = "rb"
MOUNT = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]  # a level camera 0.5 m up


@dataclass
class Rig:
    bus: ZenohBus
    ns: NetNs
    peer: Peer
    bridge: Any
    got: dict[str, list[Any]]

    def logs(self) -> str:
        return process_log(self.bridge)[-3000:] + "\n--- peer\n" + self.peer.log()[-2000:]


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    with router_with_socket(WS) as (port, sock, bus), netns() as ns:
        tmp = tempfile.mkdtemp(prefix="sarw-ros2-")
        spawn_node(
            "coordinator",
            "coord",
            port,
            {"holograms": [{"id": "t1", "model": "tomato", "position": [3.0, 0.0, 0.46]}]},
            workspace=WS,
        )
        spawn_node("augment-cloud", "aug", port, {"robot_id": "r1", "camera_mount": MOUNT}, workspace=WS)
        params = {
            "robot_id": "r1",
            "camera_mount": MOUNT,
            "stall_s": 2.0,
            "topics": {"cloud_labels": "sarw/cloud_labels"},
        }
        bridge = ns.spawn(bridge_command("ros", sock, params, WS), "bridge")
        peer = ns.peer(
            f"{tmp}/peer.jsonl",
            "--record",
            "sarw/cloud_aug:PointCloud2",
            "sarw/cloud_labels:String",
            "goal_pose:PoseStamped",
        )
        got: dict[str, list[Any]] = {}
        for stream in ("robot.pose", "robot.map", "robot.goal_status"):
            bus.subscribe(
                keys.key(WS, stream, robot_id="r1"), lambda k, f: got.setdefault(k.split("/")[-1], []).append(f)
            )
        bus.subscribe(
            keys.key(WS, "health", device_id="robot", node_id="ros"),
            lambda k, f: got.setdefault("health", []).append(f),
        )
        try:
            yield Rig(bus, ns, peer, bridge, got)
        finally:
            peer.stop()
            stop_process(bridge)
            kill_all()


def test_sensors_come_back_as_an_augmented_cloud(rig: Rig) -> None:
    rig.peer.send(cmd="pose", x=1.0, y=0.0, yaw=0.0)
    rig.peer.send(cmd="sensors", hz=5)

    def augmented() -> list[dict[str, Any]]:
        return [r for r in rig.peer.lines("sarw/cloud_aug") if r.get("labels")]

    assert wait_for(lambda: bool(augmented()), 60, drain=rig.bus), rig.logs()
    row = augmented()[-1]
    assert "hologram" in row["fields"] and row["n"] > 200
    (label, (count, x, y, z)), *_ = row["labels"].items()
    # the tomato 2 m ahead of a level camera, its centre a few cm above the lens height: optical z 2, y a little up
    assert count > 100 and abs(x) < 0.02 and abs(z - 2.0) < 0.06 and -0.05 < y < 0.02, row
    names = [r["data"] for r in rig.peer.lines("sarw/cloud_labels")]
    assert names and f'"{label}": "t1"' in names[-1]


def test_odometry_and_localisation_move_the_pose_on_the_bus(rig: Rig) -> None:
    rig.peer.send(cmd="pose", x=1.5, y=0.4, yaw=0.3)

    def at(x: float, y: float, yaw: float) -> bool:
        poses: list[RobotPose] = rig.got.get("pose", [])
        if not poses:
            return False
        p = poses[-1].pose
        q = p.orientation
        return math.hypot(p.position[0] - x, p.position[1] - y) < 0.01 and abs(2 * math.atan2(q[2], q[3]) - yaw) < 0.01

    assert wait_for(lambda: at(1.5, 0.4, 0.3), 30, drain=rig.bus), rig.logs()
    rig.peer.send(cmd="pose", x=1.0, y=0.0, yaw=0.0)
    assert wait_for(lambda: at(1.0, 0.0, 0.0), 30, drain=rig.bus), rig.logs()


def test_goal_pose_for_a_planned_path_and_a_stall_reported(rig: Rig) -> None:
    rig.peer.send(cmd="pose", x=1.0, y=0.0, yaw=0.0)
    path = [(1.5, 0.0, 0.0), (2.0, 0.5, 0.0)]
    cmd = RobotCommand(Header(frame_id="map"), "r1", path, 0.3, goal_id="t1")
    key = keys.key(WS, "robot.cmd", robot_id="r1")
    n0 = len(rig.peer.lines("goal_pose"))

    def goals() -> list[dict[str, Any]]:
        return rig.peer.lines("goal_pose")[n0:]

    def sent() -> bool:
        if not goals():
            rig.bus.publish(key, cmd)  # until the bridge has matched the peer
        return bool(goals())

    assert wait_for(sent, 30, drain=rig.bus, interval=0.3), rig.logs()
    g = goals()[0]
    assert g["frame"] == "map" and abs(g["x"] - 2.0) < 1e-6 and abs(g["y"] - 0.5) < 1e-6
    assert abs(g["yaw"] - math.pi / 4) < 1e-3  # facing along the last leg

    # the peer's base never moves: the goal stalls, is reported on the bus and sent again
    def stalled() -> bool:
        return any(isinstance(s, GoalStatus) and s.state is GoalState.STALLED for s in rig.got.get("goal_status", []))

    assert wait_for(stalled, 20, drain=rig.bus), rig.logs()
    assert wait_for(lambda: len(goals()) >= 2, 10, drain=rig.bus)
    assert "no progress" in process_log(rig.bridge)


def test_the_map_comes_onto_the_bus(rig: Rig) -> None:
    rig.peer.send(cmd="map")
    assert wait_for(lambda: bool(rig.got.get("map")), 30, drain=rig.bus), rig.logs()
    m: OccupancyMap = rig.got["map"][-1]
    assert m.cells.shape == (40, 40) and m.resolution == pytest.approx(0.1)
    assert np.all(m.cells[:, 30] == 100) and int((m.cells == 100).sum()) == 40
    assert m.origin.position[:2] == pytest.approx((-2.0, -2.0))


def test_bad_messages_are_counted_and_the_bridge_goes_on(rig: Rig) -> None:
    rig.peer.send(cmd="pose", x=1.0, y=0.0, yaw=0.0)
    rig.peer.send(cmd="sensors", hz=5)
    causes = {"image:size", "cloud:no_xyz", "pose:nan", "map:size"}

    def counted() -> bool:
        rig.peer.send(cmd="bad")
        hs: list[NodeHealth] = rig.got.get("health", [])
        return bool(hs) and causes <= set(hs[-1].rejected)

    assert wait_for(counted, 30, drain=rig.bus, interval=0.5), rig.logs()
    assert rig.bridge.poll() is None
    n = len(rig.peer.lines("sarw/cloud_aug"))
    assert wait_for(lambda: len(rig.peer.lines("sarw/cloud_aug")) > n + 2, 30, drain=rig.bus), rig.logs()
    log = process_log(rig.bridge)
    for cause in causes:  # once per cause, not once per message
        assert log.count(f"[{cause}]") == 1, (cause, log[-2000:])
