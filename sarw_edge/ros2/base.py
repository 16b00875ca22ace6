"""The robot agent's commands to a ROS 2 base, and the base's progress back.

``robot/<id>/cmd`` (RobotCommand) becomes, by the bridge's ``base``:

* ``goal_pose``: the path's last waypoint as a ``geometry_msgs/PoseStamped``
  on Nav2's ``goal_pose`` topic (facing along the last leg); Nav2 plans and
  drives. A stop is a goal at the current pose (the topic has no cancel:
  that needs Nav2's action, whose messages are not on PyPI);
* ``cmd_vel``: ``geometry_msgs/Twist`` at ``control_hz`` from a pure-pursuit
  :class:`~sarw_edge.planning.follow.PathFollower` along the agent's own
  path, for a base with no navigation stack; a twist command passes as it is.

Progress comes from the localised pose (odometry and localisation, see
:mod:`sarw_edge.ros2.fusion`): ``robot/<id>/goal_status`` (GoalStatus)
says ``active``, ``reached`` or ``stalled`` (no progress for ``stall_s``).
A stalled goal is logged, counted (``goals_stalled``), sent to Nav2 again,
and the agent plans again on the status.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sarw_edge.node.base import Node
from sarw_edge.planning.follow import PathFollower, ProgressMonitor
from sarw_edge.protocol.frames import GoalState, GoalStatus, RobotCommand
from sarw_edge.ros2 import convert
from sarw_edge.ros2.params import Ros2BridgeParams
from sarw_edge.ros2.stamps import StampMapper

FloatArray = NDArray[np.float64]


class BaseControl:
    def __init__(self, node: Node[Ros2BridgeParams], goal_pub: Any, cmd_pub: Any, stamps: StampMapper) -> None:
        p = node.params
        self.node = node
        self.mode = p.base
        self.goal_pub = goal_pub
        self.cmd_pub = cmd_pub
        self.stamps = stamps
        self.map_frame = p.frames.map
        self.rid = p.robot_id
        self.follower = PathFollower(p.follow)
        self.progress = ProgressMonitor(p.stall_s, p.min_progress_m, p.reached_m)
        self.path: list[tuple[float, float, float]] = []
        self.T: FloatArray | None = None
        self.stopped = True
        if self.mode != "none":
            node.subscribe(node.key("robot.cmd", robot_id=self.rid), RobotCommand, self.on_cmd)

    def _xy(self) -> tuple[float, float]:
        return (0.0, 0.0) if self.T is None else (float(self.T[0, 3]), float(self.T[1, 3]))

    def _send_goal(self) -> None:
        if self.goal_pub is not None and self.path:
            now = self.node.clock.now()
            self.goal_pub.publish(convert.goal_out(self.path, self._xy(), self.map_frame, self.stamps.to_ros(now)))
            self.node.count("goals_sent")

    def _twist(self, linear: float, angular: float) -> None:
        if self.cmd_pub is not None:
            self.cmd_pub.publish(convert.twist_out(linear, angular))
            self.node.count("twists_sent")

    def _status(self, state: GoalState, now: float, detail: str = "") -> None:
        node = self.node
        x, y = self._xy()
        d = self.progress.distance(x, y)
        node.publish(
            node.key("robot.goal_status", robot_id=self.rid),
            GoalStatus(
                node.header("map", stamp=now, stream="goal_status"),
                self.rid,
                self.progress.goal_id,
                state,
                d if math.isfinite(d) else 0.0,
                detail,
            ),
        )

    def on_cmd(self, key: str, cmd: RobotCommand) -> None:
        now = self.node.clock.now()
        if cmd.path:
            self.path = [(float(q[0]), float(q[1]), 0.0) for q in cmd.path]
            self.progress.start(cmd.goal_id, (self.path[-1][0], self.path[-1][1]), now)
            self.stopped = False
            if self.mode == "goal_pose":
                self._send_goal()
            else:
                self.follower.set_path([(q[0], q[1]) for q in self.path], cmd.max_speed)
            self._status(GoalState.ACTIVE, now)
            return
        self.path = []
        self.progress.clear()
        self.follower.set_path([])
        if cmd.linear or cmd.angular:
            self.stopped = False
            self._twist(cmd.linear, cmd.angular)
            return
        self._stop()

    def _stop(self) -> None:
        if self.stopped:
            return
        self.stopped = True
        if self.mode == "goal_pose":  # Nav2 drives: a zero twist would fight its controller
            if self.goal_pub is not None and self.T is not None:
                now = self.node.clock.now()
                self.goal_pub.publish(convert.pose_stamped_out(self.T, self.map_frame, self.stamps.to_ros(now)))
            return
        self._twist(0.0, 0.0)

    def on_pose(self, T_map_base: FloatArray, now: float) -> None:
        self.T = T_map_base

    def tick(self, now: float) -> None:
        if self.T is None or self.mode == "none":
            return
        x, y = self._xy()
        if self.mode == "cmd_vel" and self.follower.active:
            yaw = math.atan2(self.T[1, 0], self.T[0, 0])
            v, w = self.follower.command(x, y, yaw)
            self._twist(v, w)
            if not self.follower.active:
                self.stopped = True
        state = self.progress.update(x, y, now)
        if state is None:
            return
        d = self.progress.distance(x, y)
        if state is GoalState.STALLED:
            self.node.count("goals_stalled")
            self.node.log.warning(
                "goal %s of %s: no progress for %.0f s (%.2f m left): reported, sent again",
                self.progress.goal_id or "-",
                self.rid,
                self.progress.stall_s,
                d,
            )
            self._send_goal()
        elif state is GoalState.REACHED:
            self.node.count("goals_reached")
        self._status(state, now, f"{d:.2f} m left")
