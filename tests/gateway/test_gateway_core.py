"""Pure pieces of the gateway: message conversions (golden values both ways,
seeded round trips), topic mapping, and the holds state machine."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarw_edge import geometry as g
from sarw_edge.errors import ConfigError
from sarw_edge.gateway import holds as hd
from sarw_edge.gateway import rosmsg
from sarw_edge.gateway.mapping import HeadsetParams, Mapping, Role, RouteParams
from sarw_edge.gateway.ops import OpError, canonical_type, parse_op
from sarw_edge.gateway.rosmsg import Axes, ConversionError, StampedPose, TimeStyle
from sarw_edge.manipulation.client import ClaimStatus
from sarw_edge.protocol.frames import (
    Frame,
    Header,
    OwnershipClaim,
    OwnershipGrant,
    OwnershipRefusal,
    OwnershipRelease,
    Pose,
    Reply,
)

# --------------------------------------------------------------------------- conversions


def test_golden_pose_stamped_unity_to_ros() -> None:
    # Unity (x, y, z) = (1, 2, 3) is ROS (z, -x, y) = (3, -1, 2); quaternion (-z, x, -y, w)
    msg = {
        "header": {"frame_id": "Unity", "stamp": {"sec": 10, "nanosec": 500_000_000}},
        "pose": {"position": {"x": 1, "y": 2, "z": 3}, "orientation": {"x": 0.1, "y": 0.2, "z": 0.3, "w": 0.9}},
    }
    sp = rosmsg.stamped_pose_from_msg("geometry_msgs/msg/PoseStamped", msg, Axes.UNITY)
    assert sp.pose.position == pytest.approx((3.0, -1.0, 2.0))
    n = np.linalg.norm([0.1, 0.2, 0.3, 0.9])
    assert sp.pose.orientation == pytest.approx(tuple(np.array([-0.3, 0.1, -0.2, 0.9]) / n))
    assert sp.stamp == pytest.approx(10.5) and sp.frame_id == "Unity"
    back = rosmsg.msg_from_stamped_pose("geometry_msgs/PoseStamped", sp, Axes.UNITY, TimeStyle.ROS2)
    assert back["pose"]["position"] == pytest.approx({"x": 1.0, "y": 2.0, "z": 3.0})
    assert back["header"]["stamp"] == {"sec": 10, "nanosec": 500_000_000}


def test_times_and_defaults() -> None:
    assert rosmsg.parse_time({"secs": 3, "nsecs": 250_000_000}) == pytest.approx(3.25)
    assert rosmsg.parse_time({"sec": 3, "nanosec": 1}) == pytest.approx(3.000000001)
    assert rosmsg.parse_time(None) == 0.0 and rosmsg.parse_time(2.5) == 2.5
    assert rosmsg.time_msg(3.25, TimeStyle.ROS1) == {"secs": 3, "nsecs": 250_000_000}
    # a Pose of defaults (an all-zero quaternion) is no pose
    with pytest.raises(ConversionError, match="all zeros"):
        rosmsg.stamped_pose_from_msg("geometry_msgs/Pose", {}, Axes.ROS)
    assert rosmsg.stamped_pose_from_msg("geometry_msgs/Pose", {"orientation": {"w": 1.0}}, Axes.ROS).pose == Pose()
    with pytest.raises(ConversionError, match="unit quaternion"):
        rosmsg.stamped_pose_from_msg("geometry_msgs/Pose", {"orientation": {"x": 1.2, "w": 1.2}}, Axes.ROS)
    with pytest.raises(ConversionError, match=r"\[-1.5, 1.5\]"):
        rosmsg.stamped_pose_from_msg("geometry_msgs/Pose", {"orientation": {"x": 5.0, "w": 5.0}}, Axes.ROS)
    with pytest.raises(ConversionError, match=r"position.*'x'"):
        rosmsg.stamped_pose_from_msg("geometry_msgs/Pose", {"position": {"x": "a"}}, Axes.ROS)


@settings(max_examples=40)
@given(
    p=st.tuples(*[st.floats(-50, 50, allow_nan=False)] * 3),
    yaw=st.floats(-3.1, 3.1),
    pitch=st.floats(-1.5, 1.5),
    axes=st.sampled_from(list(Axes)),
    typ=st.sampled_from(list(rosmsg.POSE_TYPES)),
)
def test_pose_round_trip(p: tuple[float, float, float], yaw: float, pitch: float, axes: Axes, typ: str) -> None:
    q = g.quat_from_rpy(0.0, pitch, yaw)
    sp = StampedPose(Pose(p, tuple(q.tolist())), "holo/a", 12.5, "h1")
    back = rosmsg.stamped_pose_from_msg(typ, rosmsg.msg_from_stamped_pose(typ, sp, axes, TimeStyle.ROS1), axes)
    np.testing.assert_allclose(back.pose.position, p, atol=1e-9)
    assert g.quat_angle(back.pose.orientation, q) < 1e-6


def test_mesh_unity_swaps_winding_and_checks_indices() -> None:
    rng = np.random.default_rng(0)
    v = rng.normal(size=(5, 3))
    f = np.array([[0, 1, 2], [2, 3, 4]])
    msg = rosmsg.msg_from_mesh(v, f, Axes.UNITY)
    v2, f2 = rosmsg.mesh_from_msg(msg, Axes.UNITY)
    np.testing.assert_allclose(v2, v, atol=1e-6)
    assert f2.tolist() == f.tolist() and v2.dtype == np.float32
    assert rosmsg.msg_from_mesh(v, f, Axes.UNITY)["triangles"][0]["vertex_indices"] == [0, 2, 1]
    bad = {"vertices": [{"x": 0, "y": 0, "z": 0}], "triangles": [{"vertex_indices": [0, 1, 2]}]}
    with pytest.raises(ConversionError, match="triangles"):
        rosmsg.mesh_from_msg(bad, Axes.ROS)


def test_compressed_image_and_bytes() -> None:
    img = rosmsg.compressed_image_from_msg({"format": "rgb8; png compressed", "data": [1, 2, 255]})
    assert img.format == "png" and img.data == bytes([1, 2, 255])
    with pytest.raises(ConversionError, match="base64"):
        rosmsg.compressed_image_from_msg({"format": "jpeg", "data": "***"})


def test_ops_parse_and_type_names() -> None:
    assert canonical_type("geometry_msgs/msg/PoseStamped") == "geometry_msgs/PoseStamped"
    assert canonical_type("std_srvs/srv/Trigger") == "std_srvs/Trigger"
    op = parse_op({"op": "subscribe", "topic": "/t", "throttle_rate": 10.0, "id": None})
    assert op.throttle_rate == 10 and op.id is None  # type: ignore[union-attr]
    for bad, field in (
        ({"op": "subscribe"}, "topic"),
        ({"op": "subscribe", "topic": "/t", "queue_length": -1}, "queue_length"),
        ({"op": "publish", "topic": "/t", "msg": [1]}, "msg"),
        ({"op": "call_service", "service": "/s", "args": 3}, "args"),
        ({"op": "fragment", "id": "f", "data": "x", "num": "0", "total": 1}, "num"),
        ({"op": "set_level", "level": "loud"}, "level"),
        ({"op": 7}, "op"),
    ):
        with pytest.raises(OpError) as info:
            parse_op(bad)
        assert info.value.field == field


# --------------------------------------------------------------------------- mapping


def test_mapping_resolves_templates_and_rules() -> None:
    m = Mapping.build([HeadsetParams("alice"), HeadsetParams("bob", Axes.UNITY)], None)
    b = m.resolve("/bob/hologram/h-7")
    assert b is not None and b.hologram_id == "h-7" and b.route.axes is Axes.UNITY and b.route.human_id == "bob"
    assert m.resolve("/alice/head") is not None and m.resolve("/carol/head") is None
    assert m.rule("/alice/hologram/x").relay_local is False
    assert m.rule("/alice/head").relay_local is True and m.rule("/alice/head").human == "alice"
    assert m.rule("/chatter").external is True and m.rule("/chatter").human == ""
    custom = [RouteParams("/hl/{human_id}/cam_pose", Role.HEAD, "geometry_msgs/msg/TransformStamped", Axes.UNITY)]
    m2 = Mapping.build([HeadsetParams("alice")], custom)
    b2 = m2.resolve("/hl/alice/cam_pose")
    assert b2 is not None and b2.route.type == "geometry_msgs/TransformStamped" and b2.route.axes is Axes.UNITY
    for routes in (
        [RouteParams("/{human_id}/x/{hologram_id}", Role.HEAD)],
        [RouteParams("/{human_id}/all", Role.HOLOGRAMS, "geometry_msgs/PoseStamped")],
        [RouteParams("{human_id}/x", Role.HEAD)],
        [RouteParams("/{human}/x", Role.HEAD)],
    ):
        with pytest.raises(ConfigError):
            Mapping.build([HeadsetParams("alice")], routes)


# --------------------------------------------------------------------------- holds


P1, P2 = Pose((1.0, 0.0, 0.0)), Pose((2.0, 0.0, 0.0))
KEY = "sarw/ws/coord/claim/h1/alice"


def grant(hid: str, agent: str, token: str = "") -> list[tuple[str, Frame]]:
    return [(KEY, OwnershipGrant(Header(), hid, agent, 1, token))]


def refusal(hid: str, agent: str, owner: str, reason: str) -> list[tuple[str, Frame]]:
    return [(KEY, OwnershipRefusal(Header(), hid, agent, owner, reason))]


def claim_of(effects: list[hd.Effect]) -> hd.SendClaim:
    (e,) = effects
    assert isinstance(e, hd.SendClaim)
    return e


def release_of(e: hd.Effect, hid: str, agent: str, reason: str) -> None:
    assert isinstance(e, hd.SendRelease) and isinstance(e.out.frame, OwnershipRelease)
    assert (e.out.hologram_id, e.out.frame.agent_id, e.out.frame.reason) == (hid, agent, reason)


def test_holds_claim_through_the_claim_client_then_moves_then_idle_release() -> None:
    h = hd.Holds("ws", "dev/gw", release_after_s=1.0)
    e = claim_of(h.move(1, "alice", "h1", "tok1", P1, 0.0))
    assert isinstance(e.out.frame, OwnershipClaim)
    assert (e.out.key, e.out.frame.agent_id, e.out.frame.token) == ("sarw/ws/coord/claim/h1/alice", "alice", "tok1")
    assert h.claimants[(1, "alice")].status("h1") is ClaimStatus.PENDING
    assert h.move(1, "alice", "h1", "tok1", P2, 0.1) == []  # kept while the claim is pending
    # an answer about another hologram is not ours (the claim client checks the id)
    assert h.on_claim_reply(1, "alice", "h1", grant("h9", "alice"), 0.15) == []
    # "pending": the claim is sent again by the claim client's retry
    assert h.on_claim_reply(1, "alice", "h1", refusal("h1", "alice", "", "pending"), 0.15) == []
    assert [x.out.hologram_id for x in h.tick(0.3) if isinstance(x, hd.SendClaim)] == ["h1"]
    got = h.on_claim_reply(1, "alice", "h1", grant("h1", "alice", "tok1"), 0.35)
    assert got == [hd.Granted(1, "h1", "alice"), hd.SendMove("h1", "alice", P2)]
    assert h.move(1, "alice", "h1", "tok1", P1, 0.5) == [hd.SendMove("h1", "alice", P1)]
    assert h.tick(1.2) == []
    (rel,) = h.tick(1.6)
    release_of(rel, "h1", "alice", "idle")
    assert h.holds == {}


def test_holds_refusal_drops_the_move_and_waits_before_claiming_again() -> None:
    h = hd.Holds("ws", "dev/gw", retry_after_s=0.5)
    h.move(1, "alice", "h1", "tok1", P1, 0.0)
    got = h.on_claim_reply(1, "alice", "h1", refusal("h1", "alice", "robot1", "held"), 0.1)
    assert got == [hd.Refused(1, "h1", "alice", "robot1", "held")]
    assert h.move(1, "alice", "h1", "tok1", P2, 0.3) == []  # not relayed, not claimed again yet
    assert h.counters["moves_refused"] == 1
    claim_of(h.move(1, "alice", "h1", "tok1", P2, 0.7))


def test_holds_ownership_events_decide_and_end_holds() -> None:
    h = hd.Holds("ws", "dev/gw")
    h.move(1, "alice", "h1", "tok1", P1, 0.0)
    h.move(2, "bob", "h2", "tok2", P1, 0.0)
    # a claim window settles: alice wins h1, robot1 wins h2 (bob's claim refused)
    assert h.on_ownership("k", OwnershipGrant(Header(), "h1", "alice", 1, "tok1"), 0.05) == [
        hd.Granted(1, "h1", "alice"),
        hd.SendMove("h1", "alice", P1),
    ]
    assert h.on_ownership("k", OwnershipGrant(Header(), "h2", "robot1", 1, "tokr"), 0.05) == [
        hd.Refused(2, "h2", "bob", "robot1", "held")
    ]
    # alice's lease ends: the hold is gone, a move claims again
    assert h.on_ownership("k", OwnershipRelease(Header(), "h1", "alice", None, "lease_ended"), 0.1) == []
    assert h.holds == {}
    claim_of(h.move(1, "alice", "h1", "tok1", P1, 0.2))


def test_holds_release_disconnect_sticky_and_claim_timeout() -> None:
    h = hd.Holds("ws", "dev/gw", release_after_s=0.5, claim_timeout_s=1.0)
    h.claim(1, "alice", "h1", "tok1", 0.0)
    h.on_claim_reply(1, "alice", "h1", grant("h1", "alice"), 0.0)
    assert h.tick(10.0) == []  # a service claim is not released when idle
    h.move(1, "alice", "h2", "tok1", P1, 10.0)
    retries = h.tick(10.5)  # no answer: the claim client sends it again
    assert [x.out.hologram_id for x in retries if isinstance(x, hd.SendClaim)] == ["h2"]
    assert h.tick(11.5) == [hd.Refused(1, "h2", "alice", "", "claim timed out")]
    h.move(2, "bob", "h3", "tok2", P1, 12.0)
    (rel,) = h.release(1, None, 12.0)
    release_of(rel, "h1", "alice", "released")
    (rel,) = h.disconnect(2, 12.0)
    release_of(rel, "h3", "bob", "disconnected")
    assert (2, "bob") not in h.claimants
    assert h.on_claim_reply(2, "bob", "h3", grant("h3", "bob"), 12.1) == []  # too late: nothing held


def test_holds_release_for_a_call_answers_with_the_coordinators_reply() -> None:
    h = hd.Holds("ws", "dev/gw")
    (e,) = h.release_for(1, "alice", "h1", "tok1", 7, 0.0)
    assert isinstance(e, hd.SendRelease) and e.call == 7
    assert h.on_release_reply(e, [(KEY, Reply(Header(), True))], 0.1) == [hd.Released(7, "h1", True, "")]
    assert h.on_release_reply(e, [(KEY, Reply(Header(), False, "not_holder"))], 0.1) == [
        hd.Released(7, "h1", False, "not_holder")
    ]
    assert h.on_release_reply(e, [], 0.1) == [hd.Released(7, "h1", False, "no coordinator answered")]


def test_mesh_routes_may_name_surfaces() -> None:
    m = Mapping.build([HeadsetParams("alice")], [RouteParams("/{human_id}/surfaces/{mesh_id}", Role.MESH)])
    b = m.resolve("/alice/surfaces/s17")
    assert b is not None and b.item_id == "s17" and b.route.role is Role.MESH
    with pytest.raises(ConfigError, match="placeholder"):
        Mapping.build([HeadsetParams("alice")], [RouteParams("/{human_id}/x/{mesh_id}", Role.HEAD)])
