"""Numbers checked at the door: physical bounds the schema states (positions
within a kilometre, focal lengths positive, image sizes that fit), big
integers, and a mesh's faces that must index its vertices."""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np
import pytest

from sarw_edge.errors import ValidationError
from sarw_edge.protocol import decode, encode, from_json, from_plain, to_json
from sarw_edge.protocol.examples import examples
from sarw_edge.protocol.frames import CameraInfo, Header, HeadPose, Pose, SpatialMesh
from sarw_edge.protocol.schema import build

EX = examples()


def plain(name: str) -> dict[str, Any]:
    out: dict[str, Any] = msgpack.unpackb(encode(EX[name]), raw=False)
    return out


def refused(obj: Any) -> ValidationError:
    """The error decoding ``obj`` (plain values, as from msgpack or JSON: a JSON
    number may be an integer of any size, which msgpack cannot carry)."""
    with pytest.raises(ValidationError) as info:
        from_plain(obj)
    return info.value


@pytest.mark.parametrize(
    ("value", "kind"),
    [(1e300, "range"), (1000.5, "range"), (-1e4, "range"), (10**400, "nonfinite"), (float("nan"), "nonfinite")],
)
def test_a_pose_far_outside_the_workspace_is_refused(value: Any, kind: str) -> None:
    p = plain("head_pose")
    p["pose"]["position"][0] = value
    err = refused(p)
    assert err.field == "pose.position[0]" and err.cause.split(":")[0] == kind, (err.field, err.cause)


def test_a_pose_at_the_bound_is_taken() -> None:
    p = plain("head_pose")
    p["pose"]["position"] = [1000.0, -1000.0, 0.0]
    got = decode(msgpack.packb(p, use_bin_type=True), HeadPose)
    assert got.pose.position == (1000.0, -1000.0, 0.0)


@pytest.mark.parametrize(("field", "value"), [("fx", 0.0), ("fy", -500.0), ("width", 0), ("height", 1 << 20)])
def test_camera_info_with_impossible_intrinsics_is_refused(field: str, value: Any) -> None:
    p = plain("camera_info")
    p[field] = value
    err = refused(p)
    assert err.field == field and err.cause == f"range:{field}", err
    assert "expected a number in" in str(err)


def test_a_confidence_above_one_and_a_path_off_the_map_are_refused() -> None:
    p = plain("head_pose")
    p["confidence"] = 1.5
    assert refused(p).cause == "range:confidence"
    cmd = plain("robot_command")
    cmd["path"] = [[0.0, 0.0, 0.0], [5e3, 0.0, 0.0]]
    assert refused(cmd).field == "path[1][0]"


def _mesh(vertices: np.ndarray[Any, Any], faces: np.ndarray[Any, Any]) -> bytes:
    return encode(SpatialMesh(Header(frame_id="map"), "h1", vertices, faces))


@pytest.mark.parametrize(
    ("n_vertices", "faces", "dtype"),
    [(4, [[0, 1, 10**9]], "<u4"), (4, [[0, -1, 2]], "<i4"), (0, [[0, 1, 2]], "<u4"), (3, [[0, 1, 3]], "<u4")],
)
def test_mesh_faces_must_index_its_vertices(n_vertices: int, faces: list[list[int]], dtype: str) -> None:
    v = np.zeros((n_vertices, 3), dtype="<f4")
    with pytest.raises(ValidationError) as info:
        decode(_mesh(v, np.array(faces, dtype=dtype)))
    assert info.value.field == "faces" and info.value.cause == "range:faces"
    assert "indices of 'vertices' in [0, " in str(info.value)


def test_an_empty_mesh_and_a_valid_one_decode() -> None:
    v = np.zeros((3, 3), dtype="<f4")
    assert len(decode(_mesh(v[:0], np.zeros((0, 3), dtype="<u4")), SpatialMesh).faces) == 0
    got = decode(_mesh(v, np.array([[0, 1, 2]], dtype="<i4")), SpatialMesh)
    assert got.faces.tolist() == [[0, 1, 2]]


def test_json_decoding_applies_the_same_bounds() -> None:
    good = CameraInfo(Header(), "r1", 640, 480, 500.0, 500.0, 320.0, 240.0)
    assert from_json(to_json(good), CameraInfo).fx == 500.0
    with pytest.raises(ValidationError) as info:
        from_json(to_json(good).replace('"fx":500.0', '"fx":0.0'))
    assert info.value.cause == "range:fx"


def test_the_schema_states_the_bounds() -> None:
    sch = build()
    pose = {f["name"]: f["type"] for f in sch["structs"]["Pose"]["fields"]}
    assert pose["position"] == {"range": {"of": {"vec3": True}, "min": -1000.0, "max": 1000.0, "min_exclusive": False}}
    cam = {f["name"]: f["type"] for f in sch["frames"]["camera_info"]["fields"]}
    assert cam["fx"]["range"]["min_exclusive"] is True and cam["fx"]["range"]["min"] == 0.0
    mesh = {f["name"]: f["type"] for f in sch["frames"]["spatial_mesh"]["fields"]}
    assert mesh["faces"]["array"]["indexes"] == "vertices"
    assert Pose().position == (0.0, 0.0, 0.0)
