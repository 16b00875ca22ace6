"""End to end over real processes: a zenoh router, the coordinator node, two
gateway nodes (``sarw-edge node gateway``), roslibpy clients (asyncio
transport) as headset apps, and a test session acting as a robot."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
import roslibpy

from sarw_edge import geometry as g
from sarw_edge.bus.zenoh_bus import ZenohBus
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    AgentKind,
    Alignment,
    Frame,
    Header,
    HeadPose,
    HologramMove,
    HologramStates,
    OwnershipClaim,
    OwnershipGrant,
    OwnershipRelease,
)
from sarw_testkit.procs import free_port, kill_all, open_test_bus, process_log, spawn_node, stop_process, zenoh_router
from tests.gateway.conftest import Inbox, ros_client

WS = "test"
H1 = (2.0, 1.0, 0.8)
#: alice's headset world in map
T_MAP_HOLO_A = g.matrix_from_pose([0.5, -1.0, 0.0], g.quat_from_yaw(-0.7))


@dataclass
class World:
    bus: ZenohBus
    ws_a: int
    ws_b: int
    procs: list[Any]
    token: str
    frames: dict[str, list[Frame]]


def _wait_port(port: int, timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return True
        time.sleep(0.05)
    return False


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    port = free_port()
    ws_a, ws_b = free_port(), free_port()
    headsets = [{"human_id": "alice"}, {"human_id": "bob", "axes": "unity", "time": "ros2"}]
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:
        procs = []
        try:
            procs.append(
                spawn_node(
                    "coordinator",
                    "coord",
                    port,
                    {"holograms": [{"id": "h1", "model": "tomato", "position": list(H1)}]},
                    WS,
                )
            )
            common = {"headsets": headsets, "retry_after_s": 0.1, "release_after_s": 0.6}
            procs.append(spawn_node("gateway", "gwa", port, {**common, "port": ws_a}, WS))
            procs.append(spawn_node("gateway", "gwb", port, {**common, "port": ws_b}, WS, device="dev2"))
            for p, ws in ((procs[1], ws_a), (procs[2], ws_b)):
                assert _wait_port(ws), process_log(p)
            frames: dict[str, list[Frame]] = {"head": [], "move": [], "state": []}
            bus.subscribe(keys.pattern(WS, "human.head"), lambda k, f: frames["head"].append(f))
            bus.subscribe(keys.pattern(WS, "hologram.move"), lambda k, f: frames["move"].append(f))
            bus.subscribe(keys.pattern(WS, "holograms.state"), lambda k, f: frames["state"].append(f))
            token = keys.key(WS, "live", device_id="bot", node_id="robot1", incarnation="i1")
            bus.declare_token(token)
            time.sleep(0.5)
            bus.publish(
                keys.key(WS, "human.alignment", human_id="alice"),
                Alignment(Header(frame_id="map"), "alice", g.pose_msg_from_matrix(T_MAP_HOLO_A), 0.95),
            )
            yield World(bus, ws_a, ws_b, procs, token, frames)
        finally:
            for p in procs:
                stop_process(p)
            kill_all()


def drain_until(w: World, cond: Any, timeout: float = 15.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        w.bus.inbox.drain(timeout=0.02)
        if cond():
            return True
    return bool(cond())


client = ros_client


def pose_msg(p: Any, q: Any) -> roslibpy.Message:
    return roslibpy.Message(
        {
            "header": {"frame_id": "Unity", "stamp": {"secs": 1, "nsecs": 0}},
            "pose": {
                "position": dict(zip("xyz", map(float, p), strict=True)),
                "orientation": dict(zip("xyzw", map(float, q), strict=True)),
            },
        }
    )


def robot_claim(w: World) -> None:
    claim = OwnershipClaim(Header(), "h1", "robot1", AgentKind.ROBOT, w.token)
    for _ in range(50):
        replies = w.bus.query(keys.key(WS, "coord.claim", hologram_id="h1", agent_id="robot1"), claim, timeout=5)
        if any(isinstance(f, OwnershipGrant) for _, f in replies):
            return
        time.sleep(0.05)  # the claim window was open ("pending"): ask again
    raise AssertionError(f"robot claim not granted: {replies}")


def robot_release(w: World) -> None:
    w.bus.query(
        keys.key(WS, "coord.release", hologram_id="h1", agent_id="robot1"),
        OwnershipRelease(Header(), "h1", "robot1"),
        timeout=5,
    )


def state_of(w: World) -> Any:
    for f in reversed(w.frames["state"]):
        assert isinstance(f, HologramStates)
        for s in f.states:
            if s.hologram_id == "h1":
                return s
    return None


def test_camera_pose_arrives_on_zenoh_as_the_head_pose(world: World) -> None:
    ros = client(world.ws_a)
    try:
        q = g.quat_from_yaw(0.4)
        roslibpy.Topic(ros, "/alice/head", "geometry_msgs/PoseStamped").publish(pose_msg([1.0, -0.5, 1.7], q))
        p_u, q_u = g.position_unity_from_ros([1.0, -0.5, 1.7]), g.quat_unity_from_ros(q)
        roslibpy.Topic(ros, "/bob/head", "geometry_msgs/msg/PoseStamped").publish(pose_msg(p_u, q_u))
        assert drain_until(world, lambda: {f.human_id for f in world.frames["head"]} >= {"alice", "bob"})
        for f in world.frames["head"]:
            assert isinstance(f, HeadPose)
            assert f.header.frame_id == f"holo/{f.human_id}"
            np.testing.assert_allclose(f.pose.position, [1.0, -0.5, 1.7], atol=1e-6)
            assert g.quat_angle(f.pose.orientation, q) < 1e-6
    finally:
        ros.close()


def test_robot_move_reaches_headsets_in_their_frame_and_axes(world: World) -> None:
    T_map_holo = T_MAP_HOLO_A
    ros = client(world.ws_a)
    try:
        ga, gb = Inbox(), Inbox()
        roslibpy.Topic(ros, "/alice/hologram/h1", "geometry_msgs/PoseStamped").subscribe(ga)
        roslibpy.Topic(ros, "/bob/hologram/h1", "geometry_msgs/PoseStamped").subscribe(gb)
        time.sleep(0.3)
        robot_claim(world)
        T_map_obj = g.matrix_from_pose([3.0, 1.5, 0.7], g.quat_from_yaw(1.1))
        world.bus.publish(
            keys.key(WS, "hologram.move", hologram_id="h1", agent_id="robot1"),
            HologramMove(Header(), "h1", "robot1", g.pose_msg_from_matrix(T_map_obj)),
        )

        def at(items: list[Any], x: float, unity: bool) -> bool:
            for m in items:
                p = [m["pose"]["position"][k] for k in "xyz"]
                if unity:
                    p = g.position_ros_from_unity(p).tolist()
                if abs(p[0] - x) < 1e-6:
                    return True
            return False

        p_a, q_a = g.pose_from_matrix(g.invert_transform(T_map_holo) @ T_map_obj)
        assert drain_until(world, lambda: at(ga.items, p_a[0], False) and at(gb.items, 3.0, True))
        ma = next(m for m in ga.items if abs(m["pose"]["position"]["x"] - p_a[0]) < 1e-6)
        np.testing.assert_allclose([ma["pose"]["position"][k] for k in "xyz"], p_a, atol=1e-6)
        assert g.quat_angle([ma["pose"]["orientation"][k] for k in "xyzw"], q_a) < 1e-6
        mb = gb.items[-1]
        q_b = g.quat_ros_from_unity([mb["pose"]["orientation"][k] for k in "xyzw"])
        assert g.quat_angle(q_b, g.quat_from_yaw(1.1)) < 1e-6
        assert set(mb["header"]["stamp"]) == {"sec", "nanosec"}
    finally:
        robot_release(world)
        ros.close()


def test_human_move_refused_while_a_robot_holds_then_claimed_and_relayed(world: World) -> None:
    robot_claim(world)
    ros = client(world.ws_a)
    try:
        watch = Inbox()
        topic = roslibpy.Topic(ros, "/alice/hologram/h1", "geometry_msgs/PoseStamped")
        topic.subscribe(watch)
        n_moves = len(world.frames["move"])
        for _ in range(5):
            topic.publish(pose_msg([7.0, 7.0, 1.0], [0, 0, 0, 1]))
            time.sleep(0.05)
        drain_until(world, lambda: False, timeout=0.8)
        assert [
            m for m in world.frames["move"][n_moves:] if isinstance(m, HologramMove) and m.agent_id == "alice"
        ] == []
        assert all(abs(m["pose"]["position"]["x"] - 7.0) > 1e-6 for m in watch.items)  # never shown
        robot_release(world)
        time.sleep(0.2)
        topic.publish(pose_msg([6.0, 6.0, 1.0], [0, 0, 0, 1]))

        def relayed() -> bool:
            s = state_of(world)
            return (
                any(isinstance(m, HologramMove) and m.agent_id == "alice" for m in world.frames["move"][n_moves:])
                and s is not None
                and s.owner == "alice"
            )

        assert drain_until(world, relayed)
        mv = next(m for m in world.frames["move"][n_moves:] if isinstance(m, HologramMove) and m.agent_id == "alice")
        p_map = g.transform_points(T_MAP_HOLO_A, np.array([[6.0, 6.0, 1.0]]))[0]
        np.testing.assert_allclose(mv.pose.position, p_map, atol=1e-5)  # the move is in map
        # released when the app stops moving it
        assert drain_until(world, lambda: state_of(world) is not None and state_of(world).owner == "")
    finally:
        ros.close()


def test_unmapped_topics_pass_between_two_gateways_once(world: World) -> None:
    a, b = client(world.ws_a), client(world.ws_b)
    try:
        got_a, got_b = Inbox(), Inbox()
        roslibpy.Topic(a, "/chatter", "std_msgs/String").subscribe(got_a)
        roslibpy.Topic(b, "/chatter", "std_msgs/String").subscribe(got_b)
        time.sleep(0.5)
        pub = roslibpy.Topic(a, "/chatter", "std_msgs/String")
        for i in range(3):
            pub.publish(roslibpy.Message({"data": f"c{i}"}))
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and (len(got_a.items) < 3 or len(got_b.items) < 3):
            time.sleep(0.02)
        time.sleep(0.3)  # a duplicate would arrive by now
        assert [m["data"] for m in got_a.items] == ["c0", "c1", "c2"]
        assert [m["data"] for m in got_b.items] == ["c0", "c1", "c2"]
    finally:
        a.close()
        b.close()


def test_a_service_advertised_through_one_gateway_is_called_through_the_other(world: World) -> None:
    a, b = client(world.ws_a), client(world.ws_b)
    try:

        def add(req: Any, resp: Any) -> bool:
            resp["sum"] = req["a"] + req["b"]
            return True

        svc = roslibpy.Service(a, "/add_two_ints", "rospy_tutorials/AddTwoInts")
        svc.advertise(add)
        remote = roslibpy.Service(b, "/add_two_ints", "rospy_tutorials/AddTwoInts")
        result: Any = None
        deadline = time.monotonic() + 10
        while result is None:  # until gateway a's queryable is declared and known to the router
            try:
                result = remote.call(roslibpy.ServiceRequest({"a": 2, "b": 40}), timeout=10)
            except roslibpy.core.ServiceException:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        assert result["sum"] == 42
        svc.unadvertise()
        deadline = time.monotonic() + 10
        with pytest.raises(roslibpy.core.ServiceException, match="does not exist"):
            while time.monotonic() < deadline:
                remote.call(roslibpy.ServiceRequest({"a": 1, "b": 1}), timeout=10)
                time.sleep(0.1)
    finally:
        a.close()
        b.close()
