"""The gateway node under the lockstep driver, with the real coordinator node:
mapping, axes and frames, claims on a human's behalf, services. No sockets
(the hub runs inline); the real-socket tests are in test_gateway_roslibpy.py."""

from __future__ import annotations

import base64
import json
from typing import Any

import numpy as np
import pytest

from sarw_edge import geometry as g
from sarw_edge.gateway.server import InlineRunner
from sarw_edge.gateway.session import ClientSession
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.kinds.gateway import Gateway
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    AgentKind,
    Alignment,
    GameEvent,
    Header,
    HeadPose,
    HologramMove,
    OwnershipClaim,
    OwnershipGrant,
    RosMessage,
    SpatialMesh,
)

WS = "sim"
H1_POS = (2.0, 1.0, 0.8)


@pytest.fixture
def world() -> Any:
    ls = Lockstep(WS, health=False)
    ls.add(
        CoordinatorNode,
        "coord",
        {"claim_window_ms": 0.0, "holograms": [{"id": "h1", "model": "tomato", "position": list(H1_POS)}]},
    )
    gw = ls.add(
        Gateway,
        "gw",
        {
            "headsets": [{"human_id": "alice"}, {"human_id": "bob", "axes": "unity", "time": "ros2"}],
            "release_after_s": 1.0,
        },
    )
    try:
        yield ls, gw
    finally:
        ls.close()


def runner(gw: Gateway) -> InlineRunner:
    assert isinstance(gw.runner, InlineRunner)
    return gw.runner


def settle(ls: Lockstep) -> None:
    """Deliver everything, letting the coordinator's state batching (a few
    ms) run out."""
    ls.run_until(ls.clock.now() + 0.02)


def send(ls: Lockstep, gw: Gateway, c: ClientSession, **msg: Any) -> None:
    runner(gw).feed(c, json.dumps(msg))
    settle(ls)


def received(c: ClientSession, topic: str | None = None) -> list[dict[str, Any]]:
    out = [json.loads(x) for x in c.data_to_send() if isinstance(x, str)]
    return [m for m in out if topic is None or m.get("topic") == topic]


def pose_stamped(p: tuple[float, ...], q: tuple[float, ...] = (0, 0, 0, 1), stamp: Any = None) -> dict[str, Any]:
    return {
        "header": {"frame_id": "Unity", "stamp": stamp or {"secs": 5, "nsecs": 0}},
        "pose": {
            "position": dict(zip("xyz", p, strict=True)),
            "orientation": dict(zip("xyzw", q, strict=True)),
        },
    }


def msg_pose(m: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    pose = m["msg"]["pose"]
    return (
        np.array([pose["position"][k] for k in "xyz"]),
        np.array([pose["orientation"][k] for k in "xyzw"]),
    )


def robot(ls: Lockstep) -> tuple[Any, str]:
    bus = ls.network.endpoint(WS, "robot")
    token = keys.key(WS, "live", device_id="bot", node_id="robot1", incarnation="i1")
    bus.declare_token(token)
    settle(ls)
    return bus, token


def test_head_pose_from_a_ros_headset_and_a_unity_headset(world: Any) -> None:
    ls, gw = world
    bus = ls.network.endpoint(WS, "probe")
    heads: list[HeadPose] = []
    bus.subscribe(keys.pattern(WS, "human.head"), lambda k, f: heads.append(f))
    c = runner(gw).connect()
    q = g.quat_from_yaw(0.3)
    send(ls, gw, c, op="publish", topic="/alice/head", msg=pose_stamped((1.0, 2.0, 1.6), tuple(q)))
    # bob's app sends raw Unity values: (x, y, z)_u = (-y, z, x) of the ROS point
    p_u = g.position_unity_from_ros([1.0, 2.0, 1.6])
    q_u = g.quat_unity_from_ros(q)
    send(ls, gw, c, op="publish", topic="/bob/head", msg=pose_stamped(tuple(p_u), tuple(q_u)))
    bus.inbox.drain()
    assert [h.human_id for h in heads] == ["alice", "bob"]
    for h in heads:
        assert h.header.frame_id == f"holo/{h.human_id}"
        np.testing.assert_allclose(h.pose.position, (1.0, 2.0, 1.6), atol=1e-6)
        assert g.quat_angle(h.pose.orientation, q) < 1e-6


def test_hologram_state_reaches_each_headset_in_its_frame_and_axes(world: Any) -> None:
    ls, gw = world
    bus, token = robot(ls)
    # alice's headset world is 90 degrees yawed and 1 m off map
    T_map_holo = g.matrix_from_pose([1.0, 0.0, 0.0], g.quat_from_yaw(np.pi / 2))
    bus.publish(
        keys.key(WS, "human.alignment", human_id="alice"),
        Alignment(Header(frame_id="map"), "alice", g.pose_msg_from_matrix(T_map_holo), 0.9),
    )
    settle(ls)
    ca, cb = runner(gw).connect(), runner(gw).connect()
    send(ls, gw, ca, op="subscribe", topic="/alice/hologram/h1", type="geometry_msgs/PoseStamped")
    send(ls, gw, cb, op="subscribe", topic="/bob/hologram/h1")
    # the current state comes at once on subscribe
    assert len(received(ca)) == 1 and len(received(cb)) == 1
    (ans,) = bus.query(
        keys.key(WS, "coord.claim", hologram_id="h1", agent_id="robot1"),
        OwnershipClaim(Header(), "h1", "robot1", AgentKind.ROBOT, token),
    )
    assert isinstance(ans[1], OwnershipGrant)
    T_map_obj = g.matrix_from_pose([3.0, 2.0, 0.5], g.quat_from_yaw(0.2))
    bus.publish(
        keys.key(WS, "hologram.move", hologram_id="h1", agent_id="robot1"),
        HologramMove(Header(), "h1", "robot1", g.pose_msg_from_matrix(T_map_obj)),
    )
    settle(ls)
    ma = received(ca)[-1]  # the grant (owner changed), then the move
    p, q = msg_pose(ma)
    p_exp, q_exp = g.pose_from_matrix(g.invert_transform(T_map_holo) @ T_map_obj)
    np.testing.assert_allclose(p, p_exp, atol=1e-6)
    assert g.quat_angle(q, q_exp) < 1e-6
    assert ma["msg"]["header"]["frame_id"] == "holo/alice" and "secs" in ma["msg"]["header"]["stamp"]
    mb = received(cb)[-1]
    p, q = msg_pose(mb)  # bob: no alignment yet (identity), Unity axes, ROS 2 stamps
    np.testing.assert_allclose(g.position_ros_from_unity(p), [3.0, 2.0, 0.5], atol=1e-6)
    assert g.quat_angle(g.quat_ros_from_unity(q), g.quat_from_yaw(0.2)) < 1e-6
    assert set(mb["msg"]["header"]["stamp"]) == {"sec", "nanosec"}


def test_human_move_is_claimed_relayed_released_and_refused_while_a_robot_holds(world: Any) -> None:
    ls, gw = world
    coord = ls.node("coord")
    c = runner(gw).connect()
    other = runner(gw).connect()
    send(ls, gw, other, op="subscribe", topic="/alice/hologram/h1")
    received(other)
    send(ls, gw, c, op="publish", topic="/alice/hologram/h1", msg=pose_stamped((4.0, 0.0, 1.0)))
    st = coord.core.states()[0]
    assert st.owner == "alice" and st.pose.position == pytest.approx((4.0, 0.0, 1.0))
    # subscribers get the coordinator's state, not the headset's message
    ms = received(other)  # the grant's state (where it was), then the move's
    assert [m["msg"]["pose"]["position"]["x"] for m in ms] == pytest.approx([H1_POS[0], 4.0])
    send(ls, gw, c, op="publish", topic="/alice/hologram/h1", msg=pose_stamped((4.5, 0.0, 1.0)))
    assert coord.core.states()[0].pose.position[0] == pytest.approx(4.5)
    # the app stops moving it: released after release_after_s
    ls.run_until(ls.clock.now() + 1.5)
    assert coord.core.states()[0].owner == ""
    # a robot takes it; the human's move is refused and not relayed
    bus, token = robot(ls)
    (ans,) = bus.query(
        keys.key(WS, "coord.claim", hologram_id="h1", agent_id="robot1"),
        OwnershipClaim(Header(), "h1", "robot1", AgentKind.ROBOT, token),
    )
    assert isinstance(ans[1], OwnershipGrant)
    settle(ls)
    received(other)
    received(c)
    send(ls, gw, c, op="subscribe", topic="/alice/hologram/h1")
    received(c)
    send(ls, gw, c, op="publish", topic="/alice/hologram/h1", msg=pose_stamped((9.0, 9.0, 1.0)))
    st = coord.core.states()[0]
    assert st.owner == "robot1" and st.pose.position[0] == pytest.approx(4.5)
    assert received(other) == []
    # the mover is shown the true state again
    (back,) = received(c)
    assert back["msg"]["pose"]["position"]["x"] == pytest.approx(4.5)
    assert gw.holds.counters["refusals"] == 1


def test_disconnect_and_release_topic_end_the_hold(world: Any) -> None:
    ls, gw = world
    coord = ls.node("coord")
    c = runner(gw).connect()
    send(ls, gw, c, op="publish", topic="/alice/hologram/h1", msg=pose_stamped((1.0, 1.0, 1.0)))
    assert coord.core.states()[0].owner == "alice"
    send(ls, gw, c, op="publish", topic="/alice/release", msg={"data": "h1"})
    assert coord.core.states()[0].owner == ""
    send(ls, gw, c, op="publish", topic="/alice/holograms", msg={"transforms": [
        {"header": {"frame_id": "Unity"}, "child_frame_id": "h1",
         "transform": {"translation": {"x": 2.0, "y": 0.0, "z": 0.0}, "rotation": {"w": 1.0}}},
    ]})  # fmt: skip
    assert coord.core.states()[0].owner == "alice"
    runner(gw).disconnect(c)
    settle(ls)
    assert coord.core.states()[0].owner == ""


def test_services_claim_release_and_list(world: Any) -> None:
    ls, gw = world
    coord = ls.node("coord")
    c = runner(gw).connect()
    send(ls, gw, c, op="call_service", service="/sarw/list_holograms", id="l1")
    (r,) = received(c)
    assert r["result"] is True and [h["hologram_id"] for h in r["values"]["holograms"]] == ["h1"]
    assert r["values"]["holograms"][0]["pose"]["position"]["x"] == pytest.approx(H1_POS[0])
    send(ls, gw, c, op="call_service", service="/sarw/claim", args={"hologram_id": "h1", "agent_id": "alice"}, id=1)
    (r,) = received(c)
    assert r["values"]["granted"] is True and coord.core.states()[0].owner == "alice"
    ls.run_until(ls.clock.now() + 3.0)  # a service claim is not released when idle
    assert coord.core.states()[0].owner == "alice"
    c2 = runner(gw).connect()
    send(ls, gw, c2, op="call_service", service="/sarw/claim", args={"hologram_id": "h1", "agent_id": "bob"}, id=2)
    (r,) = received(c2)
    assert r["values"] == {"granted": False, "owner": "alice", "reason": r["values"]["reason"]}
    send(ls, gw, c, op="call_service", service="/sarw/release", args={"hologram_id": "h1"}, id=3)
    (r,) = received(c)
    assert r["values"]["ok"] is True and coord.core.states()[0].owner == ""
    send(ls, gw, c, op="call_service", service="/sarw/claim", args={}, id=4)
    (r,) = received(c)
    assert r["result"] is False and "hologram_id" in r["values"]["reason"]
    # one convention: a refusal is a failed call whose values say why, for release as for claim
    send(ls, gw, c2, op="call_service", service="/sarw/release", args={"hologram_id": "h1"}, id=5)
    (r,) = received(c2)
    assert r["result"] is False and r["values"] == {"ok": False, "reason": r["values"]["reason"]}
    assert r["values"]["reason"]
    send(ls, gw, c, op="call_service", service="/sarw/claim", args={"hologram_id": "nope"}, id=6)
    (r,) = received(c)
    assert r["result"] is False and r["values"]["granted"] is False and r["values"]["reason"]
    send(ls, gw, c, op="call_service", service="/sarw/claim", args={"hologram_id": "h1", "who": "x"}, id=7)
    (r,) = received(c)
    assert r["result"] is False and "'who'" in r["values"]["reason"]  # an unknown field, named


def test_mesh_and_pass_through(world: Any) -> None:
    ls, gw = world
    bus = ls.network.endpoint(WS, "probe")
    meshes: list[SpatialMesh] = []
    ros: list[RosMessage] = []
    bus.subscribe(keys.pattern(WS, "human.mesh"), lambda k, f: meshes.append(f))
    bus.subscribe(keys.pattern(WS, "ros"), lambda k, f: ros.append(f))
    c = runner(gw).connect()
    mesh = {
        "vertices": [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 1.0, "y": 0.0, "z": 0.0}, {"x": 0.0, "y": 1.0, "z": 0.0}],
        "triangles": [{"vertex_indices": [0, 1, 2]}],
    }
    send(ls, gw, c, op="publish", topic="/bob/spatial_mesh", msg=mesh)  # bob: unity axes
    bus.inbox.drain()
    (m,) = meshes
    np.testing.assert_allclose(m.vertices, g.position_ros_from_unity(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]])))
    assert m.faces.tolist() == [[0, 2, 1]] and m.header.frame_id == "holo/bob"
    send(ls, gw, c, op="advertise", topic="/chatter", type="std_msgs/String")
    send(ls, gw, c, op="subscribe", topic="/chatter")
    send(ls, gw, c, op="publish", topic="/chatter", msg={"data": "hi"})
    bus.inbox.drain()
    assert [(r.topic, r.type, json.loads(r.msg_json)) for r in ros] == [("chatter", "std_msgs/String", {"data": "hi"})]
    assert len(received(c, "/chatter")) == 1  # the zenoh echo of its own message is not delivered again
    # another gateway's message is delivered
    bus.publish(
        keys.key(WS, "ros", topic="chatter"),
        RosMessage(Header(source="dev/gw2"), "chatter", "std_msgs/String", '{"data":"from afar"}'),
    )
    settle(ls)
    assert [m["msg"]["data"] for m in received(c, "/chatter")] == ["from afar"]


def test_bad_messages_are_counted_and_the_node_goes_on(world: Any) -> None:
    ls, gw = world
    c = runner(gw).connect()
    send(ls, gw, c, op="publish", topic="/alice/head", msg={"pose": {"position": {"x": "far"}}})
    send(ls, gw, c, op="publish", topic="/alice/hologram/bad id", msg=pose_stamped((0, 0, 0)))
    runner(gw).feed(c, "{nope")
    settle(ls)
    assert gw.rejections.total >= 2
    send(ls, gw, c, op="call_service", service="/sarw/list_holograms", id="ok")
    assert received(c)[0]["result"] is True


def test_head_map_option_and_params_checked_at_load() -> None:
    from sarw_edge.errors import ConfigError
    from sarw_edge.kinds.gateway import GatewayParams
    from sarw_edge.node.params import parse_params

    ls = Lockstep(WS, health=False)
    try:
        gw = ls.add(Gateway, "gw", {"headsets": [{"human_id": "alice"}], "publish_head_map": True})
        bus = ls.network.endpoint(WS, "probe")
        heads: list[HeadPose] = []
        bus.subscribe(keys.pattern(WS, "human.head_map"), lambda k, f: heads.append(f))
        T_map_holo = g.matrix_from_pose([1.0, 2.0, 0.0], g.quat_from_yaw(0.5))
        bus.publish(
            keys.key(WS, "human.alignment", human_id="alice"),
            Alignment(Header(frame_id="map"), "alice", g.pose_msg_from_matrix(T_map_holo), 0.9),
        )
        settle(ls)
        send(ls, gw, runner(gw).connect(), op="publish", topic="/alice/head", msg=pose_stamped((1.0, 0.0, 1.5)))
        bus.inbox.drain()
        (h,) = heads
        assert h.header.frame_id == "map"
        np.testing.assert_allclose(h.pose.position, g.transform_points(T_map_holo, [[1.0, 0.0, 1.5]])[0], atol=1e-6)
    finally:
        ls.close()
    for bad, field in (
        ({"headsets": [{"human_id": "a b"}]}, "human_id"),
        (
            {
                "headsets": [{"human_id": "a"}],
                "routes": [{"topic": "/{human_id}/x", "role": "head", "type": "std_msgs/String"}],
            },
            "type",
        ),
        ({"tls_cert": "c.pem"}, "tls_key"),
        ({"headsets": [{"human_id": "a", "axes": "left"}]}, "axes"),
    ):
        with pytest.raises(ConfigError) as info:
            parse_params(GatewayParams, bad)
        assert field in str(info.value)


def test_tf_holograms_events_and_camera(world: Any) -> None:
    ls, gw = world
    bus = ls.network.endpoint(WS, "probe")
    images: list[Any] = []
    bus.subscribe(keys.pattern(WS, "human.camera"), lambda k, f: images.append(f))
    c = runner(gw).connect()
    send(ls, gw, c, op="subscribe", topic="/bob/holograms", type="tf2_msgs/msg/TFMessage")
    (m,) = received(c)
    (tf,) = m["msg"]["transforms"]
    assert tf["child_frame_id"] == "h1" and tf["header"]["frame_id"] == "holo/bob"
    t = tf["transform"]["translation"]
    np.testing.assert_allclose(g.position_ros_from_unity([t["x"], t["y"], t["z"]]), H1_POS, atol=1e-6)
    send(ls, gw, c, op="subscribe", topic="/alice/events")
    bus.publish(keys.key(WS, "game.events"), GameEvent(Header(), "collected", "h1", "alice"))
    settle(ls)
    assert [x["msg"]["data"] for x in received(c, "/alice/events")] == ["collected h1 alice"]
    jpeg = b"\xff\xd8\xff\xe0fake"
    send(
        ls,
        gw,
        c,
        op="publish",
        topic="/alice/camera/compressed",
        msg={"header": {"stamp": {"sec": 3, "nanosec": 5}}, "format": "jpeg", "data": base64.b64encode(jpeg).decode()},
    )
    bus.inbox.drain()
    (img,) = images
    assert img.data == jpeg and img.format == "jpeg" and img.source_id == "alice"


def test_a_unity_app_moves_a_hologram_in_its_own_axes(world: Any) -> None:
    ls, gw = world
    coord = ls.node("coord")
    bus = ls.network.endpoint(WS, "probe")
    T_map_holo = g.matrix_from_pose([0.0, 1.0, 0.0], g.quat_from_yaw(np.pi))
    bus.publish(
        keys.key(WS, "human.alignment", human_id="bob"),
        Alignment(Header(frame_id="map"), "bob", g.pose_msg_from_matrix(T_map_holo), 0.9),
    )
    settle(ls)
    c = runner(gw).connect()
    q = g.quat_from_yaw(0.25)
    p_u, q_u = g.position_unity_from_ros([1.0, 0.5, 0.9]), g.quat_unity_from_ros(q)
    send(ls, gw, c, op="publish", topic="/bob/hologram/h1", msg=pose_stamped(tuple(p_u), tuple(q_u)))
    st = coord.core.states()[0]
    assert st.owner == "bob"
    p_exp, q_exp = g.pose_from_matrix(T_map_holo @ g.matrix_from_pose([1.0, 0.5, 0.9], q))
    np.testing.assert_allclose(st.pose.position, p_exp, atol=1e-5)
    assert g.quat_angle(st.pose.orientation, q_exp) < 1e-5


def test_services_act_only_for_the_humans_a_connection_speaks_for(world: Any) -> None:
    """A claim or release for a human that is not one of this gateway's
    headsets, or not one the connection's token speaks for, is refused and
    counted; without ``agent_id`` a connection speaking for several humans
    must say which."""
    ls, gw = world
    coord = ls.node("coord")
    c = runner(gw).connect()
    c.humans = frozenset({"alice"})  # as the server sets it from alice's own token
    for n, args in enumerate(
        [{"hologram_id": "h1", "agent_id": "bob"}, {"hologram_id": "h1", "agent_id": "mallory"}], start=1
    ):
        for service in ("/sarw/claim", "/sarw/release"):
            send(ls, gw, c, op="call_service", service=service, args=args, id=f"{service}{n}")
            (r,) = received(c)
            assert r["result"] is False and "speaks for (alice)" in r["values"]["reason"], r
    assert coord.core.states()[0].owner == "" and gw.counters["services_refused"] == 4
    send(ls, gw, c, op="call_service", service="/sarw/claim", args={"hologram_id": "h1"}, id="mine")
    (r,) = received(c)
    assert r["values"]["granted"] is True and coord.core.states()[0].owner == "alice"
    anyone = runner(gw).connect()  # no token: any of the gateway's humans, but which?
    send(ls, gw, anyone, op="call_service", service="/sarw/release", args={"hologram_id": "h1"}, id="which")
    (r,) = received(anyone)
    assert r["result"] is False and "alice, bob" in r["values"]["reason"]
