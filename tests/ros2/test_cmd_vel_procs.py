"""A base with no navigation stack: the bridge in cmd_vel mode follows the
agent's path with its pure-pursuit controller, driving the simulated ROS 2
TurtleBot (a separate rclpy process) to the goal, the pose coming back from
its odometry and localisation."""

from __future__ import annotations

import math
import sys

import pytest

from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import GoalState, GoalStatus, Header, RobotCommand, RobotPose
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.world import World
from sarw_testkit.procs import kill_all, process_log, stop_process, wait_for
from tests.ros2.netns import bridge_command, netns, netns_available, ros2_available, router_with_socket

pytestmark = pytest.mark.skipif(
    not (netns_available() and ros2_available()), reason="needs the ros2 extra and unshare/nsenter"
)

WS = "cv"


def test_cmd_vel_drives_the_simulated_base_to_the_goal() -> None:
    with router_with_socket(WS) as (_port, sock, bus), netns() as ns:
        bot = ns.spawn([sys.executable, "-m", "sarw_edge.sim.ros2_turtlebot", "--camera-hz", "0"], "turtlebot")
        params = {"robot_id": "r1", "base": "cmd_vel", "control_hz": 20.0, "topics": {"map": ""}}
        bridge = ns.spawn(bridge_command("ros", sock, params, WS), "bridge")
        poses: list[RobotPose] = []
        status: list[GoalStatus] = []
        bus.subscribe(keys.key(WS, "robot.pose", robot_id="r1"), lambda k, f: poses.append(f))
        bus.subscribe(keys.key(WS, "robot.goal_status", robot_id="r1"), lambda k, f: status.append(f))
        try:
            assert wait_for(lambda: bool(poses), 60, drain=bus), process_log(bridge) + process_log(bot)
            x0, y0 = poses[-1].pose.position[:2]
            world = World.build(load_scenario("paper-1h1r"))
            grid = world.walk_grid(0.25, 0.05)
            # a free spot about 1 m away with a free straight line to it
            cells = grid.free_cells_within(x0, y0, 1.2)
            far = [tuple(c) for c in cells if math.dist(c, (x0, y0)) > 0.8 and grid.segment_free((x0, y0), c)]
            assert far, (x0, y0)
            goal = (float(far[0][0]), float(far[0][1]))
            mid = ((x0 + goal[0]) / 2, (y0 + goal[1]) / 2)
            cmd = RobotCommand(Header(frame_id="map"), "r1", [(*mid, 0.0), (*goal, 0.0)], 0.4, goal_id="g1")
            bus.publish(keys.key(WS, "robot.cmd", robot_id="r1"), cmd)

            def arrived() -> bool:
                return any(s.state is GoalState.REACHED and s.goal_id == "g1" for s in status)

            assert wait_for(arrived, 60, drain=bus), process_log(bridge)[-2000:] + process_log(bot)[-2000:]
            x, y = poses[-1].pose.position[:2]
            assert math.dist((x, y), goal) < 0.25 and math.dist((x, y), (x0, y0)) > 0.6
        finally:
            stop_process(bridge)
            stop_process(bot)
            kill_all()
        assert "twists taken" in process_log(bot) and " 0 twists" not in process_log(bot)
