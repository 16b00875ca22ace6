"""The bridge's pure pieces on their own: message conversions both ways, every
refusal with its cause, PointCloud2 layouts, stamps, the base pose from
localisation and odometry, the path follower and the progress monitor."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("sensor_msgs.msg", reason="needs the ros2 extra")

from geometry_msgs.msg import Pose as RosPose
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, PointCloud2, PointField

from sarw_edge.errors import BridgeError, ConfigError
from sarw_edge.geometry import matrix_from_yaw
from sarw_edge.planning.follow import PathFollower, ProgressMonitor
from sarw_edge.protocol.frames import GoalState, Header, PointCloud
from sarw_edge.ros2 import cloud2, convert
from sarw_edge.ros2.fusion import BasePose
from sarw_edge.ros2.stamps import StampMapper, sec_nanosec, seconds
from sarw_edge.sim.base import DiffDriveBase

H = Header(stamp=1.0, frame_id="r1/camera")


def cause(fn: object, *args: object) -> str:
    with pytest.raises(BridgeError) as info:
        fn(*args)  # type: ignore[operator]
    return info.value.cause


# --------------------------------------------------------------------------- images


@pytest.mark.parametrize(
    ("enc", "dtype", "ch"),
    [("rgb8", np.uint8, 3), ("bgr8", np.uint8, 3), ("16UC1", np.uint16, 1), ("32FC1", np.float32, 1)],
)
def test_images_in_with_padded_rows(enc: str, dtype: type, ch: int) -> None:
    h, w = 4, 5
    px = (np.arange(h * w * ch) % 200).astype(dtype).reshape((h, w, ch) if ch > 1 else (h, w))
    row = px.reshape(h, -1).view(np.uint8)
    step = row.shape[1] + 8  # padded rows, as some drivers send
    data = np.zeros((h, step), np.uint8)
    data[:, : row.shape[1]] = row
    msg = Image(height=h, width=w, encoding=enc, step=step, data=data.tobytes())
    allowed = convert.COLOR_ENCODINGS if ch == 3 else convert.DEPTH_ENCODINGS
    out = convert.image_in(msg, "r1", H, allowed)
    assert out.encoding == enc and np.array_equal(out.pixels, px)


def test_mono8_becomes_grey_rgb8_and_big_endian_depth_is_swapped() -> None:
    msg = Image(height=1, width=2, encoding="mono8", step=2, data=bytes([10, 20]))
    out = convert.image_in(msg, "r1", H, convert.COLOR_ENCODINGS)
    assert out.encoding == "rgb8" and out.pixels.tolist() == [[[10, 10, 10], [20, 20, 20]]]
    be = Image(height=1, width=2, encoding="16UC1", is_bigendian=1, step=4, data=np.array([1000, 2], ">u2").tobytes())
    assert convert.image_in(be, "r1", H, convert.DEPTH_ENCODINGS).pixels.tolist() == [[1000, 2]]


def test_bad_images_are_refused_by_cause() -> None:
    short = Image(height=240, width=320, encoding="rgb8", step=960, data=bytes(100))
    assert cause(convert.image_in, short, "r1", H, convert.COLOR_ENCODINGS) == "image:size"
    narrow = Image(height=2, width=4, encoding="rgb8", step=6, data=bytes(12))
    assert cause(convert.image_in, narrow, "r1", H, convert.COLOR_ENCODINGS) == "image:size"
    yuv = Image(height=1, width=2, encoding="yuv422", step=4, data=bytes(4))
    assert cause(convert.image_in, yuv, "r1", H, convert.COLOR_ENCODINGS) == "image:encoding"
    depth_as_color = Image(height=1, width=1, encoding="16UC1", step=2, data=bytes(2))
    assert cause(convert.image_in, depth_as_color, "r1", H, convert.COLOR_ENCODINGS) == "image:encoding"


def test_compressed_and_camera_info() -> None:
    jpeg = CompressedImage(format="rgb8; jpeg compressed bgr8", data=b"\xff\xd8\xff\xe0rest")
    assert convert.compressed_in(jpeg, "r1", H).format == "jpeg"
    depth = CompressedImage(format="16UC1; compressedDepth png", data=b"\x89PNG\r\n\x1a\n")
    assert cause(convert.compressed_in, depth, "r1", H) == "compressed:format"
    assert cause(convert.compressed_in, CompressedImage(format="png", data=b"nope"), "r1", H) == "compressed:data"
    info = CameraInfo(width=640, height=480, distortion_model="plumb_bob")
    info.k = [500.0, 0.0, 319.5, 0.0, 510.0, 239.5, 0.0, 0.0, 1.0]
    info.d = [0.1, -0.2, 0.0, 0.0, 0.01]
    ci = convert.camera_info_in(info, "r1", H)
    assert (ci.fx, ci.fy, ci.cx, ci.cy, ci.distortion) == (500.0, 510.0, 319.5, 239.5, [0.1, -0.2, 0.0, 0.0, 0.01])
    info.k = [0.0] * 9
    assert cause(convert.camera_info_in, info, "r1", H) == "camera_info:k"


# --------------------------------------------------------------------------- clouds


def _cloud(fields: list[tuple[str, int, int]], step: int, rec: np.ndarray, width: int, height: int = 1) -> PointCloud2:
    return PointCloud2(
        height=height,
        width=width,
        fields=[PointField(name=n, offset=o, datatype=d, count=1) for n, o, d in fields],
        point_step=step,
        row_step=step * width,
        data=rec.tobytes(),
        is_dense=False,
    )


def test_any_cloud_layout_with_xyz() -> None:
    n = 6
    dt = np.dtype(
        {
            "names": ["i", "x", "y", "z", "rgb"],
            "formats": ["<f4", "<f8", "<f8", "<f8", "<u4"],
            "offsets": [0, 8, 16, 24, 32],
            "itemsize": 40,
        }
    )
    rec = np.zeros(n, dt)
    rec["x"], rec["y"], rec["z"] = np.arange(n), -np.arange(n), 2.0
    rec["x"][2] = np.nan  # no return: left out
    rec["rgb"] = 0x102030
    f64, f32, u32 = PointField.FLOAT64, PointField.FLOAT32, PointField.UINT32
    msg = _cloud(
        [("intensity", 0, f32), ("x", 8, f64), ("y", 16, f64), ("z", 24, f64), ("rgb", 32, u32)], 40, rec, 3, 2
    )
    pc = convert.cloud_in(msg, "r1", H)
    assert pc.points.shape == (5, 3) and pc.points.dtype == np.float32
    assert pc.points[:, 0].tolist() == [0, 1, 3, 4, 5] and pc.colors.tolist() == [[16, 32, 48]] * 5


def test_clouds_without_xyz_or_of_the_wrong_size_are_refused() -> None:
    f32 = PointField.FLOAT32
    no_z = _cloud([("x", 0, f32), ("y", 4, f32)], 8, np.zeros(8, np.float32), 4)
    assert cause(convert.cloud_in, no_z, "r1", H) == "cloud:no_xyz"
    short = _cloud([("x", 0, f32), ("y", 4, f32), ("z", 8, f32)], 12, np.zeros(5, np.float32), 4)
    assert cause(convert.cloud_in, short, "r1", H) == "cloud:size"
    outside = _cloud([("x", 0, f32), ("y", 4, f32), ("z", 10, f32)], 12, np.zeros(12, np.float32), 4)
    assert cause(convert.cloud_in, outside, "r1", H) == "cloud:field"


def test_augmented_cloud_out_reads_back() -> None:
    pts = np.array([[0, 0, 1], [1, 2, 3], [4, 5, 6]], np.float32)
    frame = PointCloud(H, "r1", pts, np.array([[255, 0, 0]] * 3, np.uint8), np.array([0, 1, 1], np.uint16), ["t1"])
    msg = convert.cloud_out(frame, "cam", 5.25, np.array([0, 7, 7], np.uint16))
    assert [f.name for f in msg.fields] == ["x", "y", "z", "rgb", cloud2.LABEL_FIELD] and msg.header.stamp.sec == 5
    fields = [cloud2.Field(f.name, f.offset, f.datatype, f.count) for f in msg.fields]
    back = cloud2.read_cloud(fields, msg.width, msg.height, msg.point_step, msg.row_step, bytes(msg.data))
    assert np.array_equal(back.points, pts) and back.colors is not None and back.colors.tolist() == [[255, 0, 0]] * 3
    raw = np.frombuffer(bytes(msg.data), np.uint8).reshape(3, msg.point_step)
    assert raw[:, 16:18].copy().view("<u2").ravel().tolist() == [0, 7, 7]


# --------------------------------------------------------------------------- poses, maps


def test_poses_in_and_nan_refused() -> None:
    o = Odometry()
    o.pose.pose.position.x, o.pose.pose.orientation.z, o.pose.pose.orientation.w = 1.0, math.sin(0.25), math.cos(0.25)
    o.twist.twist.linear.x, o.twist.twist.angular.z = 0.3, 0.1
    T, lin, ang = convert.odometry_in(o)
    assert np.allclose(T, matrix_from_yaw(0.5, (1.0, 0.0, 0.0))) and lin[0] == 0.3 and ang[2] == 0.1
    bad = RosPose()
    bad.position.y = float("nan")
    bad.orientation.w = 1.0
    assert cause(convert.pose_matrix, bad, "pose") == "pose:nan"
    zero = RosPose()
    zero.orientation.w = 0.0
    assert cause(convert.pose_matrix, zero, "pose") == "pose:quaternion"


def test_maps_in_and_refused() -> None:
    g = OccupancyGrid()
    g.info.width, g.info.height, g.info.resolution = 3, 2, 0.5
    g.info.origin.position.x, g.info.origin.orientation.w = -1.0, 1.0
    g.data = np.array([0, 100, -1, 0, 0, 50], np.int8).tobytes()
    m = convert.occupancy_in(g, "r1", H)
    assert m.cells.tolist() == [[0, 100, -1], [0, 0, 50]] and m.origin.position[0] == -1.0
    g.data = bytes(5)
    assert cause(convert.occupancy_in, g, "r1", H) == "map:size"
    g.data = np.array([0, 101, 0, 0, 0, 0], np.int8).tobytes()
    assert cause(convert.occupancy_in, g, "r1", H) == "map:value"


def test_goal_faces_along_the_last_leg() -> None:
    g = convert.goal_out([(0.0, 0.0, 0.0), (1.0, 1.0, 0.0)], (5.0, 5.0), "map", 3.5)
    q = g.pose.orientation
    assert g.pose.position.x == 1.0 and abs(2 * math.atan2(q.z, q.w) - math.pi / 4) < 1e-9
    one = convert.goal_out([(2.0, 0.0, 0.0)], (0.0, 0.0), "map", 0.0)
    assert abs(one.pose.orientation.z) < 1e-9 and one.header.frame_id == "map"


# --------------------------------------------------------------------------- stamps, fusion, control


def test_stamps() -> None:
    assert seconds(*sec_nanosec(1700000000.25)) == pytest.approx(1700000000.25)
    assert sec_nanosec(-1.0) == (0, 0) and sec_nanosec(2.9999999999) == (3, 0)
    ros = StampMapper("ros", max_skew_s=1.0)
    assert ros.to_sarw(100.0, 100.5) == 100.0
    with pytest.raises(BridgeError) as info:
        ros.to_sarw(0.0, 1700000000.0)
    assert info.value.cause == "stamp:skewed"
    off = StampMapper("offset")  # a robot 1000 s behind, deliveries 5..20 ms
    for i, delay in enumerate([0.02, 0.005, 0.01]):
        t = 2000.0 + i
        got = off.to_sarw(t - 1000.0, t + delay)
    assert off.offset == pytest.approx(1000.005) and got == pytest.approx(2002.005)
    assert off.to_ros(2002.005) == pytest.approx(1002.0)
    assert StampMapper("receipt").to_sarw(0.0, 42.0) == 42.0
    with pytest.raises(ConfigError):
        StampMapper("sim")


def test_base_pose_from_localisation_corrected_by_odometry() -> None:
    bp = BasePose()
    T_map_odom = matrix_from_yaw(0.4, (0.5, -0.3, 0.0))
    T_odom_base = matrix_from_yaw(0.1, (1.0, 0.0, 0.0))
    assert bp.odometry(1.0, T_odom_base) is None  # no localisation yet
    bp.localisation(1.0, T_map_odom @ T_odom_base)
    later = matrix_from_yaw(0.1, (1.5, 0.2, 0.0))
    got = bp.odometry(1.2, later)
    assert got is not None and np.allclose(got, T_map_odom @ later)
    assert np.allclose(BasePose(odometry_only=True).odometry(0.0, later), later)  # type: ignore[arg-type]


def test_pure_pursuit_drives_a_base_to_the_end_of_a_path() -> None:
    base = DiffDriveBase(0.0, 0.0, math.pi / 2)
    f = PathFollower()
    f.set_path([(1.0, 0.0), (1.0, 1.0), (0.0, 1.5)], 0.4)
    for _ in range(600):
        v, w = f.command(base.x, base.y, base.yaw)
        base.drive(v, w)
        base.step(0.05)
        if not f.active:
            break
    assert not f.active and math.hypot(base.x, base.y - 1.5) < 0.1


def test_progress_monitor_reports_stalls_and_arrival() -> None:
    m = ProgressMonitor(stall_s=2.0, min_progress_m=0.1, reached_m=0.2)
    m.start("t1", (3.0, 0.0), 0.0)
    assert m.update(0.0, 0.0, 0.0) is None
    assert m.update(0.05, 0.0, 1.9) is None  # less than min_progress: not progress
    assert m.update(0.05, 0.0, 2.1) is GoalState.STALLED
    assert m.update(1.0, 0.0, 2.5) is GoalState.ACTIVE
    assert m.update(2.9, 0.0, 3.0) is GoalState.REACHED


def test_without_ros2_the_bridge_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from sarw_edge.ros2 import INSTALL_HINT, require_ros2

    monkeypatch.setitem(sys.modules, "rclpy", None)  # as if the ros2 extra were not installed
    with pytest.raises(ConfigError) as info:
        require_ros2("node kind ros2-bridge")
    assert INSTALL_HINT in str(info.value) and "sarw-edge[ros2]" in str(info.value)
