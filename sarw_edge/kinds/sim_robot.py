"""``sim-robot``: a simulated TurtleBot2 with a Kinect v2, publishing what its
real drivers and localiser would.

* takes ``robot/<id>/cmd`` (:class:`RobotCommand`: a path or a twist) and
  moves a :class:`~sarw_edge.sim.base.DiffDriveBase` (0.7 m/s, 180 deg/s) at
  ``rate_hz``;
* ``robot/<id>/pose`` (RobotPose, ``T_map_base_link`` and body twist) at
  ``pose_hz``, as a localiser gives it (optional noise), and ``tf/<id>``: the
  dynamic ``map -> <id>/base_link`` and, once a second, the static
  ``<id>/base_link -> <id>/camera`` (``camera_mount``);
* a ray-cast RGB-D camera (:mod:`sarw_edge.sim.camera`) at ``camera_hz``
  (0: off) of ``camera_width`` x ``camera_height`` pixels: ``cloud``
  (PointCloud in ``<id>/camera``, the optical frame; ``camera_cloud: false``
  leaves it out), ``color`` (rgb8), ``depth`` (16UC1 mm, registered to
  colour), ``camera_info``. Every human it can see is drawn in it as a
  photograph of a real person (:mod:`sarw_edge.sim.photo`: upright at the
  head's place, turned with it, not drawn when facing more than
  ``photo_facing_deg`` away), so that a real ``human-detector`` on
  ``color`` finds them; ``camera_room_step`` casts the room's rays on every
  n-th pixel only (at 640 x 480, 4 makes a frame about 16 times cheaper and
  leaves the people sharp);
* the person detector on that camera at ``keypoints_hz`` (0: off):
  ``keypoints`` (BodyKeypoints, eyes/nose/neck in the camera frame, noise
  ``keypoint_noise_m``) for each human whose head it sees (in its field of
  view and range, not hidden by a real surface).

The humans it can see are those ``humans_from`` names, each a source of
heads in ``map``: ``sim``, the simulated humans' true heads
(``sim/human/*/truth``, the default); ``head``, a headset's own head pose
(``human/*/head``) when the headset's world is ``map`` (its ``frame_id``:
a browser's desktop world is taken as the room's), heads in any other world
counted as ``heads_not_in_map`` and left out; ``head_map``, a head moved
into ``map`` (``human/*/head_map``: the alignment's, or a gateway's). So a
person playing from a browser is seen, sighted and aligned as a simulated
human is. A human several sources report is taken from the first of
``sim``, ``head``, ``head_map`` that has reported them; a head from the bus
older than ``head_stale_s`` is no longer there (its headset left).

The base runs at the limits of the params (``max_linear``, ``max_angular_deg``,
``linear_accel``, ``angular_accel``, ``goal_tolerance``: the robot's traits,
:mod:`sarw_edge.sim.traits`). The published pose is what a localiser in a
prebuilt map gives: the truth plus a slowly varying error (an
Ornstein-Uhlenbeck process with standard deviation ``loc_error_m`` per axis and
``loc_yaw_deg``, correlation time ``loc_tau_s``). With ``avoid_bodies`` the
base never drives closer to another body than its clearance (the radii plus
``human_margin`` to a human, ``robot_margin`` to a robot): it slows so that it
can still stop short of a body ahead (a bumper and a costmap in one); the
humans' bodies are their true positions (``sim/human/*/truth``), the other
robots' their true ones (``sim/robot/*/truth``, RobotPose at ``pose_hz``,
which every simulated robot publishes). Under the lockstep driver,
``motion_log`` records ``(t, x, y, yaw, v, w)`` of the true base at every
step (the study reads it after the game); a node in its own process keeps no
log, which would grow for as long as it runs.

Every rate comes from the device file. With ``motion: bus`` the base is
someone else's (a ROS 2 robot through the ``ros2-bridge``): the node takes
the robot's pose from ``robot/<id>/pose``, moves nothing and publishes only
the simulated person detector's keypoints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sarw_edge.errors import ConfigError
from sarw_edge.geometry import matrix_from_pose_msg, matrix_from_yaw, pose_msg_from_matrix, transform_msg_from_matrix
from sarw_edge.geometry.camera import camera_mount
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.params import file_param
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    BodyKeypoints,
    CameraInfo,
    HeadPose,
    Image,
    PointCloud,
    RobotCommand,
    RobotPose,
    Transforms,
)
from sarw_edge.sim.base import BaseLimits, DiffDriveBase
from sarw_edge.sim.bodies import Body, free_run
from sarw_edge.sim.camera import CameraModel, detect_heads, render
from sarw_edge.vpt.raycast import make_caster
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.world import World


@dataclass(frozen=True)
class SimRobotParams:
    """``camera_mount``: ``[x, y, z, roll, pitch, yaw]`` of the camera body on
    the base (radians; pitch > 0 looks down). ``start``: ``[x, y, yaw_deg]``,
    empty for the scenario's."""

    robot_id: str = "r1"
    #: a built-in scenario by name, or a scenario file
    scenario: str = file_param("paper-1h1r", lambda v, p: load_scenario(v), names=True)
    rate_hz: float = 20.0
    pose_hz: float = 10.0
    camera_hz: float = 1.0
    keypoints_hz: float = 5.0
    camera_width: int = 64
    camera_height: int = 40
    camera_room_step: int = 1
    camera_cloud: bool = True
    photo_facing_deg: float = 60.0
    keypoint_noise_m: float = 0.02
    pose_noise_m: float = 0.0
    camera_mount: list[float] = field(default_factory=lambda: [0.10, 0.0, 0.45, 0.0, 0.0, 0.0])
    start: list[float] = field(default_factory=list)
    max_linear: float = 0.7
    max_angular_deg: float = 180.0
    linear_accel: float = 1.0
    angular_accel: float = 2.0
    goal_tolerance: float = 0.05
    loc_error_m: float = 0.0
    loc_yaw_deg: float = 0.0
    loc_tau_s: float = 2.0
    avoid_bodies: bool = False
    radius: float = 0.177
    human_radius: float = 0.25
    #: a human walks up to 1.6 m/s and is seen at 5 Hz: 0.32 m between sightings
    human_margin: float = 0.35
    #: another robot drives at most 0.7 m/s and reports at 5 Hz: 0.14 m
    robot_margin: float = 0.15
    #: "own": simulate the base and its sensors; "bus": only the detector, at the pose on the bus
    motion: str = "own"
    #: where the humans it sees come from: "sim", "head" (a headset whose world is map), "head_map"
    humans_from: list[str] = field(default_factory=lambda: ["sim"])
    #: a head from "head" or "head_map" this old (s) is no longer seen
    head_stale_s: float = 2.0


#: the sources of ``humans_from``, in the order a human several report is taken from
HUMAN_SOURCES = ("sim", "head", "head_map")


class SimRobot(Node[SimRobotParams]):
    KIND = "sim-robot"
    Params = SimRobotParams
    USES = Uses(
        publishes=(
            "robot.pose(robot_id)",
            "tf(source_id={robot_id})",
            "robot.keypoints(robot_id)",
            "robot.camera_info(robot_id)",
            "robot.cloud(robot_id)",
            "robot.color(robot_id)",
            "robot.depth(robot_id)",
            "sim.robot(robot_id)",
        ),
        subscribes=(
            "robot.cmd(robot_id)",
            "robot.pose(robot_id)",
            "sim.human",
            "sim.robot",
            "human.head",
            "human.head_map",
        ),
    )

    def start(self) -> None:
        p = self.params
        if p.rate_hz <= 0:
            raise ConfigError(f"rate_hz: expected > 0, got {p.rate_hz}", field="rate_hz")
        if len(p.camera_mount) != 6:
            raise ConfigError(f"camera_mount: expected 6 numbers, got {p.camera_mount}", field="camera_mount")
        if p.motion not in ("own", "bus"):
            raise ConfigError(f"motion: expected 'own' or 'bus', got {p.motion!r}", field="motion")
        for src in p.humans_from:
            if src not in HUMAN_SOURCES:
                raise ConfigError(
                    f"humans_from: expected some of {', '.join(HUMAN_SOURCES)}, got {src!r}", field="humans_from"
                )
        if p.head_stale_s <= 0:
            raise ConfigError(f"head_stale_s: expected > 0, got {p.head_stale_s}", field="head_stale_s")
        self.world = World.build(load_scenario(p.scenario))
        if p.start:
            if len(p.start) != 3:
                raise ConfigError(f"start: expected [x, y, yaw_deg], got {p.start}", field="start")
            x, y, yaw = p.start
        else:
            spec = next((r for r in self.world.scenario.robots if r.id == p.robot_id), None)
            if spec is None:
                raise ConfigError(
                    f"robot_id: {p.robot_id!r} is not a robot of scenario {p.scenario!r}", field="robot_id"
                )
            x, y, yaw = spec.start[0], spec.start[1], spec.yaw_deg
        if p.loc_tau_s <= 0:
            raise ConfigError(f"loc_tau_s: expected > 0, got {p.loc_tau_s}", field="loc_tau_s")
        limits = BaseLimits(
            max_linear=p.max_linear,
            max_angular=math.radians(p.max_angular_deg),
            linear_accel=p.linear_accel,
            angular_accel=p.angular_accel,
            radius=p.radius,
            goal_tolerance=p.goal_tolerance,
        )
        self.base = DiffDriveBase(x, y, math.radians(yaw), limits)
        m = p.camera_mount
        self.T_base_cam = camera_mount(m[:3], m[3], m[4], m[5])
        self.camera = CameraModel(p.camera_width, p.camera_height)
        step = p.camera_room_step
        if step < 1 or p.camera_width % step or p.camera_height % step:
            raise ConfigError(
                f"camera_room_step: expected a divisor of camera_width and camera_height, got {step}",
                field="camera_room_step",
            )
        if not 0.0 <= p.photo_facing_deg <= 180.0:
            raise ConfigError(f"photo_facing_deg: expected 0-180, got {p.photo_facing_deg}", field="photo_facing_deg")
        mesh = self.world.room_mesh
        self.caster = make_caster(mesh.vertices, mesh.faces)
        #: the simulated humans' true heads (T_map_head)
        self.heads: dict[str, np.ndarray] = {}
        #: heads the bus tells of: (source, human id) -> (received, T_map_head)
        self.told: dict[tuple[str, str], tuple[float, np.ndarray]] = {}
        self._bus_ranks = [s for s in HUMAN_SOURCES[1:] if s in p.humans_from]
        self.cam_frame = f"{p.robot_id}/camera"
        self.base_frame = f"{p.robot_id}/base_link"
        now = self.clock.now()
        self._due = {"pose": now, "camera": now, "keypoints": now, "static": now}
        self._last = now
        self.trace: list[tuple[float, float, float]] = []
        self.motion_log: list[tuple[float, float, float, float, float, float]] = []
        self.loc_err = np.zeros(3)  # x, y, yaw of the localiser's error
        self.others: dict[str, tuple[float, float]] = {}
        self.bus_pose: np.ndarray | None = None
        if p.motion == "bus":
            self.subscribe(self.key("robot.pose", robot_id=p.robot_id), RobotPose, self.on_pose, latest=True)
        else:
            self.subscribe(self.key("robot.cmd", robot_id=p.robot_id), RobotCommand, self.on_cmd)
        if "sim" in p.humans_from:
            self.subscribe(self.pattern("sim.human"), HeadPose, self.on_head)
        if "head" in p.humans_from:
            self.subscribe(self.pattern("human.head"), HeadPose, self.on_headset, latest=True)
        if "head_map" in p.humans_from:
            self.subscribe(self.pattern("human.head_map"), HeadPose, self.on_head_map, latest=True)
        if p.avoid_bodies:
            self.subscribe(self.pattern("sim.robot"), RobotPose, self.on_other, latest=True)
        self.tick_hz = p.rate_hz

    def on_cmd(self, key: str, cmd: RobotCommand) -> None:
        if cmd.path:
            self.base.follow([(float(q[0]), float(q[1])) for q in cmd.path], cmd.max_speed)
        else:
            self.base.drive(cmd.linear, cmd.angular)
        self.count("commands")

    def on_pose(self, key: str, frame: RobotPose) -> None:
        self.bus_pose = matrix_from_pose_msg(frame.pose)

    def on_head(self, key: str, frame: HeadPose) -> None:
        self.heads[frame.human_id] = matrix_from_pose_msg(frame.pose)

    def on_headset(self, key: str, frame: HeadPose) -> None:
        if frame.header.frame_id != "map":
            self.count("heads_not_in_map")
            return
        self._told("head", key, frame)

    def on_head_map(self, key: str, frame: HeadPose) -> None:
        self._told("head_map", key, frame)

    def _told(self, source: str, key: str, frame: HeadPose) -> None:
        hid = frame.human_id or keys.parse(key).ids.get("human_id", "")
        self.told[(source, hid)] = (self.clock.now(), matrix_from_pose_msg(frame.pose))

    def humans(self, now: float) -> dict[str, np.ndarray]:
        """Every human to look for: id -> T_map_head, by the precedence of
        :data:`HUMAN_SOURCES` (the simulated ones as they are)."""
        if not self._bus_ranks:
            return self.heads
        out = dict(self.heads)
        stale = self.params.head_stale_s
        for src in self._bus_ranks:
            for (s, hid), (t, T) in list(self.told.items()):
                if s != src:
                    continue
                if now - t > stale:
                    del self.told[(s, hid)]
                elif hid not in out:
                    out[hid] = T
        return out

    def on_other(self, key: str, frame: RobotPose) -> None:
        if frame.robot_id != self.params.robot_id:
            self.others[frame.robot_id] = (frame.pose.position[0], frame.pose.position[1])

    def bodies(self) -> list[Body]:
        p = self.params
        out = [
            Body(hid, float(T[0, 3]), float(T[1, 3]), p.radius + p.human_radius + p.human_margin)
            for hid, T in self.humans(self.clock.now()).items()
        ]
        out += [Body(rid, x, y, 2 * p.radius + p.robot_margin) for rid, (x, y) in self.others.items()]
        return out

    def _cap_speed(self) -> None:
        """Slow so as to stop short of the nearest body ahead (within the accel limit)."""
        b = self.base
        heading = b.yaw if b.v >= 0 else b.yaw + math.pi
        run = free_run(b.x, b.y, heading, self.bodies())
        b.speed_cap = math.sqrt(2.0 * b.limits.linear_accel * run) if math.isfinite(run) else math.inf

    def _localise(self, dt: float) -> None:
        """Advance the localiser's error (Ornstein-Uhlenbeck, stationary std as params)."""
        p = self.params
        if dt <= 0 or (p.loc_error_m <= 0 and p.loc_yaw_deg <= 0):
            return
        a = math.exp(-dt / p.loc_tau_s)
        sd = np.array([p.loc_error_m, p.loc_error_m, math.radians(p.loc_yaw_deg)])
        self.loc_err = a * self.loc_err + sd * math.sqrt(1.0 - a * a) * self.rng.standard_normal(3)

    def T_map_base(self) -> np.ndarray:
        b = self.base
        return matrix_from_yaw(b.yaw, (b.x, b.y, 0.0))

    def _every(self, name: str, hz: float, now: float) -> bool:
        if hz <= 0 or now + 1e-9 < self._due[name]:
            return False
        self._due[name] = max(self._due[name] + 1.0 / hz, now)
        return True

    def tick(self, now: float) -> None:
        p = self.params
        if p.motion == "bus":
            if self.bus_pose is not None:
                self._detect(now, self.bus_pose @ self.T_base_cam)
            return
        dt = now - self._last
        if p.avoid_bodies:
            self._cap_speed()
        self.base.step(dt)
        self._localise(dt)
        self._last = now
        b = self.base
        if self.ctx.simulated:
            self.motion_log.append((now, b.x, b.y, b.yaw, b.v, b.w))
        T = self.T_map_base()
        rid = p.robot_id
        if self._every("pose", p.pose_hz, now):
            Tm = T.copy()
            if p.loc_error_m > 0 or p.loc_yaw_deg > 0:
                e = self.loc_err
                Tm = matrix_from_yaw(b.yaw + float(e[2]), (b.x + float(e[0]), b.y + float(e[1]), 0.0))
            if p.pose_noise_m > 0:
                Tm[:2, 3] += self.rng.normal(0.0, p.pose_noise_m, 2)
            self.trace.append((now, self.base.x, self.base.y))
            self.publish(
                self.key("sim.robot", robot_id=rid),
                RobotPose(
                    self.header("map", stamp=now, stream="truth"),
                    rid,
                    pose_msg_from_matrix(T),
                    (b.v, 0.0, 0.0),
                    (0.0, 0.0, b.w),
                ),
            )
            self.publish(
                self.key("robot.pose", robot_id=rid),
                RobotPose(
                    self.header("map", stamp=now, stream="pose"),
                    rid,
                    pose_msg_from_matrix(Tm),
                    (b.v, 0.0, 0.0),
                    (0.0, 0.0, b.w),
                ),
            )
            self.publish(
                self.key("tf", source_id=rid),
                Transforms(
                    self.header("map", stamp=now, stream="tf"),
                    [transform_msg_from_matrix("map", self.base_frame, now, Tm)],
                ),
            )
        if self._every("static", 1.0, now):
            self.publish(
                self.key("tf", source_id=rid),
                Transforms(
                    self.header(self.base_frame, stamp=now, stream="tf"),
                    [transform_msg_from_matrix(self.base_frame, self.cam_frame, now, self.T_base_cam)],
                    static=True,
                ),
            )
        T_map_cam = T @ self.T_base_cam
        if self._every("camera", p.camera_hz, now):
            self._publish_camera(now, T_map_cam)
        self._detect(now, T_map_cam)

    def _detect(self, now: float, T_map_cam: np.ndarray) -> None:
        p = self.params
        rid = p.robot_id
        if not self._every("keypoints", p.keypoints_hz, now):
            return
        heads = self.humans(now)
        if heads:
            dets = detect_heads(self.caster, self.camera, T_map_cam, heads, self.rng, p.keypoint_noise_m)
            self.publish(
                self.key("robot.keypoints", robot_id=rid),
                BodyKeypoints(self.header(self.cam_frame, stamp=now, stream="keypoints"), rid, dets),
            )
            self.count("sightings", len(dets))

    def _publish_camera(self, now: float, T_map_cam: np.ndarray) -> None:
        rid = self.params.robot_id
        cam = self.camera
        p = self.params
        fr = render(
            self.caster,
            cam,
            T_map_cam,
            self.world.scenario.room.height,
            people=self.humans(now),
            room_step=p.camera_room_step,
            max_facing_deg=p.photo_facing_deg,
        )
        h = self.header(self.cam_frame, stamp=now, stream="camera")
        self.publish(
            self.key("robot.camera_info", robot_id=rid),
            CameraInfo(h, rid, cam.width, cam.height, cam.fx, cam.fx, cam.cx, cam.cy, []),
        )
        if p.camera_cloud:
            self.publish(self.key("robot.cloud", robot_id=rid), PointCloud(h, rid, fr.points, fr.colors))
        self.publish(self.key("robot.color", robot_id=rid), Image(h, rid, "rgb8", fr.rgb))
        self.publish(self.key("robot.depth", robot_id=rid), Image(h, rid, "16UC1", fr.depth_mm))
        self.count("frames")


NODE = SimRobot
