"""``sim-world-ros2``: the simulated people, told to a robot simulated on ROS 2.

A robot simulated as a plain ROS 2 process (``python -m
sarw_edge.sim.ros2_turtlebot``) knows nothing of the workspace, yet its
camera must show the simulated humans standing in its room. This node is
the simulation's side of that: it takes the simulated humans' true heads
(``sim/human/*/truth``, HeadPose in ``map``, as ``sim-human`` publishes
them) and publishes them at ``rate_hz`` on the ROS topic ``topic``
(``geometry_msgs/PoseArray`` in ``map``, one pose per human seen within
``stale_s``, in the order of their ids; best effort, as a sensor). The
TurtleBot draws each as the photograph of a person (:mod:`sarw_edge.sim.photo`).

Simulation only: a real robot has its own camera and no truth to read. It
runs as a process (``sarw-edge up``), beside the ``ros2-bridge`` on the same
ROS domain (``domain_id``: -1 takes ``ROS_DOMAIN_ID``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sarw_edge.errors import ConfigError
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.protocol.frames import HeadPose
from sarw_edge.ros2 import require_ros2


@dataclass(frozen=True)
class SimWorldRos2Params:
    topic: str = "sim/people"
    rate_hz: float = 15.0
    stale_s: float = 1.0
    domain_id: int = -1
    namespace: str = ""


class SimWorldRos2(Node[SimWorldRos2Params]):
    KIND = "sim-world-ros2"
    Params = SimWorldRos2Params
    USES = Uses(subscribes=("sim.human",))

    def start(self) -> None:
        p = self.params
        if self.ctx.simulated:
            raise ConfigError("sim-world-ros2 runs only as a process, not under lockstep", field="kind")
        if p.rate_hz <= 0:
            raise ConfigError(f"rate_hz: expected > 0, got {p.rate_hz}", field="rate_hz")
        if p.stale_s <= 0:
            raise ConfigError(f"stale_s: expected > 0, got {p.stale_s}", field="stale_s")
        if not p.topic:
            raise ConfigError("topic: expected a ROS topic name, got ''", field="topic")
        require_ros2("node kind sim-world-ros2")
        from geometry_msgs.msg import Pose as RosPose
        from geometry_msgs.msg import PoseArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from sarw_edge.ros2 import ros_name
        from sarw_edge.ros2.rosnode import RosSide

        self.ros: Any = RosSide(
            ros_name(self.node_id), p.namespace, p.domain_id, self.bus.inbox.post, lambda topic: None
        )
        self.pub = self.ros.publisher(
            PoseArray, p.topic, QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
        )
        self._msg_type, self._pose_type = PoseArray, RosPose
        #: human id -> (received, its head)
        self.heads: dict[str, tuple[float, HeadPose]] = {}
        self.subscribe(self.pattern("sim.human"), HeadPose, self.on_truth, latest=True)
        self.tick_hz = p.rate_hz

    def on_truth(self, key: str, frame: HeadPose) -> None:
        if frame.header.frame_id != "map":
            self.count("not_in_map")
            return
        self.heads[frame.human_id] = (self.clock.now(), frame)

    def tick(self, now: float) -> None:
        msg = self._msg_type()
        msg.header.frame_id = "map"
        sec = int(now)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, int((now - sec) * 1e9)
        for hid in sorted(self.heads):
            seen, head = self.heads[hid]
            if now - seen > self.params.stale_s:
                del self.heads[hid]
                continue
            pose = self._pose_type()
            (pose.position.x, pose.position.y, pose.position.z) = map(float, head.pose.position)
            (pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w) = map(
                float, head.pose.orientation
            )
            msg.poses.append(pose)
        self.pub.publish(msg)
        self.count("sent")

    def stop(self) -> None:
        ros = getattr(self, "ros", None)
        if ros is not None:
            ros.close()


NODE = SimWorldRos2
