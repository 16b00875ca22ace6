"""A ROS 2 peer for the bridge's tests: a plain rclpy node (it imports nothing of sarw-edge).

    python tests/ros2/peer.py --out FILE [--record TOPIC:TYPE ...]

Records every message on the ``--record`` topics as one JSON line in FILE
(a summary per type), and takes commands, one JSON object a line, on stdin:

* ``{"cmd": "pose", "x": 1, "y": 0, "yaw": 0}``: the robot is there: odometry
  (in an odom frame offset from map) at 20 Hz and a localisation at 2 Hz;
* ``{"cmd": "sensors", "hz": 5}``: camera info, a cloud (a wall of points 3 m
  ahead), colour and depth images;
* ``{"cmd": "bad"}``: one of each bad message (an image whose size disagrees
  with its step, a cloud without z, a NaN localisation, a map of the wrong
  length);
* ``{"cmd": "map"}``: a latched 4 x 4 m map with a wall.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

TYPES = {
    "PointCloud2": PointCloud2,
    "PoseStamped": PoseStamped,
    "Twist": Twist,
    "MarkerArray": MarkerArray,
    "String": String,
    "OccupancyGrid": OccupancyGrid,
    "Image": Image,
}
T_MAP_ODOM = (0.5, -0.3, 0.4)  # x, y, yaw of the odom frame in map


def stamp(msg: Any, frame: str) -> None:
    t = time.time()
    msg.header.stamp.sec = int(t)
    msg.header.stamp.nanosec = int((t % 1) * 1e9)
    msg.header.frame_id = frame


def set_pose(p: Any, x: float, y: float, yaw: float) -> None:
    p.position.x, p.position.y = float(x), float(y)
    p.orientation.z, p.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)


def summary(topic: str, msg: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"topic": topic, "t": time.time()}
    if isinstance(msg, PointCloud2):
        f = {x.name: x for x in msg.fields}
        raw = np.frombuffer(bytes(msg.data), np.uint8).reshape(-1, msg.point_step)
        xyz = np.stack([raw[:, f[c].offset : f[c].offset + 4].copy().view("<f4")[:, 0] for c in "xyz"], axis=1)
        out.update(n=len(raw), frame=msg.header.frame_id, fields=sorted(f))
        if "hologram" in f:
            lab = raw[:, f["hologram"].offset : f["hologram"].offset + 2].copy().view("<u2")[:, 0]
            out["labels"] = {
                str(k): [int((lab == k).sum()), *xyz[lab == k].mean(axis=0).round(3).tolist()]
                for k in np.unique(lab)
                if k
            }
    elif isinstance(msg, PoseStamped):
        p, q = msg.pose.position, msg.pose.orientation
        out.update(frame=msg.header.frame_id, x=p.x, y=p.y, z=p.z, yaw=2 * math.atan2(q.z, q.w))
    elif isinstance(msg, Twist):
        out.update(v=msg.linear.x, w=msg.angular.z)
    elif isinstance(msg, MarkerArray):
        out["markers"] = [
            {
                "ns": m.ns,
                "id": m.id,
                "type": m.type,
                "action": m.action,
                "text": m.text,
                "points": len(m.points),
                "frame": m.header.frame_id,
                "color": [round(m.color.r, 3), round(m.color.g, 3), round(m.color.b, 3)],
                "x": m.pose.position.x,
                "y": m.pose.position.y,
                "z": m.pose.position.z,
            }
            for m in msg.markers
        ]
    elif isinstance(msg, String):
        out["data"] = msg.data
    elif isinstance(msg, OccupancyGrid):
        d = np.frombuffer(bytes(msg.data), np.int8)
        out.update(
            width=msg.info.width,
            height=msg.info.height,
            resolution=msg.info.resolution,
            values={str(int(v)): int((d == v).sum()) for v in np.unique(d)},
        )
    elif isinstance(msg, Image):
        out.update(width=msg.width, height=msg.height, encoding=msg.encoding)
    return out


class Peer:
    def __init__(self, args: argparse.Namespace) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("sarw_test_peer", context=self.ctx)
        self.out = open(args.out, "a")  # noqa: SIM115
        self.lock = threading.Lock()
        rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        for spec in args.record:
            topic, _, tname = spec.partition(":")
            qos = latched if tname in ("MarkerArray", "OccupancyGrid", "String") else rel
            self.node.create_subscription(TYPES[tname], topic, lambda m, t=topic: self.record(t, m), qos)
        n = self.node
        self.odom = n.create_publisher(Odometry, "odom", rel)
        self.loc = n.create_publisher(PoseWithCovarianceStamped, "amcl_pose", rel)
        self.info = n.create_publisher(CameraInfo, "camera/color/camera_info", rel)
        self.cloud = n.create_publisher(PointCloud2, "camera/depth/color/points", rel)
        self.color = n.create_publisher(Image, "camera/color/image_raw", rel)
        self.depth = n.create_publisher(Image, "camera/aligned_depth_to_color/image_raw", rel)
        self.map = n.create_publisher(OccupancyGrid, "map", latched)
        self.pose: tuple[float, float, float] | None = None
        self.sensor_hz = 0.0

    def record(self, topic: str, msg: Any) -> None:
        with self.lock:
            self.out.write(json.dumps(summary(topic, msg)) + "\n")
            self.out.flush()

    def publish_pose(self, tick: int) -> None:
        if self.pose is None:
            return
        x, y, yaw = self.pose
        ox, oy, oyaw = T_MAP_ODOM
        c, s = math.cos(-oyaw), math.sin(-oyaw)
        dx, dy = x - ox, y - oy
        o = Odometry()
        stamp(o, "odom")
        o.child_frame_id = "base_footprint"
        set_pose(o.pose.pose, c * dx - s * dy, s * dx + c * dy, yaw - oyaw)
        self.odom.publish(o)
        if tick % 10 == 0:
            loc = PoseWithCovarianceStamped()
            stamp(loc, "map")
            set_pose(loc.pose.pose, x, y, yaw)
            self.loc.publish(loc)

    def publish_sensors(self) -> None:
        info = CameraInfo(width=320, height=240, distortion_model="plumb_bob")
        stamp(info, "cam_optical")
        info.k = [200.0, 0.0, 159.5, 0.0, 200.0, 119.5, 0.0, 0.0, 1.0]
        info.d = [0.0] * 5
        self.info.publish(info)
        u, v = np.meshgrid(np.linspace(-1, 1, 20), np.linspace(-0.5, 0.5, 10))
        pts = np.stack([u.ravel(), v.ravel(), np.full(u.size, 3.0)], axis=1).astype("<f4")
        cloud = PointCloud2(
            height=1, width=len(pts), is_bigendian=False, point_step=12, row_step=12 * len(pts), is_dense=True
        )
        stamp(cloud, "cam_optical")
        cloud.fields = [
            PointField(name=c, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, c in enumerate("xyz")
        ]
        cloud.data = pts.tobytes()
        self.cloud.publish(cloud)
        img = Image(height=240, width=320, encoding="rgb8", step=960, data=bytes(240 * 960))
        stamp(img, "cam_optical")
        self.color.publish(img)
        dep = Image(height=240, width=320, encoding="16UC1", step=640, data=bytes(240 * 640))
        stamp(dep, "cam_optical")
        self.depth.publish(dep)

    def publish_bad(self) -> None:
        img = Image(height=240, width=320, encoding="rgb8", step=960, data=bytes(100))
        stamp(img, "cam_optical")
        self.color.publish(img)
        cloud = PointCloud2(height=1, width=4, point_step=8, row_step=32, is_dense=True)
        stamp(cloud, "cam_optical")
        cloud.fields = [
            PointField(name=c, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, c in enumerate("xy")
        ]
        cloud.data = bytes(32)
        self.cloud.publish(cloud)
        loc = PoseWithCovarianceStamped()
        stamp(loc, "map")
        loc.pose.pose.position.x = float("nan")
        loc.pose.pose.orientation.w = 1.0
        self.loc.publish(loc)
        self.publish_map(wrong=True)

    def publish_map(self, wrong: bool = False) -> None:
        g = OccupancyGrid()
        stamp(g, "map")
        g.info.resolution, g.info.width, g.info.height = 0.1, 40, 40
        g.info.origin.position.x = g.info.origin.position.y = -2.0
        g.info.origin.orientation.w = 1.0
        cells = np.zeros((40, 40), np.int8)
        cells[:, 30] = 100  # a wall at x = 1.0 m
        g.data = cells.tobytes()[: 100 if wrong else None]
        self.map.publish(g)

    def commands(self) -> None:
        for line in sys.stdin:
            c = json.loads(line)
            if c["cmd"] == "pose":
                self.pose = (c["x"], c["y"], c.get("yaw", 0.0))
            elif c["cmd"] == "sensors":
                self.sensor_hz = c.get("hz", 5.0)
            elif c["cmd"] == "bad":
                self.publish_bad()
            elif c["cmd"] == "map":
                self.publish_map()

    def run(self) -> None:
        threading.Thread(target=self.commands, daemon=True).start()
        ex = SingleThreadedExecutor(context=self.ctx)
        ex.add_node(self.node)
        tick = 0
        next_sensor = 0.0
        while self.ctx.ok():
            ex.spin_once(timeout_sec=0.05)
            tick += 1
            self.publish_pose(tick)
            now = time.time()
            if self.sensor_hz > 0 and now >= next_sensor:
                self.publish_sensors()
                next_sensor = now + 1.0 / self.sensor_hz


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--record", nargs="*", default=[])
    Peer(ap.parse_args()).run()


if __name__ == "__main__":
    main()
