"""Driving a base along a path by velocity, and watching a goal's progress (pure).

:class:`PathFollower` is a pure-pursuit controller (Coulter 1992, the
controller of Nav2's Regulated Pure Pursuit without its regulation terms):
it steers towards the point ``lookahead`` metres ahead along the path,
turns on the spot when that point is more than ``turn_in_place`` off the
heading, and slows down to stop at the path's end; for a base that takes
``geometry_msgs/Twist`` on ``cmd_vel`` and has no navigation stack.

:class:`ProgressMonitor` says when a goal is reached, or when the base has
made no progress towards it (its best distance has not shrunk by
``min_progress_m`` in ``stall_s``): the sender then plans again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sarw_edge.protocol.frames import GoalState


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class FollowParams:
    lookahead: float = 0.35
    max_linear: float = 0.5
    max_angular: float = 1.5
    #: heading error (rad) beyond which the base turns on the spot
    turn_in_place: float = 0.6
    #: angular gain on the heading error to the lookahead point
    k_angular: float = 2.5
    #: the path's end is reached within this distance (m)
    goal_tolerance: float = 0.06
    #: deceleration used to slow down before the end (m/s^2)
    decel: float = 0.8


@dataclass
class PathFollower:
    """Twist commands that follow a path of (x, y) waypoints in ``map``."""

    params: FollowParams = field(default_factory=FollowParams)
    path: list[tuple[float, float]] = field(default_factory=list)
    max_speed: float = 0.0

    def set_path(self, path: list[tuple[float, float]], max_speed: float = 0.0) -> None:
        self.path = list(path)
        self.max_speed = max_speed

    @property
    def active(self) -> bool:
        return bool(self.path)

    def _lookahead_point(self, x: float, y: float) -> tuple[float, float]:
        # drop waypoints already passed (within the lookahead), keep the last one
        while len(self.path) > 1 and math.hypot(self.path[0][0] - x, self.path[0][1] - y) < self.params.lookahead:
            self.path.pop(0)
        return self.path[0]

    def command(self, x: float, y: float, yaw: float) -> tuple[float, float]:
        """``(linear, angular)`` for a base at ``(x, y, yaw)``; ``(0, 0)`` once
        the path's end is reached (the path is then cleared)."""
        p = self.params
        if not self.path:
            return (0.0, 0.0)
        end = self.path[-1]
        remaining = math.hypot(end[0] - x, end[1] - y)
        if len(self.path) == 1 and remaining < p.goal_tolerance:
            self.path = []
            return (0.0, 0.0)
        tx, ty = self._lookahead_point(x, y)
        err = _wrap(math.atan2(ty - y, tx - x) - yaw)
        w = max(-p.max_angular, min(p.max_angular, p.k_angular * err))
        if abs(err) > p.turn_in_place:
            return (0.0, w)
        vmax = min(p.max_linear, self.max_speed) if self.max_speed > 0 else p.max_linear
        v = min(vmax, math.sqrt(2 * p.decel * remaining)) * math.cos(err)
        return (max(0.0, v), w)


@dataclass
class ProgressMonitor:
    """Progress of one goal at a time."""

    stall_s: float = 8.0
    min_progress_m: float = 0.1
    reached_m: float = 0.2
    goal_id: str = ""
    goal: tuple[float, float] | None = None
    state: GoalState = GoalState.ACTIVE
    best: float = math.inf
    since: float = 0.0

    def start(self, goal_id: str, goal: tuple[float, float], now: float) -> None:
        self.goal_id, self.goal = goal_id, goal
        self.state = GoalState.ACTIVE
        self.best = math.inf
        self.since = now

    def clear(self) -> None:
        self.goal = None

    def distance(self, x: float, y: float) -> float:
        return math.inf if self.goal is None else math.hypot(self.goal[0] - x, self.goal[1] - y)

    def update(self, x: float, y: float, now: float) -> GoalState | None:
        """The new state when it changes (reached, stalled), else ``None``. A
        stalled goal is reported again after each further ``stall_s`` without progress."""
        if self.goal is None or self.state is GoalState.REACHED:
            return None
        d = self.distance(x, y)
        if d <= self.reached_m:
            self.state = GoalState.REACHED
            return self.state
        if d < self.best - self.min_progress_m:
            self.best = d
            self.since = now
            if self.state is GoalState.STALLED:
                self.state = GoalState.ACTIVE
                return self.state
            return None
        if now - self.since >= self.stall_s:
            self.since = now
            self.state = GoalState.STALLED
            return self.state
        return None
