"""The ``ros2-bridge`` node's parameters (no ROS import: ``sarw-edge check``
validates a device file without ROS 2 installed)."""

from __future__ import annotations

from dataclasses import dataclass, field

from sarw_edge.planning.follow import FollowParams


@dataclass(frozen=True)
class Topics:
    """ROS topic of each role (relative names take the bridge's ``namespace``;
    an empty string turns the role off). Defaults: a Nav2 robot with a
    RealSense-style RGB-D driver and AMCL."""

    # in
    color: str = "camera/color/image_raw"
    color_compressed: str = ""
    depth: str = "camera/aligned_depth_to_color/image_raw"
    camera_info: str = "camera/color/camera_info"
    cloud: str = "camera/depth/color/points"
    odom: str = "odom"
    localisation: str = "amcl_pose"
    pose: str = ""
    map: str = "map"
    # out: the base
    goal: str = "goal_pose"
    cmd_vel: str = "cmd_vel"
    # out: the shared workspace
    cloud_aug: str = "sarw/cloud_aug"
    image_aug: str = "sarw/image_aug"
    cloud_labels: str = "sarw/cloud_labels"
    holograms: str = "sarw/holograms"
    #: each human's head on ``<humans>/face_<id>``, region floor map on ``<humans>/face_<id>/regions``
    humans: str = "sarw/humans"
    costs: str = "sarw/costs"


@dataclass(frozen=True)
class QosSpec:
    """One QoS profile: ``reliability`` reliable | best_effort, ``durability``
    volatile | transient_local, ``depth`` (keep last)."""

    reliability: str = "reliable"
    durability: str = "volatile"
    depth: int = 10


@dataclass(frozen=True)
class QosParams:
    """QoS per class of topic. Subscriptions to sensors are best effort
    (they match reliable and best-effort drivers alike); the map is
    transient-local (map_server latches it); what the bridge publishes is
    reliable (RViz's default) and, for the workspace's state, transient-local."""

    sensor: QosSpec = field(default_factory=lambda: QosSpec("best_effort", "volatile", 5))
    state: QosSpec = field(default_factory=lambda: QosSpec("best_effort", "volatile", 10))
    map: QosSpec = field(default_factory=lambda: QosSpec("reliable", "transient_local", 1))
    command: QosSpec = field(default_factory=lambda: QosSpec("reliable", "volatile", 10))
    sensor_out: QosSpec = field(default_factory=lambda: QosSpec("reliable", "volatile", 5))
    scene_out: QosSpec = field(default_factory=lambda: QosSpec("reliable", "transient_local", 1))


@dataclass(frozen=True)
class Frames:
    """Frame ids on the ROS side. ``camera``: empty takes the sensors' own
    (the cloud's and image's ``header.frame_id``)."""

    map: str = "map"
    base: str = "base_link"
    camera: str = ""


@dataclass(frozen=True)
class Ros2BridgeParams:
    """See :mod:`sarw_edge.kinds.ros2_bridge`."""

    robot_id: str = "r1"
    #: -1: ROS_DOMAIN_ID from the environment (0 when unset)
    domain_id: int = -1
    #: the rclpy node's name (empty: the sarw node id, with '-' as '_') and namespace
    node_name: str = ""
    namespace: str = ""
    topics: Topics = field(default_factory=Topics)
    qos: QosParams = field(default_factory=QosParams)
    frames: Frames = field(default_factory=Frames)
    #: ``[x, y, z, roll, pitch, yaw]`` of the camera body on the base (m, rad), as TF would give it
    camera_mount: list[float] = field(default_factory=lambda: [0.10, 0.0, 0.45, 0.0, 0.0, 0.0])
    #: how the robot agent's commands reach the base: goal_pose (Nav2) | cmd_vel (no navigation stack) | none
    base: str = "goal_pose"
    control_hz: float = 10.0
    follow: FollowParams = field(default_factory=FollowParams)
    #: a goal whose distance does not shrink by min_progress_m in stall_s is reported and sent again
    stall_s: float = 8.0
    min_progress_m: float = 0.1
    reached_m: float = 0.2
    #: ros | offset | receipt (see sarw_edge.ros2.stamps)
    stamps: str = "ros"
    max_skew_s: float = 5.0
    #: the map is sent on the bus again this often (zenoh keeps no latched samples)
    map_republish_s: float = 2.0
    #: holograms, heads, regions and costs to ROS at this rate (0: off)
    scene_hz: float = 2.0
