"""The ``ros2-bridge`` node's work: ROS 2 topics in, sarw frames out, and back.

:class:`Bridge` is built by :class:`sarw_edge.kinds.ros2_bridge.Node[Ros2BridgeParams]`
(the node) and uses the node's bus API; every message conversion is a pure
function of :mod:`sarw_edge.ros2.convert`. What goes where is in the node
kind's docstring.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from numpy.typing import NDArray
from sensor_msgs.msg import CameraInfo as RosCameraInfo
from sensor_msgs.msg import CompressedImage as RosCompressedImage
from sensor_msgs.msg import Image as RosImage
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

from sarw_edge.errors import ConfigError, SarwError
from sarw_edge.geometry import camera_mount, pose_msg_from_matrix, transform_msg_from_matrix
from sarw_edge.node.base import Node
from sarw_edge.protocol.frames import (
    HeadPose,
    Image,
    OccupancyMap,
    PointCloud,
    RobotPose,
    Transforms,
)
from sarw_edge.ros2 import convert, ros_name
from sarw_edge.ros2.base import BaseControl
from sarw_edge.ros2.fusion import BasePose
from sarw_edge.ros2.params import Ros2BridgeParams
from sarw_edge.ros2.rosnode import RosSide, qos_profile
from sarw_edge.ros2.scene import SceneOut
from sarw_edge.ros2.stamps import StampMapper

FloatArray = NDArray[np.float64]


class Bridge:
    def __init__(self, node: Node[Ros2BridgeParams]) -> None:
        self.node = node
        p = node.params
        self.p = p
        self.rid = p.robot_id
        if len(p.camera_mount) != 6:
            raise ConfigError(f"camera_mount: expected 6 numbers, got {p.camera_mount}", field="camera_mount")
        if p.base not in ("goal_pose", "cmd_vel", "none"):
            raise ConfigError(f"base: expected goal_pose, cmd_vel or none, got {p.base!r}", field="base")
        m = p.camera_mount
        self.T_base_cam = camera_mount(m[:3], m[3], m[4], m[5])
        self.stamps = StampMapper(p.stamps, p.max_skew_s)
        self.fusion = BasePose(odometry_only=not (p.topics.localisation or p.topics.pose))
        self.base_frame = f"{self.rid}/base_link"
        self.cam_frame = f"{self.rid}/camera"
        #: the ROS frame id of the camera (from the sensors, or the params)
        self.ros_camera = p.frames.camera
        self.T_map_base: FloatArray | None = None
        self.twist: tuple[tuple[float, float, float], tuple[float, float, float]] = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self.last_map: OccupancyMap | None = None
        self.map_sent = -1e18
        self.static_sent = -1e18
        #: hologram id -> its stable label in the clouds sent to ROS (1, 2, ...)
        self.labels: dict[str, int] = {}
        q = p.qos
        self.ros = RosSide(
            ros_name(p.node_name or node.node_id),
            p.namespace,
            p.domain_id,
            node.bus.inbox.post,
            lambda topic: node.count(f"ros_replaced:{topic}"),
        )
        t = p.topics
        sensor, state = qos_profile(q.sensor, "qos.sensor"), qos_profile(q.state, "qos.state")
        inputs: list[tuple[str, Any, Any, Any]] = [
            (t.color, RosImage, sensor, self.on_color),
            (t.color_compressed, RosCompressedImage, sensor, self.on_compressed),
            (t.depth, RosImage, sensor, self.on_depth),
            (t.camera_info, RosCameraInfo, sensor, self.on_camera_info),
            (t.cloud, PointCloud2, sensor, self.on_cloud),
            (t.odom, Odometry, state, self.on_odom),
            (t.localisation, PoseWithCovarianceStamped, state, self.on_localisation),
            (t.pose, PoseStamped, state, self.on_pose),
            (t.map, OccupancyGrid, qos_profile(q.map, "qos.map"), self.on_map),
        ]
        for topic, msg_type, qos, handler in inputs:
            if topic:
                self.ros.subscribe(msg_type, topic, qos, self._guarded(handler))
        out, scene = qos_profile(q.sensor_out, "qos.sensor_out"), qos_profile(q.scene_out, "qos.scene_out")
        self.pub_cloud = self.ros.publisher(PointCloud2, t.cloud_aug, out) if t.cloud_aug else None
        self.pub_image = self.ros.publisher(RosImage, t.image_aug, out) if t.image_aug else None
        self.pub_labels = self.ros.publisher(String, t.cloud_labels, scene) if t.cloud_labels else None
        command = qos_profile(q.command, "qos.command")
        goal = self.ros.publisher(PoseStamped, t.goal, command) if t.goal and p.base == "goal_pose" else None
        cmd_vel = self.ros.publisher(Twist, t.cmd_vel, command) if t.cmd_vel and p.base != "none" else None
        self.base = BaseControl(node, goal, cmd_vel, self.stamps)
        self.scene = SceneOut(node, self.ros, scene, self.stamps)
        if self.pub_cloud is not None:
            node.subscribe(node.key("robot.cloud_aug", robot_id=self.rid), PointCloud, self.on_cloud_aug)
        if self.pub_image is not None:
            node.subscribe(node.key("robot.color_aug", robot_id=self.rid), Image, self.on_image_aug)
        if t.humans:
            node.subscribe(node.pattern("human.head_map"), HeadPose, self.scene.on_head, latest=True)

    def _guarded(self, handler: Any) -> Any:
        """A ROS handler whose refusal is counted per cause and logged once per cause."""

        def run(topic: str, msg: Any, received: float) -> None:
            try:
                handler(msg, received)
                self.node.count(f"ros_in:{topic}")
            except SarwError as err:
                self.node.rejections.record(topic, err, self.node.clock.now())

        return run

    def close(self) -> None:
        self.ros.close()

    # ------------------------------------------------------------------ sensors in

    def _header(self, msg: Any, received: float, frame_id: str, stream: str) -> Any:
        stamp = self.stamps.to_sarw(convert.stamp_of(msg), received)
        return self.node.header(frame_id, stamp=stamp, stream=stream)

    def _camera_seen(self, msg: Any) -> None:
        if not self.p.frames.camera and msg.header.frame_id:
            self.ros_camera = msg.header.frame_id

    def on_color(self, msg: RosImage, received: float) -> None:
        frame = convert.image_in(
            msg, self.rid, self._header(msg, received, self.cam_frame, "color"), convert.COLOR_ENCODINGS
        )
        self._camera_seen(msg)
        self.node.publish(self.node.key("robot.color", robot_id=self.rid), frame)

    def on_compressed(self, msg: RosCompressedImage, received: float) -> None:
        frame = convert.compressed_in(msg, self.rid, self._header(msg, received, self.cam_frame, "color"))
        self._camera_seen(msg)
        self.node.publish(self.node.key("robot.color", robot_id=self.rid), frame)

    def on_depth(self, msg: RosImage, received: float) -> None:
        frame = convert.image_in(
            msg, self.rid, self._header(msg, received, self.cam_frame, "depth"), convert.DEPTH_ENCODINGS
        )
        self.node.publish(self.node.key("robot.depth", robot_id=self.rid), frame)

    def on_camera_info(self, msg: RosCameraInfo, received: float) -> None:
        frame = convert.camera_info_in(msg, self.rid, self._header(msg, received, self.cam_frame, "camera_info"))
        self.node.publish(self.node.key("robot.camera_info", robot_id=self.rid), frame)

    def on_cloud(self, msg: PointCloud2, received: float) -> None:
        frame = convert.cloud_in(msg, self.rid, self._header(msg, received, self.cam_frame, "cloud"))
        self._camera_seen(msg)
        self.node.publish(self.node.key("robot.cloud", robot_id=self.rid), frame)

    # ------------------------------------------------------------------ the base in

    def on_odom(self, msg: Odometry, received: float) -> None:
        stamp = self.stamps.to_sarw(convert.stamp_of(msg), received)
        T_odom_base, lin, ang = convert.odometry_in(msg)
        self.twist = (lin, ang)
        T = self.fusion.odometry(stamp, T_odom_base)
        if T is None:
            self.node.count("odom_waiting_localisation")
            return
        self._base_pose(stamp, T)

    def on_localisation(self, msg: PoseWithCovarianceStamped, received: float) -> None:
        stamp = self.stamps.to_sarw(convert.stamp_of(msg), received)
        self._base_pose(stamp, self.fusion.localisation(stamp, convert.pose_matrix(msg.pose.pose, "pose.pose")))

    def on_pose(self, msg: PoseStamped, received: float) -> None:
        stamp = self.stamps.to_sarw(convert.stamp_of(msg), received)
        self._base_pose(stamp, self.fusion.localisation(stamp, convert.pose_matrix(msg.pose, "pose")))

    def _base_pose(self, stamp: float, T_map_base: FloatArray) -> None:
        node = self.node
        self.T_map_base = T_map_base
        lin, ang = self.twist
        node.publish(
            node.key("robot.pose", robot_id=self.rid),
            RobotPose(
                node.header("map", stamp=stamp, stream="pose"), self.rid, pose_msg_from_matrix(T_map_base), lin, ang
            ),
        )
        node.publish(
            node.key("tf", source_id=self.rid),
            Transforms(
                node.header("map", stamp=stamp, stream="tf"),
                [transform_msg_from_matrix("map", self.base_frame, stamp, T_map_base)],
            ),
        )
        self.base.on_pose(T_map_base, node.clock.now())

    def on_map(self, msg: OccupancyGrid, received: float) -> None:
        # a latched map may be old: its stamp is when it was built, not a sensor time
        header = self.node.header("map", stamp=received, stream="map")
        self.last_map = convert.occupancy_in(msg, self.rid, header)
        self.map_sent = -1e18

    # ------------------------------------------------------------------ out

    def _stable_labels(self, frame: PointCloud) -> NDArray[np.uint16] | None:
        if not len(frame.labels):
            return None
        grew = False
        lut = np.zeros(len(frame.label_ids) + 1, np.uint16)
        for i, hid in enumerate(frame.label_ids):
            if hid not in self.labels:
                self.labels[hid] = len(self.labels) + 1
                grew = True
            lut[i + 1] = self.labels[hid]
        if grew and self.pub_labels is not None:
            self.pub_labels.publish(
                String(data=json.dumps({str(v): k for k, v in self.labels.items()}, sort_keys=True))
            )
        out: NDArray[np.uint16] = lut[np.minimum(frame.labels, len(lut) - 1)]
        return out

    def on_cloud_aug(self, key: str, frame: PointCloud) -> None:
        assert self.pub_cloud is not None
        msg = convert.cloud_out(
            frame, self.ros_camera or self.cam_frame, self.stamps.to_ros(frame.header.stamp), self._stable_labels(frame)
        )
        self.pub_cloud.publish(msg)
        self.node.count("ros_out:cloud_aug")

    def on_image_aug(self, key: str, frame: Image) -> None:
        assert self.pub_image is not None
        self.pub_image.publish(
            convert.image_out(frame, self.ros_camera or self.cam_frame, self.stamps.to_ros(frame.header.stamp))
        )
        self.node.count("ros_out:image_aug")

    def tick(self, now: float) -> None:
        node = self.node
        if self.last_map is not None and now - self.map_sent >= self.p.map_republish_s:
            node.publish(node.key("robot.map", robot_id=self.rid), self.last_map)
            self.map_sent = now
        if now - self.static_sent >= 1.0:  # the camera mount, as a robot description's static TF
            node.publish(
                node.key("tf", source_id=self.rid),
                Transforms(
                    node.header(self.base_frame, stamp=now, stream="tf"),
                    [transform_msg_from_matrix(self.base_frame, self.cam_frame, now, self.T_base_cam)],
                    static=True,
                ),
            )
            self.static_sent = now
        self.base.tick(now)
        self.scene.tick(now)
