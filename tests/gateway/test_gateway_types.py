"""Message types as the reference server knows them, wrong input refused at
the door, services as the reference, and holograms from the headset: roslibpy
(and plain websockets) clients over real sockets against a gateway node and
a coordinator node, each on its own thread on one in-memory bus."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Any

import pytest
import roslibpy
from roslibpy.ros1.actionlib import ActionClient, Goal, SimpleActionServer
from websockets.sync.client import connect

from sarw_edge.bus.memory import MemoryNetwork
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.kinds.gateway import Gateway
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import AgentKind, Header, HeadPose, OwnershipClaim, OwnershipGrant, OwnershipRelease
from tests.gateway.conftest import Inbox, ros_client, running_gateway, running_node, wait_until

WS = "test"


@pytest.fixture(scope="module")
def world() -> Iterator[tuple[Gateway, MemoryNetwork]]:
    net = MemoryNetwork()
    with (
        running_node(CoordinatorNode, {"claim_window_ms": 0.0}, net, "coord"),
        running_gateway({"headsets": [{"human_id": "alice"}], "retry_after_s": 0.1}, net) as gw,
    ):
        yield gw, net


@pytest.fixture
def gw(world: tuple[Gateway, MemoryNetwork]) -> Gateway:
    return world[0]


ros = ros_client


def test_a_publish_with_missing_fields_reaches_every_subscriber_complete_in_its_binding(gw: Gateway) -> None:
    a, b = ros(gw.port), ros(gw.port)
    try:
        got = Inbox()
        roslibpy.Topic(b, "/goal_id", "actionlib_msgs/GoalID").subscribe(got)
        with connect(f"ws://127.0.0.1:{gw.port}/?time=ros2") as r2:
            r2.send(json.dumps({"op": "subscribe", "topic": "/goal_id"}))
            r2.send(json.dumps({"op": "subscribe", "topic": "/pose"}))
            assert wait_until(lambda: len(gw.hub.subscribers.get("/goal_id", {})) == 2)
            pub = roslibpy.Topic(a, "/goal_id", "actionlib_msgs/GoalID")
            pub.advertise()
            pub.publish(roslibpy.Message({"id": "g1"}))
            assert wait_until(lambda: len(got.items) == 1)
            assert got.items[0] == {"stamp": {"secs": 0, "nsecs": 0}, "id": "g1"}  # filled, ROS 1 stamps
            m = json.loads(r2.recv(timeout=10))
            assert m["msg"] == {"stamp": {"sec": 0, "nanosec": 0}, "id": "g1"}  # the ROS 2 binding's form
            # a ROS 1 PoseStamped reaches a ROS 2 subscriber without Header.seq, stamps as sec/nanosec
            pose = roslibpy.Topic(a, "/pose", "geometry_msgs/PoseStamped")
            pose.publish(roslibpy.Message({"header": {"seq": 7, "stamp": {"secs": 3, "nsecs": 5}}}))
            m = json.loads(r2.recv(timeout=10))
            assert m["msg"]["header"] == {"stamp": {"sec": 3, "nanosec": 5}, "frame_id": ""}
            assert m["msg"]["pose"]["orientation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0}
    finally:
        a.close()
        b.close()


def test_an_unknown_field_or_a_wrong_type_is_refused_naming_it_and_the_connection_stays(gw: Gateway) -> None:
    b = ros(gw.port)
    try:
        got = Inbox()
        roslibpy.Topic(b, "/typed", "std_msgs/String").subscribe(got)
        with connect(f"ws://127.0.0.1:{gw.port}") as c:
            c.send(json.dumps({"op": "set_level", "level": "error"}))
            c.send(json.dumps({"op": "advertise", "topic": "/typed", "type": "std_msgs/String"}))
            assert wait_until(lambda: gw.hub.has_subscribers("/typed"))
            before = gw.rejections.counts.get("gateway:field_type", 0)
            c.send(json.dumps({"op": "publish", "topic": "/typed", "msg": {"data": 5}, "id": "p1"}))
            st = json.loads(c.recv(timeout=10))
            assert st["op"] == "status" and st["id"] == "p1" and "field 'data'" in st["msg"]
            c.send(json.dumps({"op": "publish", "topic": "/typed", "msg": {"dat": "x"}, "id": "p2"}))
            st = json.loads(c.recv(timeout=10))
            assert "'dat'" in st["msg"] and "not a field of std_msgs/String" in st["msg"]
            c.send(json.dumps({"op": "publish", "topic": "/typed", "msg": {"data": "fine"}}))
            assert wait_until(lambda: len(got.items) == 1) and got.items == [{"data": "fine"}]
        assert wait_until(lambda: gw.rejections.counts.get("gateway:field_type", 0) == before + 1)
        assert gw.rejections.counts.get("gateway:unknown_field", 0) >= 1
        # a type nobody knows passes as it came
        with connect(f"ws://127.0.0.1:{gw.port}") as c:
            c.send(json.dumps({"op": "subscribe", "topic": "/custom"}))
            c.send(json.dumps({"op": "advertise", "topic": "/custom", "type": "my_msgs/Custom"}))
            c.send(json.dumps({"op": "publish", "topic": "/custom", "msg": {"anything": [1, "x"]}}))
            assert json.loads(c.recv(timeout=10))["msg"] == {"anything": [1, "x"]}
    finally:
        b.close()


def test_a_service_whose_handler_returns_a_falsy_value_is_called_successfully(gw: Gateway) -> None:
    a, b = ros(gw.port), ros(gw.port)
    try:

        def handler(req: Any, resp: Any) -> bool:
            resp["success"] = True
            resp["message"] = f"set to {req['data']}"
            return False  # roslibpy sends this as result: the reference does not pass it on

        roslibpy.Service(a, "/set_flag", "std_srvs/SetBool").advertise(handler)
        assert wait_until(lambda: "/set_flag" in gw.hub.services)
        got = roslibpy.Service(b, "/set_flag", "std_srvs/SetBool").call(
            roslibpy.ServiceRequest({"data": True}), timeout=10
        )
        assert got["success"] is True and got["message"] == "set to True"
    finally:
        a.close()
        b.close()


def test_actionlib_goal_cancel_and_preempt_on_two_connections(gw: Gateway) -> None:
    server_ros, client_ros = ros(gw.port), ros(gw.port)
    try:
        server = SimpleActionServer(server_ros, "/test_action", "actionlib/TestAction")
        goals: list[Any] = []

        def execute(goal: Any) -> None:
            goals.append(goal)
            deadline = time.monotonic() + 10
            while not server.is_preempt_requested() and time.monotonic() < deadline:
                time.sleep(0.02)
            server.set_preempted()

        server.start(execute)
        client = ActionClient(client_ros, "/test_action", "actionlib/TestAction")
        assert wait_until(lambda: gw.hub.has_subscribers("/test_action/goal"))
        assert wait_until(lambda: gw.hub.has_subscribers("/test_action/cancel"))
        goal = Goal(client, roslibpy.Message({"goal": 42}))
        statuses: list[int] = []
        goal.on("status", lambda s: statuses.append(s["status"]))
        results: list[Any] = []
        goal.on("result", results.append)
        goal.send()
        assert wait_until(lambda: goals == [{"goal": 42}])
        goal.cancel()  # {"id": ...} only: the server reads the stamp the gateway filled
        assert wait_until(lambda: bool(results), timeout=15)
        assert results == [{"result": 0}]  # preempted: the result type filled with its defaults
        assert wait_until(lambda: 2 in statuses)  # PREEMPTED
        client.dispose()
    finally:
        server_ros.close()
        client_ros.close()


def test_a_string_on_a_head_topic_never_becomes_a_head_pose(world: tuple[Gateway, MemoryNetwork]) -> None:
    gw, net = world
    probe = net.endpoint(WS, "probe-head")
    heads: list[HeadPose] = []
    probe.subscribe(keys.pattern(WS, "human.head"), lambda k, f: heads.append(f))
    before = gw.rejections.total
    with connect(f"ws://127.0.0.1:{gw.port}") as c:
        c.send(json.dumps({"op": "set_level", "level": "error"}))
        c.send(json.dumps({"op": "publish", "topic": "/alice/head", "msg": {"data": "hello"}}))
        assert "'data'" in json.loads(c.recv(timeout=10))["msg"]
        c.send(json.dumps({"op": "publish", "topic": "/alice/head", "msg": {}}))  # all defaults: no pose
        assert "all zeros" in json.loads(c.recv(timeout=10))["msg"]
        c.send(json.dumps({"op": "advertise", "topic": "/alice/head", "type": "std_msgs/String"}))
        assert "takes geometry_msgs/PoseStamped" in json.loads(c.recv(timeout=10))["msg"]
        good = {"pose": {"position": {"x": 0.5}, "orientation": {"w": 1.0}}}
        c.send(json.dumps({"op": "publish", "topic": "/alice/head", "msg": good}))
        assert wait_until(lambda: probe.inbox.drain() >= 0 and len(heads) == 1)
    assert heads[0].pose.position[0] == 0.5  # the only head pose on the bus is the good one
    assert gw.rejections.total >= before + 3
    probe.close()


def _call(r: roslibpy.Ros, name: str, typ: str, args: dict[str, Any]) -> tuple[bool, Any]:
    try:
        return True, roslibpy.Service(r, name, typ).call(roslibpy.ServiceRequest(args), timeout=10)
    except roslibpy.core.ServiceException as err:
        return False, err.args[0]


def test_spawn_move_refusal_feedback_release_and_removal_from_a_headset(world: tuple[Gateway, MemoryNetwork]) -> None:
    gw, net = world
    h = ros(gw.port)
    robot = net.endpoint(WS, "robot")
    token = keys.key(WS, "live", device_id="bot", node_id="robot1", incarnation="i1")
    robot.declare_token(token)
    try:
        pose = {"position": {"x": 1.5, "y": 0.5, "z": 0.8}, "orientation": {"w": 1.0}}
        ok, got = _call(
            h, "/sarw/spawn_hologram", "sarw_msgs/SpawnHologram", {"id": "box1", "model": "tomato", "pose": pose}
        )
        assert ok and got == {"ok": True, "reason": "", "id": "box1"}
        seen, refusals = Inbox(), Inbox()
        roslibpy.Topic(h, "/alice/hologram/box1", "geometry_msgs/PoseStamped").subscribe(seen)
        roslibpy.Topic(h, "/alice/refusals", "std_msgs/String").subscribe(refusals)
        assert wait_until(lambda: any(m["pose"]["position"]["x"] == 1.5 for m in seen.items))
        mover = roslibpy.Topic(h, "/alice/hologram/box1", "geometry_msgs/PoseStamped")
        mover.publish(
            roslibpy.Message({"pose": {"position": {"x": 2.0, "y": 0.5, "z": 0.8}, "orientation": {"w": 1.0}}})
        )
        assert wait_until(lambda: any(m["pose"]["position"]["x"] == 2.0 for m in seen.items))
        assert wait_until(lambda: not gw.holds.holds, timeout=5)  # let go when idle (release_after_s)
        # a robot takes it: the headset's move is refused, and told why
        claim = OwnershipClaim(Header(), "box1", "robot1", AgentKind.ROBOT, token)
        assert wait_until(
            lambda: any(
                isinstance(f, OwnershipGrant)
                for _, f in robot.query(
                    keys.key(WS, "coord.claim", hologram_id="box1", agent_id="robot1"), claim, timeout=5
                )
            )
        )
        mover.publish(
            roslibpy.Message({"pose": {"position": {"x": 3.0, "y": 0.5, "z": 0.8}, "orientation": {"w": 1.0}}})
        )
        assert wait_until(lambda: bool(refusals.items))
        assert json.loads(refusals.items[0]["data"]) == {"hologram_id": "box1", "owner": "robot1", "reason": "held"}
        ok, got = _call(h, "/sarw/remove_hologram", "sarw_msgs/RemoveHologram", {"id": "box1"})
        assert not ok  # the robot holds it
        robot.query(
            keys.key(WS, "coord.release", hologram_id="box1", agent_id="robot1"),
            OwnershipRelease(Header(), "box1", "robot1"),
            timeout=5,
        )
        ok, got = _call(h, "/sarw/remove_hologram", "sarw_msgs/RemoveHologram", {"id": "box1"})
        assert ok and got == {"ok": True, "reason": ""}
        ok, got = _call(h, "/sarw/list_holograms", "sarw_msgs/ListHolograms", {})
        assert ok and "box1" not in [x["hologram_id"] for x in got["holograms"]]
        # a mesh of the headset's own, and a spawn that cannot be
        ok, got = _call(
            h,
            "/sarw/spawn_hologram",
            "sarw_msgs/SpawnHologram",
            {"id": "bad", "mesh_b64": "AAAA", "mesh_format": "ply", "pose": pose},
        )
        assert not ok
    finally:
        h.close()
        robot.close()


def test_claim_and_release_refusals_alike(gw: Gateway) -> None:
    h = ros(gw.port)
    try:
        ok, why = _call(h, "/sarw/claim", "sarw_msgs/Claim", {"hologram_id": "nowhere"})
        assert not ok and "reason" in str(why)
        ok, why = _call(h, "/sarw/release", "sarw_msgs/Release", {"hologram_id": "nowhere"})
        assert not ok and "reason" in str(why)
        ok, why = _call(h, "/sarw/claim", "sarw_msgs/Claim", {"hologram": "x"})
        assert not ok and "'hologram'" in str(why)  # an unknown field, named
    finally:
        h.close()
