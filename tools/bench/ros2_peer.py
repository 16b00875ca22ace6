"""ROS 2 peers for tools/bench/ros2.py (plain rclpy; nothing of sarw-edge).

    ros2_peer.py pub-pose  --topic T --hz 100 --n 1000
    ros2_peer.py sub-pose  --topic T --out FILE          (one "latency_s" a line)
    ros2_peer.py pub-cloud --topic T --hz 30 --seconds 10 --points 217088
    ros2_peer.py relay     --topic T --to T2             (a plain rclpy relay)
    ros2_peer.py sub-cloud --topic T --out FILE          (one "seq latency_s" a line)

Latencies are receive time minus the header stamp (one host, one clock).
Clouds carry their sequence number in ``header.frame_id`` ("cam/<seq>").
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2, PointField

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def _stamp(msg: Any, frame: str) -> None:
    t = time.time()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int((t % 1) * 1e9)
    msg.header.frame_id = frame


def _age(msg: Any) -> float:
    s = msg.header.stamp
    return time.time() - (s.sec + s.nanosec * 1e-9)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("mode")
    ap.add_argument("--topic", required=True)
    ap.add_argument("--to", default="")
    ap.add_argument("--out", default="")
    ap.add_argument("--hz", type=float, default=100.0)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--points", type=int, default=217088)
    ap.add_argument("--wait", type=float, default=3.0, help="seconds to let discovery settle before publishing")
    a = ap.parse_args()
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(f"bench_{a.mode.replace('-', '_')}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    out = open(a.out, "a") if a.out else None  # noqa: SIM115

    def spin_for(seconds: float) -> None:
        end = time.time() + seconds
        while time.time() < end and not stop["now"]:
            ex.spin_once(timeout_sec=min(0.05, max(0.0, end - time.time())))

    if a.mode == "pub-pose":
        pub = node.create_publisher(PoseStamped, a.topic, QOS)
        spin_for(a.wait)
        for _ in range(a.n):
            m = PoseStamped()
            _stamp(m, "map")
            m.pose.orientation.w = 1.0
            pub.publish(m)
            spin_for(1.0 / a.hz)
        spin_for(1.0)
    elif a.mode == "pub-cloud":
        pub = node.create_publisher(PointCloud2, a.topic, QOS)
        rec = np.zeros(
            a.points,
            np.dtype({"names": ["xyz", "rgb"], "formats": [("<f4", (3,)), "<u4"], "offsets": [0, 12], "itemsize": 16}),
        )
        rng = np.random.default_rng(0)
        rec["xyz"] = rng.uniform([-2, -1.5, 0.5], [2, 1.5, 4.5], (a.points, 3))
        rec["rgb"] = 0x808080
        fields = [
            PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
            for i, n in enumerate(["x", "y", "z", "rgb"])
        ]
        data = rec.tobytes()
        spin_for(a.wait)
        seq, t0 = 0, time.time()
        while time.time() - t0 < a.seconds and not stop["now"]:
            m = PointCloud2(
                height=1,
                width=a.points,
                fields=fields,
                is_bigendian=False,
                point_step=16,
                row_step=16 * a.points,
                data=data,
                is_dense=True,
            )
            _stamp(m, f"cam/{seq}")
            pub.publish(m)
            seq += 1
            spin_for(max(0.0, t0 + seq / a.hz - time.time()))
        print(f"published {seq}", file=sys.stderr)
        spin_for(2.0)
    elif a.mode == "relay":
        pub = node.create_publisher(PointCloud2, a.to, QOS)
        node.create_subscription(PointCloud2, a.topic, pub.publish, QOS)
        spin_for(1e9)
    elif a.mode in ("sub-pose", "sub-cloud"):
        assert out is not None
        kind = PoseStamped if a.mode == "sub-pose" else PointCloud2

        def on(m: Any) -> None:
            age = _age(m)
            tag = m.header.frame_id.rpartition("/")[2] if kind is PointCloud2 else ""
            out.write(f"{tag} {age:.6f}\n".lstrip())
            out.flush()

        node.create_subscription(kind, a.topic, on, QOS)
        spin_for(1e9)
    else:
        print(f"unknown mode {a.mode}", file=sys.stderr)
        return 2
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    return 0


if __name__ == "__main__":
    sys.exit(main())
