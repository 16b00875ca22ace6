"""A differential-drive base (TurtleBot2 / Kobuki) that follows paths.

Limits (Kobuki's published specification, kobuki.yujinrobot.com): maximum
translational velocity 0.7 m/s, maximum rotational velocity 180 deg/s;
accelerations as the Kobuki velocity smoother's defaults (about 1.0 m/s^2
and 2.0 rad/s^2; yocs_velocity_smoother, approximate). Body radius 0.177 m
(the Kobuki base is 354 mm across).

The controller turns on the spot while the next waypoint is more than
``turn_in_place`` off the heading, else drives with a proportional heading
correction, slowing to stop at the path's end. ``step(dt)`` integrates the
unicycle model exactly for constant (v, w).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class BaseLimits:
    max_linear: float = 0.7
    max_angular: float = math.pi
    linear_accel: float = 1.0
    angular_accel: float = 2.0
    radius: float = 0.177
    turn_in_place: float = math.radians(35.0)
    goal_tolerance: float = 0.05


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _approach(v: float, target: float, step: float) -> float:
    if target > v:
        return min(target, v + step)
    return max(target, v - step)


@dataclass
class DiffDriveBase:
    """Ground truth of one base in ``map``: position, heading, body twist."""

    x: float
    y: float
    yaw: float
    limits: BaseLimits = field(default_factory=BaseLimits)
    v: float = 0.0
    w: float = 0.0
    path: list[tuple[float, float]] = field(default_factory=list)
    max_speed: float = 0.0
    twist: tuple[float, float] = (0.0, 0.0)
    odometer: float = 0.0
    #: forward speed allowed now (a body ahead: the speed from which the base
    #: still stops short of it at ``linear_accel``); ``inf``: none
    speed_cap: float = math.inf

    def follow(self, path: list[tuple[float, float]], max_speed: float = 0.0) -> None:
        """Follow waypoints (metres in ``map``); an empty path stops."""
        self.path = list(path)
        self.max_speed = max_speed
        self.twist = (0.0, 0.0)

    def drive(self, linear: float, angular: float) -> None:
        """Drive a body twist (clipped to the limits) until told otherwise."""
        self.path = []
        lim = self.limits
        self.twist = (
            max(-lim.max_linear, min(lim.max_linear, linear)),
            max(-lim.max_angular, min(lim.max_angular, angular)),
        )

    @property
    def moving(self) -> bool:
        return bool(self.path) or abs(self.v) > 1e-3 or abs(self.w) > 1e-3

    def _targets(self) -> tuple[float, float]:
        lim = self.limits
        while self.path and math.hypot(self.path[0][0] - self.x, self.path[0][1] - self.y) < lim.goal_tolerance:
            self.path.pop(0)
        if not self.path:
            v, w = self.twist
            return (min(v, self.speed_cap), w)
        tx, ty = self.path[0]
        err = _wrap(math.atan2(ty - self.y, tx - self.x) - self.yaw)
        remaining = math.hypot(tx - self.x, ty - self.y) + sum(
            math.dist(a, b) for a, b in zip(self.path[:-1], self.path[1:], strict=False)
        )
        vmax = self.max_speed if self.max_speed > 0 else lim.max_linear
        vmax = min(vmax, lim.max_linear, math.sqrt(2 * lim.linear_accel * remaining), self.speed_cap)
        w = max(-lim.max_angular, min(lim.max_angular, 3.0 * err))
        # slow enough to be able to stop turning in time
        w = math.copysign(min(abs(w), math.sqrt(2 * lim.angular_accel * abs(err))), err)
        if abs(err) > lim.turn_in_place:
            return (0.0, w)
        return (vmax * math.cos(err), w)

    def step(self, dt: float) -> None:
        if dt <= 0:
            return
        lim = self.limits
        tv, tw = self._targets()
        self.v = _approach(self.v, tv, lim.linear_accel * dt)
        self.w = _approach(self.w, tw, lim.angular_accel * dt)
        v, w = self.v, self.w
        if abs(w) < 1e-9:
            self.x += v * dt * math.cos(self.yaw)
            self.y += v * dt * math.sin(self.yaw)
        else:
            r = v / w
            y1 = self.yaw + w * dt
            self.x += r * (math.sin(y1) - math.sin(self.yaw))
            self.y -= r * (math.cos(y1) - math.cos(self.yaw))
        self.yaw = _wrap(self.yaw + w * dt)
        self.odometer += abs(v) * dt
