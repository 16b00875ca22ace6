"""``ros2-bridge``: a robot on a ROS 2 stack joins the shared workspace.

One rclpy node (its own context, domain ``domain_id``, in this node's own
process) beside the sarw node. Topics and QoS come from the device file
(:class:`~sarw_edge.ros2.params.Topics`, :class:`~sarw_edge.ros2.params.QosParams`);
every conversion is a pure function of :mod:`sarw_edge.ros2.convert`.

In (ROS -> sarw, for the robot ``robot_id``):

* ``sensor_msgs/Image`` colour (rgb8, bgr8; mono8 as grey rgb8) -> ``robot.color``,
  ``CompressedImage`` (jpeg, png) -> ``robot.color``, depth (16UC1 mm,
  32FC1 m) -> ``robot.depth``, ``CameraInfo`` -> ``robot.camera_info``,
  ``PointCloud2`` (any layout with x, y, z; packed rgb) -> ``robot.cloud``,
  all in the frame ``<robot_id>/camera`` (the optical frame; its pose on the
  base is ``camera_mount``, published as the static ``tf/<robot_id>``);
* ``nav_msgs/Odometry`` and a localiser's ``PoseWithCovarianceStamped``
  (AMCL, RTAB-Map) or ``PoseStamped`` -> ``robot.pose`` and the dynamic
  ``tf/<robot_id>`` (``map -> <robot_id>/base_link``: the localisation
  corrected by odometry in between, :mod:`sarw_edge.ros2.fusion`);
* ``nav_msgs/OccupancyGrid`` -> ``robot.map`` (the robot agent plans on it
  with ``map_source: topic``), sent again every ``map_republish_s``.

Out (sarw -> ROS): ``robot.cloud_aug`` as PointCloud2 (x, y, z, rgb and a
``hologram`` label: 0 real, ``i`` the hologram numbered ``i`` on
``cloud_labels``, a latched JSON String), ``robot.color_aug`` as Image, each
human's head as PoseStamped on ``<humans>/face_<id>``; ``robot.cmd`` to the
base (``base``: goal_pose or cmd_vel, :mod:`sarw_edge.ros2.base`) and its
progress as ``robot.goal_status``.

Bad input (an image whose size disagrees with its step, a cloud without
x/y/z, a NaN pose, a map of the wrong length, a skewed stamp) is refused,
counted per cause in the health frame's ``rejected``, logged once per
cause; the bridge goes on.
"""

from __future__ import annotations

from typing import Any

from sarw_edge.errors import ConfigError
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.ros2 import require_ros2
from sarw_edge.ros2.params import Ros2BridgeParams


class Ros2Bridge(Node[Ros2BridgeParams]):
    KIND = "ros2-bridge"
    Params = Ros2BridgeParams
    USES = Uses(
        publishes=(
            "robot.color(robot_id)",
            "robot.depth(robot_id)",
            "robot.camera_info(robot_id)",
            "robot.cloud(robot_id)",
            "robot.pose(robot_id)",
            "tf(source_id={robot_id})",
            "robot.map(robot_id)",
            "robot.goal_status(robot_id)",
        ),
        subscribes=(
            "robot.cmd(robot_id)",
            "robot.cloud_aug(robot_id)",
            "robot.color_aug(robot_id)",
            "human.head_map",
            "holograms.state",
            "hologram.state",
            "human.vpt.regions",
            "human.vpt.objects",
        ),
        queries=("coord.snapshot", "model"),
        watches=("coord.epoch",),
    )

    def start(self) -> None:
        if self.ctx.simulated:
            raise ConfigError(
                "ros2-bridge runs only as a process (sarw-edge up / node), not under lockstep", field="kind"
            )
        require_ros2("node kind ros2-bridge")
        from sarw_edge.ros2.bridge import Bridge

        if self.params.control_hz <= 0:
            raise ConfigError(f"control_hz: expected > 0, got {self.params.control_hz}", field="control_hz")
        self.bridge: Any = Bridge(self)
        self.tick_hz = self.params.control_hz

    def tick(self, now: float) -> None:
        self.bridge.tick(now)

    def stop(self) -> None:
        bridge = getattr(self, "bridge", None)
        if bridge is not None:
            bridge.close()


NODE = Ros2Bridge
