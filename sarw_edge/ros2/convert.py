"""ROS 2 messages to sarw frames and back: pure functions, one per message.

Each ``*_in`` function checks a ROS message at the door and returns a sarw
frame (or the numbers it carries); a message it cannot take raises
:class:`~sarw_edge.errors.BridgeError` with the field, what was expected and
what came, and a ``cause`` the bridge counts (``image:size``, ``cloud:no_xyz``,
``pose:nan``, ``map:size``...). Each ``*_out`` function builds a ROS message
from a frame. Stamps and frame ids are the caller's: the bridge maps them
(:mod:`sarw_edge.ros2.stamps`, its ``frames`` parameters).

This module imports the ROS message packages (the ``ros2`` extra) but no
rclpy node machinery: it is tested on its own, with no DDS.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, Quaternion, Twist, Vector3
from geometry_msgs.msg import Pose as RosPose
from nav_msgs.msg import OccupancyGrid, Odometry
from numpy.typing import NDArray
from sensor_msgs.msg import CameraInfo as RosCameraInfo
from sensor_msgs.msg import CompressedImage as RosCompressedImage
from sensor_msgs.msg import Image as RosImage
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header as RosHeader

from sarw_edge.errors import BridgeError
from sarw_edge.geometry import matrix_from_pose, pose_from_matrix
from sarw_edge.protocol.frames import CameraInfo, CompressedImage, Header, Image, OccupancyMap, PointCloud, Pose
from sarw_edge.ros2 import cloud2
from sarw_edge.ros2.stamps import sec_nanosec, seconds

FloatArray = NDArray[np.float64]

#: encoding -> (numpy dtype, channels)
IMAGE_ENCODINGS: dict[str, tuple[str, int]] = {
    "rgb8": ("u1", 3),
    "bgr8": ("u1", 3),
    "mono8": ("u1", 1),
    "16UC1": ("u2", 1),
    "32FC1": ("f4", 1),
}
COLOR_ENCODINGS = ("rgb8", "bgr8", "mono8")
DEPTH_ENCODINGS = ("16UC1", "32FC1")
#: the largest image or map side the bridge takes (a 16k image is a mistake, not a camera)
MAX_SIDE = 16384
#: the most points a cloud frame carries (the wire protocol's bound)
MAX_POINTS = 4_000_000


def stamp_of(msg: object) -> float:
    """The header stamp of a stamped message, in float seconds."""
    s = msg.header.stamp  # type: ignore[attr-defined]
    return seconds(s.sec, s.nanosec)


def ros_header(frame_id: str, stamp: float) -> RosHeader:
    sec, ns = sec_nanosec(stamp)
    return RosHeader(stamp=Time(sec=sec, nanosec=ns), frame_id=frame_id)


# --------------------------------------------------------------------------- in: images


def _check_size(what: str, width: int, height: int) -> None:
    if not (0 < width <= MAX_SIDE and 0 < height <= MAX_SIDE):
        raise BridgeError(f"{what}", f"a size in 1..{MAX_SIDE}", f"{width} x {height}", cause=f"{what}:size")


def image_pixels(msg: RosImage, allowed: tuple[str, ...]) -> NDArray[np.generic]:
    """The pixels of a ``sensor_msgs/Image`` as (h, w) or (h, w, 3), refusing
    an encoding not in ``allowed`` (``image:encoding``) and a size that
    disagrees with its step and encoding (``image:size``)."""
    enc = msg.encoding
    if enc not in allowed:
        raise BridgeError("encoding", f"one of {', '.join(allowed)}", enc, cause="image:encoding")
    code, channels = IMAGE_ENCODINGS[enc]
    w, h, step = int(msg.width), int(msg.height), int(msg.step)
    _check_size("image", w, h)
    item = np.dtype(code).itemsize * channels
    data = np.frombuffer(msg.data, np.uint8)
    if step < w * item or len(data) != step * h:
        raise BridgeError(
            "data",
            f"height x step = {h} x {step} bytes with step >= {w * item} ({w} x {enc})",
            f"{len(data)} bytes",
            cause="image:size",
        )
    rows = data.reshape(h, step)[:, : w * item]
    order = ">" if msg.is_bigendian and np.dtype(code).itemsize > 1 else "<"
    px = np.ascontiguousarray(rows).view(order + code).reshape((h, w, channels) if channels > 1 else (h, w))
    return px.astype(px.dtype.newbyteorder("<"), copy=False) if order == ">" else px


def image_in(msg: RosImage, robot_id: str, header: Header, allowed: tuple[str, ...]) -> Image:
    """A colour (``rgb8``, ``bgr8``; ``mono8`` becomes grey ``rgb8``) or depth
    (``16UC1`` mm, ``32FC1`` m) image as a sarw Image."""
    px = image_pixels(msg, allowed)
    enc = msg.encoding
    if enc == "mono8":
        px, enc = np.repeat(px[:, :, None], 3, axis=2), "rgb8"
    return Image(header, robot_id, enc, px)


def compressed_in(msg: RosCompressedImage, source_id: str, header: Header) -> CompressedImage:
    """A JPEG or PNG colour image (``format`` as image_transport writes it:
    ``jpeg``, ``png``, ``rgb8; jpeg compressed bgr8``); compressed depth is refused."""
    fmt = msg.format.lower()
    if "compresseddepth" in fmt:
        raise BridgeError("format", "a jpeg or png colour image", msg.format, cause="compressed:format")
    kind = "jpeg" if ("jpeg" in fmt or "jpg" in fmt) else "png" if "png" in fmt else ""
    if not kind:
        raise BridgeError("format", "jpeg or png", msg.format, cause="compressed:format")
    data = bytes(msg.data)
    magic = data[:2] == b"\xff\xd8" if kind == "jpeg" else data[:8] == b"\x89PNG\r\n\x1a\n"
    if not magic:
        raise BridgeError("data", f"{kind} bytes", f"{len(data)} bytes starting {data[:4]!r}", cause="compressed:data")
    return CompressedImage(header, source_id, kind, data)


def camera_info_in(msg: RosCameraInfo, robot_id: str, header: Header) -> CameraInfo:
    """Intrinsics from ``k`` (row-major 3x3) and ``plumb_bob`` distortion (or
    none); another model is taken only when its extra terms are zero."""
    w, h = int(msg.width), int(msg.height)
    _check_size("camera_info", w, h)
    k = [float(v) for v in msg.k]
    fx, cx, fy, cy = k[0], k[2], k[4], k[5]
    if not all(math.isfinite(v) for v in k) or fx <= 0 or fy <= 0:
        raise BridgeError("k", "finite intrinsics with fx, fy > 0", k, cause="camera_info:k")
    d = [float(v) for v in msg.d]
    if not all(math.isfinite(v) for v in d):
        raise BridgeError("d", "finite distortion coefficients", d, cause="camera_info:d")
    model = msg.distortion_model
    if model not in ("", "plumb_bob") and any(abs(v) > 0 for v in d[5:]):
        raise BridgeError("distortion_model", "plumb_bob (k1 k2 p1 p2 k3)", model, cause="camera_info:model")
    return CameraInfo(header, robot_id, w, h, fx, fy, cx, cy, d[:5])


def cloud_in(msg: PointCloud2, robot_id: str, header: Header) -> PointCloud:
    """Any PointCloud2 layout with x, y and z (and optionally packed ``rgb``),
    non-finite points left out."""
    n = int(msg.width) * int(msg.height)
    if n > MAX_POINTS:
        raise BridgeError("width", f"at most {MAX_POINTS} points (width x height)", n, cause="cloud:size")
    fields = [cloud2.Field(f.name, int(f.offset), int(f.datatype), int(f.count)) for f in msg.fields]
    arrays = cloud2.read_cloud(
        fields,
        int(msg.width),
        int(msg.height),
        int(msg.point_step),
        int(msg.row_step),
        msg.data,
        bool(msg.is_bigendian),
    )
    if arrays.colors is None:
        return PointCloud(header, robot_id, arrays.points)
    return PointCloud(header, robot_id, arrays.points, arrays.colors)


# --------------------------------------------------------------------------- in: poses and maps


def pose_matrix(pose: RosPose, what: str) -> FloatArray:
    """``T_parent_child`` of a ``geometry_msgs/Pose``, refusing NaN or infinite
    values (``pose:nan``) and a quaternion far from unit length (``pose:quaternion``)."""
    p, q = pose.position, pose.orientation
    values = [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
    if not all(math.isfinite(v) for v in values):
        raise BridgeError(f"{what}", "finite position and orientation", values, cause="pose:nan")
    n = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if abs(n - 1.0) > 0.05:
        raise BridgeError(f"{what}.orientation", "a unit quaternion", f"norm {n:.3f}", cause="pose:quaternion")
    return matrix_from_pose((p.x, p.y, p.z), (q.x / n, q.y / n, q.z / n, q.w / n))


def odometry_in(msg: Odometry) -> tuple[FloatArray, tuple[float, float, float], tuple[float, float, float]]:
    """``(T_odom_base, linear, angular)`` of a ``nav_msgs/Odometry`` (the twist in the child frame)."""
    T = pose_matrix(msg.pose.pose, "pose.pose")
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    tw = [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]
    if not all(math.isfinite(v) for v in tw):
        raise BridgeError("twist.twist", "a finite twist", tw, cause="pose:nan")
    return T, (lin.x, lin.y, lin.z), (ang.x, ang.y, ang.z)


def occupancy_in(msg: OccupancyGrid, robot_id: str, header: Header) -> OccupancyMap:
    """A ``nav_msgs/OccupancyGrid``, refusing a data length that is not width x
    height (``map:size``) and values outside -1..100 (``map:value``)."""
    info = msg.info
    w, h, res = int(info.width), int(info.height), float(info.resolution)
    _check_size("map", w, h)
    if not (math.isfinite(res) and res > 0):
        raise BridgeError("info.resolution", "a number > 0", res, cause="map:resolution")
    data = np.frombuffer(msg.data, np.int8)
    if len(data) != w * h:
        raise BridgeError("data", f"width x height = {w * h} cells", f"{len(data)} cells", cause="map:size")
    if len(data) and (data.min() < -1 or data.max() > 100):
        raise BridgeError(
            "data", "values -1 (unknown) or 0..100", f"{int(data.min())}..{int(data.max())}", cause="map:value"
        )
    T = pose_matrix(info.origin, "info.origin")
    p, q = pose_from_matrix(T)
    origin = Pose((float(p[0]), float(p[1]), float(p[2])), (float(q[0]), float(q[1]), float(q[2]), float(q[3])))
    return OccupancyMap(header, robot_id, res, origin, data.reshape(h, w).copy())


# --------------------------------------------------------------------------- out


def ros_pose(T: FloatArray) -> RosPose:
    p, q = pose_from_matrix(T)
    return RosPose(
        position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
        orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def pose_stamped_out(T: FloatArray, frame_id: str, stamp: float) -> PoseStamped:
    return PoseStamped(header=ros_header(frame_id, stamp), pose=ros_pose(T))


def goal_out(
    path: list[tuple[float, float, float]], start_xy: tuple[float, float], frame_id: str, stamp: float
) -> PoseStamped:
    """Nav2's goal for a path: its last waypoint, facing along the last leg
    (from ``start_xy`` when the path has one point)."""
    x, y = path[-1][0], path[-1][1]
    px, py = (path[-2][0], path[-2][1]) if len(path) > 1 else start_xy
    yaw = math.atan2(y - py, x - px) if math.hypot(x - px, y - py) > 1e-6 else 0.0
    T = matrix_from_pose((x, y, 0.0), (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))
    return pose_stamped_out(T, frame_id, stamp)


def twist_out(linear: float, angular: float) -> Twist:
    return Twist(linear=Vector3(x=float(linear), y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=float(angular)))


def image_out(frame: Image, frame_id: str, stamp: float) -> RosImage:
    """A sarw colour or depth image as ``sensor_msgs/Image`` (little-endian, tight rows)."""
    px = np.ascontiguousarray(frame.pixels)
    h, w = px.shape[:2]
    return RosImage(
        header=ros_header(frame_id, stamp),
        height=h,
        width=w,
        encoding=frame.encoding,
        is_bigendian=0,
        step=int(px.strides[0]),
        data=px.tobytes(),
    )


def cloud_out(frame: PointCloud, frame_id: str, stamp: float, labels: NDArray[np.uint16] | None = None) -> PointCloud2:
    """An (augmented) cloud as an unordered PointCloud2: x, y, z, packed rgb
    and the ``hologram`` label (``labels`` when given: the caller's stable
    numbering, else the frame's own)."""
    fields, step = cloud2.cloud_layout()
    n = len(frame.points)
    lab = labels if labels is not None else (frame.labels if len(frame.labels) == n else None)
    data = cloud2.write_cloud(frame.points, frame.colors if len(frame.colors) == n else None, lab)
    return PointCloud2(
        header=ros_header(frame_id, stamp),
        height=1,
        width=n,
        fields=[PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=f.count) for f in fields],
        is_bigendian=False,
        point_step=step,
        row_step=step * n,
        data=data,  # bytes: rosidl copies them into its array in one go (an array.array it copies item by item)
        is_dense=True,
    )
