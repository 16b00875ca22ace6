"""ROS messages (rosbridge JSON objects) <-> sarw values, with axes.

Built in: ``geometry_msgs/PoseStamped``, ``Pose``, ``TransformStamped``,
``tf2_msgs/TFMessage``, ``std_msgs/String``, ``sensor_msgs/CompressedImage``,
``shape_msgs/Mesh``; type names in ROS 1 (``pkg/Type``) or ROS 2
(``pkg/msg/Type``) form. Time comes as ``{secs, nsecs}`` or ``{sec,
nanosec}`` (or a number of seconds) and goes out in the headset's style.

``Axes.UNITY`` values (an app that sends raw Unity values, left-handed, y up)
are converted here with :mod:`sarw_edge.geometry.unity`, once, on the way in
and on the way out; ``Axes.ROS`` (ROS#'s standard components, which convert
themselves) pass as they are. A Unity-axes mesh also swaps its winding.
"""

from __future__ import annotations

import base64
import itertools
import math
from dataclasses import dataclass
from enum import StrEnum
from operator import itemgetter
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import GatewayError
from sarw_edge.gateway.ops import canonical_type, shown
from sarw_edge.geometry import (
    mesh_ros_from_unity,
    mesh_unity_from_ros,
    pose_ros_from_unity,
    pose_unity_from_ros,
)
from sarw_edge.protocol.frames import HologramState, Pose


class ConversionError(GatewayError):
    """A ROS message that does not have the fields its type needs."""

    cause = "gateway:conversion"


class Axes(StrEnum):
    ROS = "ros"
    UNITY = "unity"


class TimeStyle(StrEnum):
    ROS1 = "ros1"  # {secs, nsecs}
    ROS2 = "ros2"  # {sec, nanosec}


POSE_STAMPED = "geometry_msgs/PoseStamped"
POSE = "geometry_msgs/Pose"
TRANSFORM_STAMPED = "geometry_msgs/TransformStamped"
TF_MESSAGE = "tf2_msgs/TFMessage"
STRING = "std_msgs/String"
COMPRESSED_IMAGE = "sensor_msgs/CompressedImage"
MESH = "shape_msgs/Mesh"
POSE_TYPES = (POSE_STAMPED, POSE, TRANSFORM_STAMPED)


@dataclass(frozen=True)
class StampedPose:
    """A pose-like message in ROS axes: ``T_<frame_id>_<child>``."""

    pose: Pose
    frame_id: str = ""
    stamp: float = 0.0
    child: str = ""


# --------------------------------------------------------------------------- scalars

#: positions and translations (m) a headset may send: within a kilometre of its world's origin
MAX_POSITION_M = 1000.0
#: quaternion components (normalised after, if their norm is within 0.5..1.5)
MAX_QUAT = 1.5
#: seconds of a stamp (ROS 1 ``time.secs`` is a uint32, ROS 2 ``sec`` an int32)
TIME_MIN_S, TIME_MAX_S = -(2**31), 2**32 - 1
#: nanoseconds of a stamp (a uint32 in both)
NSEC_MAX = 2**32 - 1


def _num(d: Any, name: str, where: str, bound: float = MAX_POSITION_M) -> float:
    """``d[name]`` (0 when absent), a number within ``[-bound, bound]``:
    NaN and infinities fail the comparison, and so does an integer of
    hundreds of digits, before any conversion to float could overflow."""
    v = d.get(name, 0.0) if isinstance(d, dict) else None
    if (type(v) is float or type(v) is int) and -bound <= v <= bound:
        return float(v)
    raise ConversionError(
        f"field {where}.{name!r}: expected a number in [{-bound:g}, {bound:g}], got {shown(v)}",
        field=f"{where}.{name}",
    )


def _obj(d: Any, name: str, where: str) -> dict[str, Any]:
    v = d.get(name) if isinstance(d, dict) else None
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise ConversionError(f"field {where}.{name!r}: expected an object, got {shown(v)}", field=f"{where}.{name}")
    return v


def _stamp_part(d: dict[str, Any], name: str, where: str, lo: float, hi: float) -> float:
    v = d.get(name, 0)
    if (type(v) is int or type(v) is float) and lo <= v <= hi:
        return float(v)
    raise ConversionError(
        f"field {where}.{name!r}: expected a number in [{lo:g}, {hi:g}], got {shown(v)}", field=f"{where}.{name}"
    )


def parse_time(v: Any, where: str = "header.stamp") -> float:
    """``{secs, nsecs}``, ``{sec, nanosec}`` or seconds as a number, within
    the range of ROS's time types."""
    if v is None:
        return 0.0
    if (type(v) is int or type(v) is float) and TIME_MIN_S <= v <= TIME_MAX_S:
        return float(v)
    if isinstance(v, dict):
        if "sec" in v or "nanosec" in v:
            secs, nsecs = "sec", "nanosec"
        else:
            secs, nsecs = "secs", "nsecs"
        return _stamp_part(v, secs, where, TIME_MIN_S, TIME_MAX_S) + _stamp_part(v, nsecs, where, 0, NSEC_MAX) * 1e-9
    raise ConversionError(f"field {where!r}: expected {{secs, nsecs}} or {{sec, nanosec}}, got {shown(v)}", field=where)


def time_msg(t: float, style: TimeStyle) -> dict[str, int]:
    secs = math.floor(t)
    nsecs = min(999_999_999, round((t - secs) * 1e9))
    if style is TimeStyle.ROS2:
        return {"sec": secs, "nanosec": nsecs}
    return {"secs": secs, "nsecs": nsecs}


def header_msg(frame_id: str, stamp: float, style: TimeStyle, seq: int = 0) -> dict[str, Any]:
    h: dict[str, Any] = {"stamp": time_msg(stamp, style), "frame_id": frame_id}
    if style is TimeStyle.ROS1:
        h["seq"] = seq
    return h


def _header(d: dict[str, Any]) -> tuple[str, float]:
    h = _obj(d, "header", "msg")
    fid = h.get("frame_id", "")
    if not isinstance(fid, str):
        raise ConversionError(f"field 'header.frame_id': expected a string, got {shown(fid)}", field="header.frame_id")
    return fid, parse_time(h.get("stamp"))


# --------------------------------------------------------------------------- poses


def _vec3(d: dict[str, Any], where: str) -> tuple[float, float, float]:
    return (_num(d, "x", where), _num(d, "y", where), _num(d, "z", where))


def pose_from_msg(msg: Any, axes: Axes, where: str = "msg") -> Pose:
    """A ``geometry_msgs/Pose`` as a pose in ROS axes."""
    return _pose_obj(msg if isinstance(msg, dict) else {}, where, axes)


def _quat(d: dict[str, Any], where: str) -> tuple[float, float, float, float]:
    x, y, z, w = (
        _num(d, "x", where, MAX_QUAT),
        _num(d, "y", where, MAX_QUAT),
        _num(d, "z", where, MAX_QUAT),
        _num(d, "w", where, MAX_QUAT),
    )
    n = math.sqrt(x * x + y * y + z * z + w * w)  # plain floats: this runs per message
    if n == 0.0:  # a default-constructed message (all fields filled with zeros) is no pose
        raise ConversionError(
            f"field {where!r}: expected a unit quaternion, got all zeros (a message of defaults is not a pose)",
            field=where,
        )
    if not 0.5 < n < 1.5:
        raise ConversionError(f"field {where!r}: expected a unit quaternion, got norm {n:.3g}", field=where)
    return (x / n, y / n, z / n, w / n)


def pose_in(position: tuple[float, float, float], quat: tuple[float, float, float, float], axes: Axes) -> Pose:
    """A pose as the message holds it -> ROS axes."""
    if axes is Axes.UNITY:
        return Pose(*pose_ros_from_unity(position, quat))
    return Pose(position, quat)


def pose_out(pose: Pose, axes: Axes) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A pose in ROS axes -> as the message should hold it."""
    if axes is Axes.UNITY:
        return pose_unity_from_ros(pose.position, pose.orientation)
    return tuple(pose.position), tuple(pose.orientation)


def _pose_obj(d: dict[str, Any], where: str, axes: Axes, pos: str = "position", rot: str = "orientation") -> Pose:
    return pose_in(_vec3(_obj(d, pos, where), f"{where}.{pos}"), _quat(_obj(d, rot, where), f"{where}.{rot}"), axes)


def stamped_pose_from_msg(type_name: str, msg: dict[str, Any], axes: Axes) -> StampedPose:
    """A ``PoseStamped``, ``Pose`` or ``TransformStamped`` as a pose in ROS axes."""
    t = canonical_type(type_name)
    if t == POSE_STAMPED:
        fid, stamp = _header(msg)
        return StampedPose(_pose_obj(_obj(msg, "pose", "msg"), "pose", axes), fid, stamp)
    if t == POSE:
        return StampedPose(_pose_obj(msg, "msg", axes))
    if t == TRANSFORM_STAMPED:
        fid, stamp = _header(msg)
        child = msg.get("child_frame_id", "")
        if not isinstance(child, str):
            raise ConversionError(
                f"field 'child_frame_id': expected a string, got {shown(child)}", field="child_frame_id"
            )
        tf = _obj(msg, "transform", "msg")
        return StampedPose(_pose_obj(tf, "transform", axes, "translation", "rotation"), fid, stamp, child)
    raise ConversionError(f"type: expected one of {list(POSE_TYPES)}, got {type_name!r}", field="type")


def msg_from_stamped_pose(
    type_name: str, sp: StampedPose, axes: Axes, style: TimeStyle, seq: int = 0
) -> dict[str, Any]:
    """The message of ``type_name`` holding ``sp`` (ROS axes) in ``axes``."""
    p, q = pose_out(sp.pose, axes)
    position = {"x": p[0], "y": p[1], "z": p[2]}
    rotation = {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}
    t = canonical_type(type_name)
    if t == POSE:
        return {"position": position, "orientation": rotation}
    if t == POSE_STAMPED:
        return {
            "header": header_msg(sp.frame_id, sp.stamp, style, seq),
            "pose": {"position": position, "orientation": rotation},
        }
    if t == TRANSFORM_STAMPED:
        return {
            "header": header_msg(sp.frame_id, sp.stamp, style, seq),
            "child_frame_id": sp.child,
            "transform": {"translation": position, "rotation": rotation},
        }
    raise ConversionError(f"type: expected one of {list(POSE_TYPES)}, got {type_name!r}", field="type")


def tf_from_msg(msg: dict[str, Any], axes: Axes) -> list[StampedPose]:
    """A ``tf2_msgs/TFMessage``: one pose per transform (``child`` names it)."""
    tfs = msg.get("transforms", [])
    if not isinstance(tfs, list):
        raise ConversionError(f"field 'transforms': expected a list, got {type(tfs).__name__}", field="transforms")
    return [stamped_pose_from_msg(TRANSFORM_STAMPED, t if isinstance(t, dict) else {}, axes) for t in tfs]


def msg_from_tf(poses: list[StampedPose], axes: Axes, style: TimeStyle) -> dict[str, Any]:
    return {"transforms": [msg_from_stamped_pose(TRANSFORM_STAMPED, p, axes, style) for p in poses]}


# --------------------------------------------------------------------------- other types


def string_from_msg(msg: dict[str, Any]) -> str:
    v = msg.get("data", "")
    if not isinstance(v, str):
        raise ConversionError(f"field 'data': expected a string, got {shown(v)}", field="data")
    return v


def bytes_field(v: Any, where: str) -> bytes:
    """``uint8[]`` as rosbridge sends it: a base64 string (or a list of ints)."""
    if isinstance(v, str):
        try:
            return base64.b64decode(v, validate=True)
        except ValueError:
            raise ConversionError(f"field {where!r}: expected base64, got {v[:40]!r}", field=where) from None
    if isinstance(v, list):
        try:
            return bytes(v)
        except (TypeError, ValueError):
            raise ConversionError(f"field {where!r}: expected bytes 0..255", field=where) from None
    raise ConversionError(f"field {where!r}: expected a base64 string, got {type(v).__name__}", field=where)


@dataclass(frozen=True)
class CompressedImageMsg:
    format: str
    data: bytes
    frame_id: str = ""
    stamp: float = 0.0


def compressed_image_from_msg(msg: dict[str, Any]) -> CompressedImageMsg:
    fid, stamp = _header(msg)
    fmt = msg.get("format", "")
    if not isinstance(fmt, str):
        raise ConversionError(f"field 'format': expected a string, got {shown(fmt)}", field="format")
    fmt = "png" if "png" in fmt.lower() else "jpeg"
    return CompressedImageMsg(fmt, bytes_field(msg.get("data", ""), "data"), fid, stamp)


def mesh_from_msg(msg: dict[str, Any], axes: Axes) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """A ``shape_msgs/Mesh``: ``(n, 3)`` float32 vertices and ``(m, 3)`` uint32
    faces in ROS axes (a Unity mesh converted, its winding swapped)."""
    verts = msg.get("vertices", [])
    tris = msg.get("triangles", [])
    if not isinstance(verts, list) or not isinstance(tris, list):
        raise ConversionError("fields 'vertices', 'triangles': expected lists", field="vertices")
    try:
        v = np.fromiter(
            itertools.chain.from_iterable(map(itemgetter("x", "y", "z"), verts)), dtype=np.float64, count=3 * len(verts)
        ).reshape(-1, 3)
        f = np.fromiter(
            itertools.chain.from_iterable(map(itemgetter("vertex_indices"), tris)), dtype=np.int64, count=3 * len(tris)
        ).reshape(-1, 3)
    except (KeyError, TypeError, ValueError, OverflowError) as err:
        raise ConversionError(
            f"field 'vertices'/'triangles': expected {{x, y, z}} points and 3 vertex_indices, got {str(err)[:80]}",
            field="vertices",
        ) from None
    if not np.all(np.abs(v) <= MAX_POSITION_M):  # false for NaN too
        raise ConversionError(
            f"field 'vertices': expected coordinates in [{-MAX_POSITION_M:g}, {MAX_POSITION_M:g}]", field="vertices"
        )
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ConversionError(
            f"field 'triangles': expected indices in [0, {len(v)}), got {f.min()}..{f.max()}", field="triangles"
        )
    if axes is Axes.UNITY:
        v, f = mesh_ros_from_unity(v, f)
    return v.astype("<f4"), f.astype("<u4")


def msg_from_mesh(vertices: NDArray[Any], faces: NDArray[Any], axes: Axes) -> dict[str, Any]:
    """A ``shape_msgs/Mesh`` from ROS-axes arrays (for tests and echoes)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if axes is Axes.UNITY:
        v, f = mesh_unity_from_ros(v, f)
    return {
        "triangles": [{"vertex_indices": t} for t in f.tolist()],
        "vertices": [{"x": x, "y": y, "z": z} for x, y, z in v.tolist()],
    }


def hologram_list(states: list[HologramState]) -> dict[str, Any]:
    """The ``values`` of a ``list_holograms`` answer (poses in ``map``, ROS axes)."""
    return {
        "holograms": [
            {
                "hologram_id": s.hologram_id,
                "model_hash": s.model_hash,
                "owner": s.owner,
                "version": s.version,
                "pose": msg_from_stamped_pose(POSE, StampedPose(s.pose), Axes.ROS, TimeStyle.ROS1),
            }
            for s in states
        ]
    }
