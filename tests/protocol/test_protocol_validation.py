"""Strict validation on decode: every rule of protocols/SPEC.md, and error messages
that name the field, the expected and the actual."""

from __future__ import annotations

import json
import math
from typing import Any

import msgpack
import numpy as np
import pytest

from sarw_edge.errors import DecodeError, KeyExprError, ProtocolError, ValidationError, VersionError
from sarw_edge.protocol import (
    Limits,
    check_key,
    decode,
    decode_sample,
    encode,
    encoding_for,
    from_json,
    from_plain,
    keys,
    schema_hint,
    to_json,
    to_plain,
)
from sarw_edge.protocol.examples import examples
from sarw_edge.protocol.frames import HeadPose, HologramStates, Image, PointCloud, SpatialMesh, VptRegions

EX = examples()


def plain(name: str) -> dict[str, Any]:
    """A fresh, mutable plain map of the example (msgpack form)."""
    out: dict[str, Any] = msgpack.unpackb(encode(EX[name]), raw=False)
    return out


def packed(obj: Any) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)  # type: ignore[no-any-return]


def rejects(obj: Any, field: str, cause_kind: str, limits: Limits = Limits()) -> ValidationError:
    with pytest.raises(ValidationError) as info:
        decode(packed(obj), limits=limits)
    err = info.value
    assert err.field == field, str(err)
    assert err.cause.split(":")[0] == cause_kind, err.cause
    assert f"field {field!r}: expected " in str(err) and ", got " in str(err)
    return err


# --------------------------------------------------------------------------- types


@pytest.mark.parametrize(
    ("path", "value", "field", "kind", "shown"),
    [
        (("human_id",), 5, "human_id", "invalid", "int 5"),
        (("confidence",), "high", "confidence", "invalid", "str 'high'"),
        (("confidence",), True, "confidence", "invalid", "bool True"),
        (("confidence",), float("nan"), "confidence", "nonfinite", "nan"),
        (("confidence",), float("inf"), "confidence", "nonfinite", "inf"),
        (("pose", "position"), [1.0, 2.0], "pose.position", "invalid", "of length 2"),
        (("pose", "position"), [1.0, float("-inf"), 2.0], "pose.position[1]", "nonfinite", "-inf"),
        (("pose", "position"), [1.0, "x", 2.0], "pose.position[1]", "invalid", "str 'x'"),
        (("pose",), [1, 2], "pose", "invalid", "an array of length 2"),
        (("header", "seq"), 1.5, "header.seq", "invalid", "float 1.5"),
        (("header", "stamp"), float("nan"), "header.stamp", "nonfinite", "nan"),
        (("header", "frame_id"), b"map", "header.frame_id", "invalid", "bytes"),
    ],
)
def test_type_errors_name_field_expected_actual(
    path: tuple[str, ...], value: Any, field: str, kind: str, shown: str
) -> None:
    obj = plain("head_pose")
    node = obj
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    err = rejects(obj, field, kind)
    assert shown in str(err)


def test_missing_required_field() -> None:
    obj = plain("head_pose")
    del obj["human_id"]
    err = rejects(obj, "human_id", "missing")
    assert "required" in str(err)
    del obj["pose"]
    obj["human_id"] = "alice"
    rejects(obj, "pose", "missing")


def test_optional_fields_take_their_defaults() -> None:
    obj = plain("head_pose")
    del obj["confidence"]
    del obj["header"]["stamp"]
    frame = decode(packed(obj))
    assert frame.confidence == 1.0 and frame.header.stamp == 0.0  # type: ignore[attr-defined]


def test_nested_paths_and_causes_elide_indices() -> None:
    obj = plain("hologram_states")
    obj["states"].append(dict(obj["states"][0]))
    obj["states"][1]["pose"] = {"position": [0, 0, 0], "orientation": [0.0, 0.0, 0.0, 3.0]}
    err = rejects(obj, "states[1].pose.orientation", "quat")
    assert err.cause == "quat:states[].pose.orientation"
    assert "norm 3" in str(err)


def test_enum_values_checked() -> None:
    obj = plain("ownership_claim")
    obj["agent_kind"] = "alien"
    err = rejects(obj, "agent_kind", "invalid")
    assert "'human'" in str(err) and "alien" in str(err)


def test_integers_must_fit_msgpack() -> None:
    text = to_json(EX["head_pose"]).replace('"seq":42', f'"seq":{2**64}')
    with pytest.raises(ValidationError) as info:
        from_json(text)
    assert info.value.field == "header.seq" and info.value.cause == "range:header.seq"
    text = to_json(EX["head_pose"]).replace('"confidence":0.875', f'"confidence":{10**400}')
    with pytest.raises(ValidationError, match="finite"):
        from_json(text)


def test_integers_are_accepted_as_floats() -> None:
    text = to_json(EX["head_pose"]).replace('"confidence":0.875', '"confidence":1')
    frame = from_json(text)
    assert frame.confidence == 1.0 and type(frame.confidence) is float  # type: ignore[attr-defined]


def test_map_keys_must_be_strings() -> None:
    obj = plain("node_health")
    obj["rejected"] = {b"x": 1}
    rejects(obj, "rejected.<key>", "invalid")
    with pytest.raises(DecodeError):  # non-str keys anywhere: not a sarw map
        decode(packed({1: 2, "header": obj["header"]}))


# --------------------------------------------------------------------------- quaternions


def test_quaternion_renormalised_within_tolerance() -> None:
    obj = plain("head_pose")
    obj["pose"]["orientation"] = [0.0, 0.0, 0.6 * 1.004, 0.8 * 1.004]
    q = decode(packed(obj)).pose.orientation  # type: ignore[attr-defined]
    assert math.isclose(sum(x * x for x in q), 1.0, rel_tol=1e-12)
    assert q == pytest.approx((0.0, 0.0, 0.6, 0.8))


def test_unit_quaternion_kept_bit_for_bit() -> None:
    q = (0.1, -0.2, 0.3, math.sqrt(1 - 0.01 - 0.04 - 0.09))
    obj = plain("head_pose")
    obj["pose"]["orientation"] = list(q)
    assert decode(packed(obj)).pose.orientation == q  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    "q", [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.2], [1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1e308]]
)
def test_quaternion_far_from_unit_rejected(q: list[float]) -> None:
    obj = plain("head_pose")
    obj["pose"]["orientation"] = q
    err = rejects(obj, "pose.orientation", "quat")
    assert "unit quaternion" in str(err)


# --------------------------------------------------------------------------- arrays


def test_array_byte_length_against_dtype_and_shape() -> None:
    obj = plain("point_cloud")
    obj["points"]["data"] = obj["points"]["data"][:-1]
    err = rejects(obj, "points.data", "length")
    assert "36 bytes for <f4 [3, 3]" in str(err) and "35 bytes" in str(err)


@pytest.mark.parametrize(
    ("member", "value", "field", "kind"),
    [
        ("dtype", "<f8", "points.dtype", "dtype"),
        ("dtype", ">f4", "points.dtype", "dtype"),
        ("dtype", ["<f4"], "points.dtype", "dtype"),
        ("shape", [3], "points.shape", "shape"),
        ("shape", [3, 4], "points.shape", "shape"),
        ("shape", [-3, 3], "points.shape", "shape"),
        ("shape", [2**62, 3], "points", "limit"),
        ("shape", [2**64 - 1, 3], "points", "limit"),
        ("shape", "3x3", "points.shape", "shape"),
        ("data", "AAAA", "points.data", "invalid"),
    ],
)
def test_array_members_checked(member: str, value: Any, field: str, kind: str) -> None:
    obj = plain("point_cloud")
    obj["points"][member] = value
    rejects(obj, field, kind)


def test_array_floats_must_be_finite() -> None:
    obj = plain("point_cloud")
    obj["points"]["data"] = np.array([[0, 0, 0], [1, np.nan, 1], [0, 0, 0]], dtype="<f4").tobytes()
    rejects(obj, "points", "nonfinite")


def test_array_decode_is_zero_copy_and_read_only() -> None:
    frame = decode(encode(EX["point_cloud"]))
    assert isinstance(frame, PointCloud)
    assert frame.points.base is not None and not frame.points.flags.writeable
    assert frame.points.dtype == np.dtype("<f4") and frame.points.shape == (3, 3)


def test_arrays_encode_any_layout_and_byte_order() -> None:
    pts = np.arange(12, dtype=">f8").reshape(3, 4)[:, :3]  # big-endian float64, not contiguous
    frame = PointCloud(header=EX["point_cloud"].header, robot_id="bot1", points=pts)
    back = decode(encode(frame))
    assert back.points.dtype.str == "<f4" and np.array_equal(back.points, pts)  # type: ignore[attr-defined]


# --------------------------------------------------------------------------- limits


def test_limits_bound_points_vertices_faces_pixels() -> None:
    rejects(plain("point_cloud"), "points", "limit", Limits(max_points=2))
    rejects(plain("spatial_mesh"), "vertices", "limit", Limits(max_vertices=3))
    rejects(plain("spatial_mesh"), "faces", "limit", Limits(max_faces=1))
    rejects(plain("image"), "pixels", "limit", Limits(max_pixels=5))
    rejects(plain("vpt_regions"), "grid", "limit", Limits(max_pixels=5))
    decode(encode(EX["image"]), limits=Limits(max_pixels=6))  # 2 x 3: on the bound is fine


def test_limits_bound_bytes_items_strings() -> None:
    data = encode(EX["point_cloud"])
    with pytest.raises(DecodeError, match="expected at most"):
        decode(data, limits=Limits(max_bytes=len(data) - 1))
    rejects(plain("point_cloud"), "points", "limit", Limits(max_array_bytes=35))
    rejects(plain("body_keypoints"), "detections[0].keypoints", "limit", Limits(max_items=2))
    obj = plain("head_pose")
    obj["header"]["source"] = "dev"
    rejects(obj, "human_id", "limit", Limits(max_str=4))
    rejects(plain("model_blob"), "data", "limit", Limits(max_array_bytes=3))


# --------------------------------------------------------------------------- versions, unknown fields


def test_unknown_fields_are_ignored() -> None:
    obj = plain("head_pose")
    obj["future_field"] = {"anything": [1, 2, 3]}
    obj["header"]["future_header_field"] = "x"
    obj["pose"]["future_pose_field"] = 1.0
    assert decode(packed(obj)) == EX["head_pose"]


def test_newer_minor_version_decodes() -> None:
    obj = plain("head_pose")
    obj["header"]["version"] = [1, 99]
    assert decode(packed(obj)) == EX["head_pose"]


@pytest.mark.parametrize("major", [0, 2, 99])
def test_unknown_major_version_refused(major: int) -> None:
    obj = plain("head_pose")
    obj["header"]["version"] = [major, 0]
    with pytest.raises(VersionError) as info:
        decode(packed(obj))
    assert info.value.field == "header.version" and info.value.cause == "unknown_version"
    assert "expected major version 1" in str(info.value) and f"got {major}.0" in str(info.value)


def test_unknown_schema_refused() -> None:
    obj = plain("head_pose")
    obj["header"]["schema"] = "head_pose_v7"
    with pytest.raises(VersionError, match="head_pose_v7") as info:
        decode(packed(obj))
    assert info.value.cause == "unknown_schema"


@pytest.mark.parametrize("version", [None, [1], [1, 0, 0], ["1", "0"], [1.0, 0]])
def test_malformed_version(version: Any) -> None:
    obj = plain("head_pose")
    obj["header"]["version"] = version
    rejects(obj, "header.version", "invalid")


def test_expected_type_is_enforced() -> None:
    with pytest.raises(ValidationError) as info:
        decode(encode(EX["head_pose"]), expected=PointCloud)
    assert info.value.cause == "wrong_schema"
    assert isinstance(decode(encode(EX["head_pose"]), expected=HeadPose), HeadPose)


# --------------------------------------------------------------------------- not a frame at all


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"\xc1",
        b"\x93\x01\x02\x03",
        b"\xa3abc",
        b"\x81\xa6header\x01",
        b"\xd4\x05\x00",
        packed({"header": {}}) + b"\x00",
    ],
)
def test_not_a_frame(data: bytes) -> None:
    with pytest.raises(ProtocolError):
        decode(data)


def test_ext_types_and_deep_nesting_are_decode_errors() -> None:
    obj = plain("head_pose")
    obj["human_id"] = msgpack.ExtType(5, b"x")
    with pytest.raises(DecodeError, match="extension type 5"):
        decode(packed(obj))
    with pytest.raises(DecodeError):
        decode(b"\x91" * 5000 + b"\x00")
    with pytest.raises(DecodeError):
        from_json("[" * 100_000)


def test_json_errors() -> None:
    for text in ["", "{", "[]", "null", '{"header": 3}', to_json(EX["head_pose"]).replace("0.875", "NaN")]:
        with pytest.raises(ProtocolError):
            from_json(text)
    with pytest.raises(DecodeError):
        from_plain([1, 2])


def test_json_bytes_and_arrays_are_base64() -> None:
    obj = json.loads(to_json(EX["model_blob"]))
    assert set(obj["data"]) == {"b64"}
    obj["data"] = {"b64": "not base64!"}
    with pytest.raises(ValidationError) as info:
        from_json(json.dumps(obj))
    assert info.value.field == "data"
    obj = json.loads(to_json(EX["point_cloud"]))
    assert set(obj["points"]) == {"dtype", "shape", "b64"}
    obj["points"]["b64"] = obj["points"]["b64"][:-4]
    with pytest.raises(ValidationError, match=r"points\.data"):
        from_json(json.dumps(obj))


def test_canonical_json_is_sorted_and_compact() -> None:
    text = to_json(EX["vpt_regions"])
    assert " " not in text and text == json.dumps(json.loads(text), sort_keys=True, separators=(",", ":"))
    assert json.loads(text)["grid"] == {"dtype": "|u1", "shape": [2, 3, 2], "b64": json.loads(text)["grid"]["b64"]}


def test_to_plain_is_plain() -> None:
    p = to_plain(EX["point_cloud"])
    assert type(p["points"]["data"]) is bytes
    assert msgpack.packb(p, use_bin_type=True) == encode(EX["point_cloud"])


# --------------------------------------------------------------------------- keys and encodings


def test_key_id_must_match_frame_id() -> None:
    data = encode(EX["head_pose"])
    assert decode_sample("sarw/lab/human/alice/head", data) == EX["head_pose"]
    with pytest.raises(ValidationError) as info:
        decode_sample("sarw/lab/human/bob/head", data)
    assert info.value.field == "human_id" and "'bob'" in str(info.value) and "alice" in str(info.value)
    with pytest.raises(KeyExprError, match="head_pose"):
        decode_sample("sarw/lab/robot/alice/pose", data)
    with pytest.raises(KeyExprError):
        decode_sample("elsewhere/lab/human/alice/head", data)


@pytest.mark.parametrize(("schema", "stream"), [("hologram_spawn", "coord.spawn"), ("hologram_remove", "coord.remove")])
def test_a_spawn_or_removal_acts_as_the_agent_in_its_key(schema: str, stream: str) -> None:
    frame = EX[schema]
    data = encode(frame)
    own = keys.key("lab", stream, hologram_id="cube", agent_id="bot1")
    assert own.endswith("/cube/bot1") and decode_sample(own, data) == frame
    with pytest.raises(ValidationError) as info:
        decode_sample(keys.key("lab", stream, hologram_id="cube", agent_id="alice"), data)
    assert info.value.cause == "key_id" and info.value.field == "agent_id"
    with pytest.raises(KeyExprError, match="needs id 'agent_id'"):
        keys.key("lab", stream, hologram_id="cube")


def test_batched_states_checked_against_the_key() -> None:
    frame = EX["hologram_states"]
    assert isinstance(frame, HologramStates)
    check_key("sarw/lab/hologram/cube/state", frame)
    check_key("sarw/lab/holograms/state", frame)
    with pytest.raises(ValidationError) as info:
        check_key("sarw/lab/hologram/sphere/state", frame)
    assert info.value.field == "states[0].hologram_id"


def test_encoding_is_a_hint_only() -> None:
    frame = EX["image"]
    assert isinstance(frame, Image)
    assert encoding_for(frame) == "application/msgpack;sarw.image.v1"
    assert schema_hint(encoding_for(frame)) == "image"
    assert schema_hint(None) is None and schema_hint("text/plain") is None
    # decode_sample takes no Encoding at all: a sample without one decodes
    assert decode_sample("sarw/lab/robot/bot1/depth", encode(frame)) == frame


def test_every_example_decodes_on_its_key() -> None:
    from sarw_edge.protocol.examples import example_key

    for frame in EX.values():
        key = example_key(frame)
        if key is not None:
            assert decode_sample(key, encode(frame)) == frame


def test_mesh_faces_accept_both_index_dtypes() -> None:
    frame = EX["spatial_mesh"]
    assert isinstance(frame, SpatialMesh)
    obj = plain("spatial_mesh")
    obj["faces"]["dtype"] = "<i4"
    assert decode(packed(obj)).faces.dtype == np.dtype("<i4")  # type: ignore[attr-defined]
    assert isinstance(EX["vpt_regions"], VptRegions)


def test_header_values_converted_or_defaulted_on_every_path() -> None:
    """The fast frame decoder and the step-by-step one agree (ints as floats,
    absent header fields as defaults, errors named the same)."""
    obj = plain("head_pose")
    obj["header"]["stamp"] = 5  # an int: converted on the slow path
    del obj["header"]["source"]
    frame = decode(packed(obj))
    assert frame.header.stamp == 5.0 and type(frame.header.stamp) is float and frame.header.source == ""
    obj["header"]["seq"] = -1
    assert decode(packed(obj)).header.seq == -1
    obj["header"]["seq"] = 2**64
    with pytest.raises(ValidationError) as info:
        from_json(json.dumps({**obj, "header": {**obj["header"]}}))
    assert info.value.field == "header.seq"
