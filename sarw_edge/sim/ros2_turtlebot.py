"""A simulated TurtleBot2 with a Kinect, as a plain ROS 2 robot (rclpy only).

``python -m sarw_edge.sim.ros2_turtlebot --scenario paper-1h1r --robot r1``

It exposes the simulated robot as a real one's drivers would, and knows
nothing of sarw-edge's nodes or bus: it imports only the pure simulation
pieces (the scenario's room, the Kobuki base model, the ray-cast RGB-D
camera, A* for its stand-in navigator) and builds its ROS messages itself.

Published (QoS as the real drivers: sensors best effort, the map
transient-local):

* ``odom`` (nav_msgs/Odometry, ``odom -> base_footprint``, odom starting at
  the robot's start pose) at ``--odom-hz``;
* ``amcl_pose`` (PoseWithCovarianceStamped in ``map``) at ``--loc-hz``, as
  a localiser in a prebuilt map (noise ``--loc-noise``);
* ``map`` (OccupancyGrid, 5 cm cells) once, latched;
* ``camera/color/image_raw`` (rgb8), ``camera/aligned_depth_to_color/image_raw``
  (16UC1 mm), ``camera/color/camera_info``, ``camera/depth/color/points``
  (PointCloud2 x y z rgb with padding, as the RealSense driver lays it out;
  ``--no-cloud`` leaves it out), frame ``camera_color_optical_frame``, at
  ``--camera-hz``, ``--width`` x ``--height`` pixels (``--room-step``: the
  room's rays on every n-th pixel only, :func:`sarw_edge.sim.camera.render`).

The people in its room come from the simulation: ``--people-topic``
(``sim/people``, geometry_msgs/PoseArray of the humans' true heads in
``map``, as the ``sim-world-ros2`` node publishes them; a message older than
one second is forgotten). The camera draws each as the photograph of a
person (:mod:`sarw_edge.sim.photo`), so a real detector finds them.

Taken: ``goal_pose`` (PoseStamped: a stand-in for Nav2, A* on its own map
then a path-following base) and ``cmd_vel`` (Twist, the base stops when
commands stop for 0.5 s).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseArray, PoseStamped, PoseWithCovarianceStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from std_msgs.msg import Header

from sarw_edge.errors import SarwError
from sarw_edge.geometry import camera_mount, matrix_from_pose, matrix_from_yaw, pose_from_matrix
from sarw_edge.planning import OccupancyGrid as Grid
from sarw_edge.planning.astar import AStarPlanner
from sarw_edge.sim.base import BaseLimits, DiffDriveBase
from sarw_edge.sim.camera import CameraModel, render
from sarw_edge.vpt.raycast import make_caster
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.world import World

CAMERA_FRAME = "camera_color_optical_frame"
CMD_TIMEOUT_S = 0.5
#: the people of a PoseArray this old (s) are no longer there
PEOPLE_STALE_S = 1.0


def _header(stamp: float, frame_id: str) -> Header:
    h = Header(frame_id=frame_id)
    h.stamp.sec = int(stamp)
    h.stamp.nanosec = int((stamp - int(stamp)) * 1e9)
    return h


def _pose(msg: Any, T: np.ndarray) -> None:
    p, q = pose_from_matrix(T)
    msg.position.x, msg.position.y, msg.position.z = (float(v) for v in p)
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = (float(v) for v in q)


class TurtleBot:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.world = World.build(load_scenario(args.scenario))
        spec = next((r for r in self.world.scenario.robots if r.id == args.robot), None)
        if spec is None:
            raise SystemExit(f"error: robot {args.robot!r} is not in scenario {args.scenario!r}")
        self.base = DiffDriveBase(spec.start[0], spec.start[1], math.radians(spec.yaw_deg), BaseLimits())
        self.T_map_odom = matrix_from_yaw(self.base.yaw, (self.base.x, self.base.y, 0.0))
        m = args.mount
        self.T_base_cam = camera_mount(m[:3], m[3], m[4], m[5])
        self.camera = CameraModel(args.width, args.height)
        mesh = self.world.room_mesh
        self.caster = make_caster(mesh.vertices, mesh.faces)
        raw = Grid.from_mesh(self.world.bounds, 0.05, mesh.vertices, mesh.faces, (0.05, 0.6))
        self.grid = raw.union(Grid.from_boxes(self.world.bounds, 0.05, self.world.footprints()))
        self.nav_grid = self.grid.inflate(0.2)
        self.planner = AStarPlanner()
        self.rng = np.random.default_rng(args.seed)
        self.last_cmd = -math.inf

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(args.name, namespace=args.namespace or None, context=self.ctx)
        sensor = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        n = self.node
        self.pub_odom = n.create_publisher(Odometry, "odom", reliable)
        self.pub_loc = n.create_publisher(PoseWithCovarianceStamped, "amcl_pose", reliable)
        self.pub_map = n.create_publisher(OccupancyGrid, "map", latched)
        self.pub_color = n.create_publisher(Image, "camera/color/image_raw", sensor)
        self.pub_depth = n.create_publisher(Image, "camera/aligned_depth_to_color/image_raw", sensor)
        self.pub_info = n.create_publisher(CameraInfo, "camera/color/camera_info", sensor)
        self.pub_cloud = n.create_publisher(PointCloud2, "camera/depth/color/points", sensor)
        n.create_subscription(PoseStamped, "goal_pose", self.on_goal, reliable)
        n.create_subscription(Twist, "cmd_vel", self.on_twist, reliable)
        #: (received, the true heads T_map_head) of the latest ``--people-topic`` message
        self.people: tuple[float, list[np.ndarray]] = (-math.inf, [])
        if args.people_topic:
            n.create_subscription(PoseArray, args.people_topic, self.on_people, sensor)
        self.goals = 0
        self.twists = 0

    # ------------------------------------------------------------------ commands

    def on_goal(self, msg: PoseStamped) -> None:
        self.goals += 1
        goal = (msg.pose.position.x, msg.pose.position.y)
        start = (self.base.x, self.base.y)
        if math.dist(goal, start) < 0.05:
            self.base.follow([])
            return
        try:
            path = self.planner.plan(self.nav_grid, start, goal)
            self.base.follow([(float(x), float(y)) for x, y in path.waypoints[1:]] or [goal])
        except Exception as err:  # a navigator that cannot plan keeps still and says so
            self.node.get_logger().warning(f"goal ({goal[0]:.2f}, {goal[1]:.2f}): no path: {err}")
            self.base.follow([goal])

    def on_twist(self, msg: Twist) -> None:
        self.twists += 1
        self.last_cmd = time.time()
        self.base.drive(msg.linear.x, msg.angular.z)

    # ------------------------------------------------------------------ sensors

    def publish_map(self) -> None:
        g = self.grid
        msg = OccupancyGrid()
        msg.header = _header(time.time(), "map")
        msg.info.resolution = float(g.resolution)
        msg.info.width, msg.info.height = g.shape[0], g.shape[1]
        msg.info.origin.position.x, msg.info.origin.position.y = float(g.origin[0]), float(g.origin[1])
        msg.info.origin.orientation.w = 1.0
        # ROS rows run along y: data[j * width + i] is cell (i, j)
        msg.data = np.where(g.occupied.T, 100, 0).astype(np.int8).tobytes()
        self.pub_map.publish(msg)

    def T_map_base(self) -> np.ndarray:
        return matrix_from_yaw(self.base.yaw, (self.base.x, self.base.y, 0.0))

    def publish_pose(self, now: float) -> None:
        T = self.T_map_base()
        odom = Odometry()
        odom.header = _header(now, "odom")
        odom.child_frame_id = "base_footprint"
        _pose(odom.pose.pose, np.linalg.inv(self.T_map_odom) @ T)
        odom.twist.twist.linear.x = float(self.base.v)
        odom.twist.twist.angular.z = float(self.base.w)
        self.pub_odom.publish(odom)

    def publish_localisation(self, now: float) -> None:
        T = self.T_map_base()
        if self.args.loc_noise > 0:
            T[:2, 3] += self.rng.normal(0.0, self.args.loc_noise, 2)
        loc = PoseWithCovarianceStamped()
        loc.header = _header(now, "map")
        _pose(loc.pose.pose, T)
        cov = np.zeros(36)
        cov[0] = cov[7] = max(self.args.loc_noise, 0.01) ** 2
        cov[35] = 0.01
        loc.pose.covariance = cov.tolist()
        self.pub_loc.publish(loc)

    def on_people(self, msg: PoseArray) -> None:
        heads = []
        for p in msg.poses:
            q = (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w)
            t = (p.position.x, p.position.y, p.position.z)
            if not (all(map(math.isfinite, q + t)) and abs(sum(c * c for c in q) - 1.0) < 1e-3):
                continue  # not a pose: dropped
            heads.append(matrix_from_pose(t, q))
        self.people = (time.time(), heads)

    def publish_camera(self, now: float) -> None:
        cam = self.camera
        seen, heads = self.people
        people = {f"p{i}": T for i, T in enumerate(heads)} if now - seen <= PEOPLE_STALE_S else None
        fr = render(
            self.caster,
            cam,
            self.T_map_base() @ self.T_base_cam,
            self.world.scenario.room.height,
            people=people,
            room_step=self.args.room_step,
        )
        h = _header(now, CAMERA_FRAME)
        info = CameraInfo(header=h, width=cam.width, height=cam.height, distortion_model="plumb_bob")
        info.k = [cam.fx, 0.0, cam.cx, 0.0, cam.fx, cam.cy, 0.0, 0.0, 1.0]
        info.d = [0.0] * 5
        info.p = [cam.fx, 0.0, cam.cx, 0.0, 0.0, cam.fx, cam.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
        self.pub_info.publish(info)
        w, hh = cam.width, cam.height
        self.pub_color.publish(
            Image(
                header=h, height=hh, width=w, encoding="rgb8", step=3 * w, data=np.ascontiguousarray(fr.rgb).tobytes()
            )
        )
        self.pub_depth.publish(
            Image(header=h, height=hh, width=w, encoding="16UC1", step=2 * w, data=fr.depth_mm.astype("<u2").tobytes())
        )
        if self.args.no_cloud:
            return
        # the RealSense layout: x y z, a 4-byte gap, rgb packed in a float32, 32 bytes a point
        n = len(fr.points)
        rec = np.zeros(
            n,
            np.dtype({"names": ["xyz", "rgb"], "formats": [("<f4", (3,)), "<u4"], "offsets": [0, 16], "itemsize": 32}),
        )
        rec["xyz"] = fr.points
        c = fr.colors.astype(np.uint32)
        rec["rgb"] = (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]
        fields = [
            PointField(name="x", offset=0, datatype=PointField.FLOAT32, count=1),
            PointField(name="y", offset=4, datatype=PointField.FLOAT32, count=1),
            PointField(name="z", offset=8, datatype=PointField.FLOAT32, count=1),
            PointField(name="rgb", offset=16, datatype=PointField.FLOAT32, count=1),
        ]
        self.pub_cloud.publish(
            PointCloud2(
                header=h,
                height=1,
                width=n,
                fields=fields,
                is_bigendian=False,
                point_step=32,
                row_step=32 * n,
                data=rec.tobytes(),
                is_dense=True,
            )
        )

    # ------------------------------------------------------------------ loop

    def run(self) -> int:
        stop = {"now": False}

        def on_signal(signum: int, _frame: object) -> None:
            stop["now"] = True

        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
        parent = os.getppid()
        ex = SingleThreadedExecutor(context=self.ctx)
        ex.add_node(self.node)
        a = self.args
        period = 1.0 / a.rate
        due = {"odom": 0.0, "loc": 0.0, "camera": 0.0}
        last = time.time()
        self.publish_map()
        log = self.node.get_logger()
        log.info(f"turtlebot {a.robot} in {a.scenario} at ({self.base.x:.2f}, {self.base.y:.2f})")
        while not stop["now"] and self.ctx.ok() and os.getppid() == parent:
            now = time.time()
            if self.base.twist != (0.0, 0.0) and now - self.last_cmd > CMD_TIMEOUT_S:
                self.base.drive(0.0, 0.0)
            self.base.step(now - last)
            last = now
            for name, hz, fn in (
                ("odom", a.odom_hz, self.publish_pose),
                ("loc", a.loc_hz, self.publish_localisation),
                ("camera", a.camera_hz, self.publish_camera),
            ):
                if hz > 0 and now >= due[name]:
                    fn(now)
                    due[name] = max(due[name] + 1.0 / hz, now)
            ex.spin_once(timeout_sec=max(0.0, period - (time.time() - now)))
        log.info(f"stopping: {self.goals} goals, {self.twists} twists taken, odometer {self.base.odometer:.2f} m")
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)
        return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sarw_edge.sim.ros2_turtlebot", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-1h1r")
    ap.add_argument("--robot", default="r1")
    ap.add_argument("--name", default="turtlebot")
    ap.add_argument("--namespace", default="")
    ap.add_argument("--rate", type=float, default=50.0, help="simulation steps per second")
    ap.add_argument("--odom-hz", type=float, default=20.0)
    ap.add_argument("--loc-hz", type=float, default=5.0)
    ap.add_argument("--loc-noise", type=float, default=0.0, help="localisation noise, m (sigma)")
    ap.add_argument("--camera-hz", type=float, default=2.0)
    ap.add_argument("--width", type=int, default=64)
    ap.add_argument("--height", type=int, default=40)
    ap.add_argument("--room-step", type=int, default=1, help="cast the room's rays on every n-th pixel")
    ap.add_argument("--no-cloud", action="store_true", help="publish no point cloud")
    ap.add_argument("--people-topic", default="sim/people", help="the people in the room (PoseArray; '': none)")
    ap.add_argument("--mount", type=float, nargs=6, default=[0.10, 0.0, 0.50, 0.0, -0.2, 0.0], metavar="X")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.rate <= 0:
        print("error: --rate: expected > 0", file=sys.stderr)
        return 2
    if args.room_step < 1 or args.width % args.room_step or args.height % args.room_step:
        print("error: --room-step: expected a divisor of --width and --height", file=sys.stderr)
        return 2
    try:
        bot = TurtleBot(args)
    except SarwError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return bot.run()


if __name__ == "__main__":
    sys.exit(main())
