"""Message types from rosbags' type stores: filled and checked as the
reference's populate_instance, rendered per binding (pure; no sockets)."""

from __future__ import annotations

import pytest

from sarw_edge.gateway.rosmsg import TimeStyle
from sarw_edge.gateway.rostypes import FieldError, types

R1, R2 = TimeStyle.ROS1, TimeStyle.ROS2


def test_missing_fields_are_filled_in_the_bindings_form_and_both_spellings_are_one_type() -> None:
    t = types()
    for name in ("actionlib_msgs/GoalID", "actionlib_msgs/msg/GoalID"):
        fill = t.filler(name, R1)
        assert fill is not None and fill({"id": "g1"}) == {"stamp": {"secs": 0, "nsecs": 0}, "id": "g1"}
    head = t.filler("std_msgs/Header", R1)
    assert head is not None and head({"stamp": {"sec": 1, "nanosec": 2}}) == {
        "seq": 0,
        "stamp": {"secs": 1, "nsecs": 2},
        "frame_id": "",
    }
    head2 = t.filler("std_msgs/Header", R2)
    assert head2 is not None and head2({"stamp": {"secs": 1, "nsecs": 2}}) == {
        "stamp": {"sec": 1, "nanosec": 2},
        "frame_id": "",
    }
    # a type only ROS 2's store has serves ROS 1 clients too, headers in their form
    tf = t.filler("tf2_msgs/TFMessage", R1)
    assert tf is not None and tf({"transforms": [{}]})["transforms"][0]["header"]["seq"] == 0
    # rendering for a subscriber bound the other way drops what that binding lacks
    r2 = t.renderer("geometry_msgs/PoseStamped", R2)
    ps = t.filler("geometry_msgs/PoseStamped", R1)
    assert r2 is not None and ps is not None
    assert r2(ps({}))["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    # bytes as base64, fixed arrays to their length
    img = t.filler("sensor_msgs/CompressedImage", R1)
    assert img is not None and img({"data": [1, 2, 3]})["data"] == "AQID"
    tri = t.filler("shape_msgs/MeshTriangle", R1)
    assert tri is not None and tri({}) == {"vertex_indices": [0, 0, 0]}
    assert t.filler("my_msgs/Custom", R1) is None and not t.known("my_msgs/Custom")


@pytest.mark.parametrize(
    ("name", "msg", "field", "cause"),
    [
        ("std_msgs/String", {"data": 5}, "data", "gateway:field_type"),
        ("std_msgs/String", {"dat": "x"}, "dat", "gateway:unknown_field"),
        ("geometry_msgs/PoseStamped", {"pose": {"position": {"x": "far"}}}, "pose.position.x", "gateway:field_type"),
        ("geometry_msgs/PoseStamped", {"pose": {"position": {"x": 10**400}}}, "pose.position.x", "gateway:field_type"),
        ("std_msgs/Header", {"seq": -1}, "seq", "gateway:field_type"),
        ("std_msgs/Header", {"seq": 1.5}, "seq", "gateway:field_type"),
        ("std_msgs/Header", {"stamp": {"secs": 1, "what": 2}}, "stamp.what", "gateway:unknown_field"),
        ("std_msgs/Int8", {"data": 128}, "data", "gateway:field_type"),
        ("std_msgs/Bool", {"data": 1}, "data", "gateway:field_type"),
        ("shape_msgs/MeshTriangle", {"vertex_indices": [1, 2]}, "vertex_indices", "gateway:field_type"),
        ("std_msgs/Float32MultiArray", {"data": [1.0, "a"]}, "data[1]", "gateway:field_type"),
        ("sensor_msgs/CompressedImage", {"data": "not base64!"}, "data", "gateway:field_type"),
        ("tf2_msgs/TFMessage", {"transforms": [{"child": 1}]}, "transforms[0].child", "gateway:unknown_field"),
    ],
)
def test_a_wrong_field_is_refused_naming_it(name: str, msg: dict[str, object], field: str, cause: str) -> None:
    fill = types().filler(name, R1)
    assert fill is not None
    with pytest.raises(FieldError) as info:
        fill(msg)
    assert info.value.field == field and info.value.cause == cause
    assert f"'{field}'" in str(info.value) and len(str(info.value)) < 300


def test_the_workspaces_own_services_are_typed() -> None:
    t = types()
    req = t.request_filler("sarw_msgs/SpawnHologram", R1)
    resp = t.response_filler("sarw_msgs/srv/Claim", R1)
    assert req is not None and resp is not None
    assert req({"id": "x"})["pose"]["orientation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0}
    assert resp({"reason": "held"}) == {"granted": False, "owner": "", "reason": "held"}
