"""The simulated human's behaviour in the resource-collection game.

A :class:`HumanAgent` is a state machine stepped with time as a parameter
(the node supplies the clock and the bus). Each step it moves its body and
head within its :class:`~sarw_edge.sim.traits.HumanTraits`, looks with its
own :class:`~sarw_edge.sim.eyes.Eyes` at the true scene, and returns
*intents* (claim, move, release) for the node to send to the coordinator.

Behaviour (a model; its figures are in :mod:`sarw_edge.sim.traits`):

1. **Scan**: turn the head through a full circle in steps of about two thirds
   of the FoV width, alternating the pitch between three bands (looking down
   at the floor, ahead, and up), as a person looking around a room.
2. A hologram is **noticed** when it is in the focus region (in the FoV and
   not occluded) at a look; after a reaction time the human walks to it.
3. **Walk** at most ``walk_speed`` (accelerating at ``walk_accel``) along an
   A* path on the floor (furniture inflated by the body's radius), gazing
   where it goes, slightly down.
4. **Grab**: within ``reach``, face the hologram, take ``grab_time`` (the
   air-tap and hold), then claim it through the coordinator. Refused (a robot
   or another human holds it): forget it and go on.
5. **Carry** it to the table (it follows the hand), take ``release_time``,
   put it on a free spot of the table, release it.
6. Nothing known and the room scanned: **search** the nearest *place* not yet
   seen (:mod:`sarw_edge.sim.eyes`): walk to a spot from which the real
   surfaces do not hide it, look at it. A place still unseen after that is
   given up.
7. **Hand-over**: a robot offers a hologram to this human (``offers``, as the
   headset shows it): when not carrying one, the human walks up to the robot
   (within ``reach``), looks at the hologram, takes ``grab_time`` and accepts
   it; then carries it to the table as in 5.
8. **Bodies** (``bodies``, set by the node): the human never walks closer to
   another body than its clearance (:mod:`sarw_edge.sim.bodies`); blocked for
   ``blocked_replan_s``, it plans around the bodies.

The human's knowledge of a hologram is where it last saw it; a hologram seen
on the table or in another agent's hands is dropped from it.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import PlanningError
from sarw_edge.planning.astar import AStarPlanner
from sarw_edge.planning.grid import OccupancyGrid
from sarw_edge.sim.bodies import Body, free_run
from sarw_edge.sim.eyes import Eyes
from sarw_edge.sim.traits import HumanTraits
from sarw_edge.workspace.world import World

FloatArray = NDArray[np.float64]


class Mode(StrEnum):
    SCAN = "scan"
    REACT = "react"
    GOTO = "goto"
    GRAB = "grab"
    CLAIMING = "claiming"
    CARRY = "carry"
    RELEASE = "release"
    RELEASING = "releasing"
    SEARCH = "search"
    LOOK = "look"
    IDLE = "idle"
    MEET = "meet"
    TAKE = "take"
    DONE = "done"


@dataclass(frozen=True)
class ClaimIntent:
    hologram_id: str


@dataclass(frozen=True)
class MoveIntent:
    hologram_id: str
    T_map_hologram: FloatArray


@dataclass(frozen=True)
class ReleaseIntent:
    hologram_id: str
    T_map_hologram: FloatArray


@dataclass(frozen=True)
class AcceptIntent:
    """Take the hologram a robot offers (the coordinator's transfer)."""

    hologram_id: str


Intent = ClaimIntent | MoveIntent | ReleaseIntent | AcceptIntent

#: modes in which an offered hologram takes precedence over the human's own search
_INTERRUPTIBLE = frozenset({Mode.SCAN, Mode.REACT, Mode.GOTO, Mode.SEARCH, Mode.LOOK, Mode.IDLE})
_WALKING = frozenset({Mode.GOTO, Mode.CARRY, Mode.SEARCH, Mode.MEET})


@dataclass
class HoloView:
    """What the game table says of a hologram: pose and holder."""

    T_map_hologram: FloatArray
    owner: str = ""


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def yaw_pitch_matrix(yaw: float, pitch: float) -> FloatArray:
    """``R_map_head`` for a head turned ``yaw`` about z and pitched ``pitch``
    (positive up) about its y axis: x forward, y left, z up."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cp, 0.0, -sp], [0.0, 1.0, 0.0], [sp, 0.0, cp]])  # pitch up = rotate -pitch about y
    out: FloatArray = Rz @ Ry
    return out


def pose_matrix(p: tuple[float, float, float] | FloatArray, yaw: float) -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = yaw_pitch_matrix(yaw, 0.0)
    T[:3, 3] = p
    return T


@dataclass
class HumanState:
    """Ground truth of the body. ``yaw``/``pitch``: the head (gaze)."""

    x: float
    y: float
    yaw: float
    pitch: float = 0.0
    speed: float = 0.0
    walk_yaw: float = 0.0


@dataclass
class _Task:
    mode: Mode
    hologram_id: str = ""
    target: FloatArray = field(default_factory=lambda: np.zeros(3))
    path: list[tuple[float, float]] = field(default_factory=list)
    until: float = 0.0
    place: int = -1
    gaze: list[tuple[float, float]] = field(default_factory=list)


class HumanAgent:
    """One simulated human (see the module docstring)."""

    def __init__(
        self,
        human_id: str,
        world: World,
        traits: HumanTraits,
        start: tuple[float, float],
        yaw: float,
        rng: np.random.Generator,
        eyes: Eyes | None = None,
        walk_grid: OccupancyGrid | None = None,
        look_period: float = 0.0,
    ) -> None:
        self.id = human_id
        #: looks (the VPT of the true scene, the costly part of a step) at most
        #: this often; 0: every step
        self.look_period = look_period
        self._next_look = -math.inf
        self.world = world
        self.traits = traits
        self.rng = rng
        self.state = HumanState(start[0], start[1], yaw, 0.0, 0.0, yaw)
        self.eyes = eyes if eyes is not None else Eyes(world)
        self.grid = walk_grid if walk_grid is not None else world.walk_grid(traits.body_radius)
        self.planner = AStarPlanner(snap_radius=1.5)
        self.known: dict[str, FloatArray] = {}
        self.seen = np.zeros(len(self.eyes.places), dtype=bool)
        self.given_up = np.zeros(len(self.eyes.places), dtype=bool)
        self.holding = ""
        self.collected: list[str] = []
        self.task = _Task(Mode.SCAN, gaze=self._scan_targets())
        self.trace: list[tuple[float, float, float]] = []
        self.claims_refused = 0
        self._last: float | None = None
        #: other agents' bodies, set by the node before each step (empty: none avoided)
        self.bodies: list[Body] = []
        #: hologram id -> the robot offering it to this human
        self.offers: dict[str, str] = {}
        #: robot id -> (x, y) in ``map``, as the human sees it
        self.robots: dict[str, tuple[float, float]] = {}
        self.blocked_for = 0.0
        #: modelling choice: how long a blocked human waits before walking around
        self.blocked_replan_s = 1.0

    # ------------------------------------------------------------------ geometry

    @property
    def eye(self) -> FloatArray:
        return np.array([self.state.x, self.state.y, self.traits.eye_height])

    @property
    def R_map_head(self) -> FloatArray:
        return yaw_pitch_matrix(self.state.yaw, self.state.pitch)

    def T_map_head(self) -> FloatArray:
        T = np.eye(4)
        T[:3, :3] = self.R_map_head
        T[:3, 3] = self.eye
        return T

    def hand_pose(self) -> FloatArray:
        """Where a carried hologram is: in front of the chest."""
        s = self.state
        fwd = np.array([math.cos(s.walk_yaw), math.sin(s.walk_yaw)])
        p = np.array([s.x + 0.4 * fwd[0], s.y + 0.4 * fwd[1], self.traits.eye_height - 0.5])
        return pose_matrix(p, s.walk_yaw)

    def _scan_targets(self) -> list[tuple[float, float]]:
        """Gaze (yaw, pitch) targets for a full turn from the current yaw."""
        step = math.radians(0.66 * self.eyes.fov.horizontal_deg)
        n = math.ceil(2 * math.pi / step)
        bands = [math.radians(-32.0), math.radians(-12.0), math.radians(8.0)]
        y0 = self.state.yaw
        sign = 1.0 if self.rng.random() < 0.5 else -1.0
        return [(_wrap(y0 + sign * step * (k + 1)), bands[k % 3]) for k in range(n)]

    # ------------------------------------------------------------------ the step

    def step(self, now: float, table: dict[str, HoloView], game_over: bool = False) -> list[Intent]:
        """Advance to ``now``: move, look, decide. ``table``: hologram id -> its
        current pose and holder (the coordinator's table)."""
        dt = 0.0 if self._last is None else max(0.0, now - self._last)
        self._last = now
        if game_over:
            self.task = _Task(Mode.DONE)
        intents: list[Intent] = []
        self._move(dt)
        if self.blocked_for > self.blocked_replan_s and self.task.path:
            self._replan_around()
        self.trace.append((now, self.state.x, self.state.y))
        if self.holding:
            intents.append(MoveIntent(self.holding, self.hand_pose()))
        if self.task.mode is Mode.DONE:
            return intents
        if now >= self._next_look:
            self._next_look = now + self.look_period
            self._perceive(table)
        intents += self._decide(now, table)
        return intents

    # ------------------------------------------------------------------ motion

    def _turn_towards(self, yaw_t: float, pitch_t: float, dt: float) -> bool:
        """Move the gaze towards the target at ``head_rate``; True when there."""
        s = self.state
        pitch_t = float(np.clip(pitch_t, -self.traits.pitch_down, self.traits.pitch_up))
        dy = _wrap(yaw_t - s.yaw)
        dp = pitch_t - s.pitch
        dist = math.hypot(dy, dp)
        budget = self.traits.head_rate * dt
        if dist <= budget or dist < 1e-9:
            s.yaw, s.pitch = _wrap(yaw_t), pitch_t
            return True
        f = budget / dist
        s.yaw = _wrap(s.yaw + dy * f)
        s.pitch += dp * f
        return False

    def _move(self, dt: float) -> None:
        t = self.task
        s = self.state
        if dt <= 0:
            return
        if t.mode in _WALKING and t.path:
            nx, ny = t.path[0]
            d = math.hypot(nx - s.x, ny - s.y)
            remaining = d + sum(math.dist(a, b) for a, b in zip(t.path[:-1], t.path[1:], strict=False))
            # accelerate, and slow down to stop at the end (v^2 = 2 a d)
            v_max = min(self.traits.walk_speed, math.sqrt(2 * self.traits.walk_accel * max(remaining, 0.0)) + 0.05)
            s.speed = min(v_max, s.speed + self.traits.walk_accel * dt)
            travel = s.speed * dt
            blocked = False
            while t.path and travel > 0:
                nx, ny = t.path[0]
                d = math.hypot(nx - s.x, ny - s.y)
                if d > 1e-9:
                    s.walk_yaw = math.atan2(ny - s.y, nx - s.x)
                if self.bodies:
                    run = free_run(s.x, s.y, math.atan2(ny - s.y, nx - s.x), self.bodies)
                    if run < min(d, travel):
                        s.x += (nx - s.x) / d * run
                        s.y += (ny - s.y) / d * run
                        s.speed = 0.0  # stops short of the body (a person stops within a step)
                        blocked = True
                        break
                if d <= travel:
                    s.x, s.y = nx, ny
                    travel -= d
                    t.path.pop(0)
                else:
                    s.x += (nx - s.x) / d * travel
                    s.y += (ny - s.y) / d * travel
                    travel = 0.0
            self.blocked_for = self.blocked_for + dt if blocked else 0.0
            self._turn_towards(s.walk_yaw, self.traits.walk_pitch, dt)
            return
        s.speed = 0.0
        self.blocked_for = 0.0
        if t.gaze and self._turn_towards(*t.gaze[0], dt):
            t.gaze.pop(0)

    # ------------------------------------------------------------------ perception

    def _perceive(self, table: dict[str, HoloView]) -> None:
        poses = {hid: v.T_map_hologram for hid, v in table.items()}
        sight = self.eyes.look(self.eye, self.R_map_head, poses)
        self.seen[sight.focus_places] = True
        for o in sight.objects:
            if not (o.in_fov and not o.occluded):
                continue
            v = table[o.hologram_id]
            pos = v.T_map_hologram[:3, 3].copy()
            taken = v.owner not in ("", self.id)
            if self.world.on_table(pos) or taken or o.hologram_id == self.holding:
                self.known.pop(o.hologram_id, None)
            else:
                self.known[o.hologram_id] = pos

    # ------------------------------------------------------------------ decisions

    def _decide(self, now: float, table: dict[str, HoloView]) -> list[Intent]:
        t = self.task
        m = t.mode
        if self.offers and not self.holding and m in _INTERRUPTIBLE and self._meet(now):
            return []
        if m is Mode.MEET or m is Mode.TAKE:
            return self._hand_over(now, table)
        if m is Mode.SCAN:
            if self.known:
                self.task = _Task(Mode.REACT, until=now + self.traits.reaction_time)
            elif not t.gaze:
                self._next(now, table)
        elif m is Mode.REACT:
            if now >= t.until:
                self._next(now, table)
        elif m is Mode.GOTO:
            if t.hologram_id not in self.known:
                self._next(now, table)
            elif not t.path:
                self._arrive_at_hologram(now, table)
        elif m is Mode.GRAB:
            v = table.get(t.hologram_id)
            if v is None or v.owner not in ("", self.id) or self.world.on_table(v.T_map_hologram[:3, 3]):
                self.known.pop(t.hologram_id, None)
                self._next(now, table)
            elif now >= t.until and not t.gaze:
                self.task = _Task(Mode.CLAIMING, hologram_id=t.hologram_id)
                return [ClaimIntent(t.hologram_id)]
        elif m is Mode.CARRY:
            if not t.path:
                self.task = _Task(Mode.RELEASE, hologram_id=t.hologram_id, until=now + self.traits.release_time)
        elif m is Mode.RELEASE:
            if now >= t.until:
                self.task = _Task(Mode.RELEASING, hologram_id=t.hologram_id)
                return [ReleaseIntent(t.hologram_id, self._table_spot(table, t.hologram_id))]
        elif m is Mode.SEARCH:
            if self.known:
                self.task = _Task(Mode.REACT, until=now + self.traits.reaction_time)
            elif self.seen[t.place]:
                self._next(now, table)
            elif not t.path:
                self._look_at(t.target, Mode.LOOK, place=t.place)
        elif m is Mode.LOOK:
            if self.known:
                self.task = _Task(Mode.REACT, until=now + self.traits.reaction_time)
            elif not t.gaze:
                if not self.seen[t.place]:
                    self.given_up[t.place] = True
                self._next(now, table)
        elif m is Mode.IDLE and (self.known or now >= t.until):
            self._next(now, table)
        return []

    def _next(self, now: float, table: dict[str, HoloView]) -> None:
        """Pick the next task: the nearest known hologram, else search."""
        s = self.state
        while self.known:
            hid = min(self.known, key=lambda h: (math.hypot(self.known[h][0] - s.x, self.known[h][1] - s.y), h))
            target = self.known[hid]
            try:
                goal = self._standing_spot(target, self.traits.reach * 0.8)
                path = self._plan(goal)
            except PlanningError:
                self.known.pop(hid)
                continue
            self.task = _Task(Mode.GOTO, hologram_id=hid, target=target, path=path)
            return
        todo = np.flatnonzero(~self.seen & ~self.given_up)
        if len(todo) == 0:
            self.seen[:] = False  # everything looked at once: look again
            self.given_up[:] = False
            self.task = _Task(Mode.SCAN, gaze=self._scan_targets())
            return
        c = self.eyes.place_centers[todo]
        d = np.hypot(c[:, 0] - s.x, c[:, 1] - s.y)
        for k in np.argsort(d, kind="stable")[:12]:
            place = int(todo[k])
            target = self.eyes.place_centers[place]
            spot = self._viewpoint(target)
            if spot is None:
                self.given_up[place] = True
                continue
            try:
                path = self._plan(spot)
            except PlanningError:
                self.given_up[place] = True
                continue
            self.task = _Task(Mode.SEARCH, target=target, path=path, place=place)
            return
        self.task = _Task(Mode.IDLE, until=now + 0.5)

    def _arrive_at_hologram(self, now: float, table: dict[str, HoloView]) -> None:
        t = self.task
        v = table.get(t.hologram_id)
        s = self.state
        if v is None:
            self.known.pop(t.hologram_id, None)
            self._next(now, table)
            return
        pos = v.T_map_hologram[:3, 3]
        if math.hypot(pos[0] - s.x, pos[1] - s.y) > self.traits.reach + 0.05:
            # it is not where it was seen: look again from here
            self.known.pop(t.hologram_id, None)
            self.task = _Task(Mode.SCAN, gaze=self._scan_targets()[:4])
            return
        self._look_at(pos, Mode.GRAB, hologram_id=t.hologram_id, until=now + self.traits.grab_time)

    def _look_at(self, target: FloatArray, mode: Mode, **kw: object) -> None:
        e = self.eye
        d = np.asarray(target) - e
        yaw = math.atan2(d[1], d[0])
        pitch = math.atan2(d[2], math.hypot(d[0], d[1]))
        self.task = _Task(mode, target=np.asarray(target, dtype=np.float64), gaze=[(yaw, pitch)], **kw)  # type: ignore[arg-type]

    def _plan(
        self, goal: tuple[float, float], around_bodies: bool = False, start: tuple[float, float] | None = None
    ) -> list[tuple[float, float]]:
        s = self.state
        grid = self.grid
        if around_bodies and self.bodies:
            grid = grid.with_discs([(b.x, b.y, b.clearance) for b in self.bodies])
        path = self.planner.plan(grid, start or (s.x, s.y), goal)
        return [(float(p[0]), float(p[1])) for p in path.waypoints[1:]]

    def _escape(self) -> tuple[float, float] | None:
        """Inside a body's clearance (it came up to us): the spot just outside
        it, straight away from it; None when clear of every body."""
        s = self.state
        inside = [b for b in self.bodies if math.hypot(b.x - s.x, b.y - s.y) < b.clearance + 0.05]
        if not inside:
            return None
        b = min(inside, key=lambda b: math.hypot(b.x - s.x, b.y - s.y) - b.clearance)
        d = max(math.hypot(s.x - b.x, s.y - b.y), 1e-6)
        away = (
            ((s.x - b.x) / d, (s.y - b.y) / d)
            if d > 1e-5
            else (math.cos(s.walk_yaw + math.pi), math.sin(s.walk_yaw + math.pi))
        )
        step = b.clearance + 0.1 - d
        spot = (s.x + away[0] * step, s.y + away[1] * step)
        return spot if self.grid.is_free_xy(*spot) else None

    def _replan_around(self) -> None:
        """Blocked by a body: the same goal, around the bodies, first stepping
        out of a body's clearance when inside it (stay put if there is no way)."""
        self.blocked_for = 0.0
        escape = self._escape()
        with contextlib.suppress(PlanningError):
            path = self._plan(self.task.path[-1], around_bodies=True, start=escape)
            self.task.path = ([escape] if escape is not None else []) + path

    # ------------------------------------------------------------------ hand-over

    def _meet(self, now: float) -> bool:
        """Walk up to the robot offering the first offered hologram (False: it is not in sight)."""
        hid = min(self.offers)
        xy = self.robots.get(self.offers[hid])
        if xy is None:
            return False
        target = np.array([xy[0], xy[1], 0.0])
        try:
            goal = self._standing_spot(target, self.traits.reach * 0.8)
            path = self._plan(goal, around_bodies=True)
        except PlanningError:
            path = []
        self.task = _Task(Mode.MEET, hologram_id=hid, target=target, path=path, until=now + 1.0)
        return True

    def _hand_over(self, now: float, table: dict[str, HoloView]) -> list[Intent]:
        """MEET: walk to the robot (following it); TAKE: look, grab, accept."""
        t = self.task
        robot = self.offers.get(t.hologram_id)
        xy = self.robots.get(robot) if robot is not None else None
        v = table.get(t.hologram_id)
        if xy is None or v is None:
            self._next(now, table)
            return []
        s = self.state
        near = math.hypot(xy[0] - s.x, xy[1] - s.y) <= self.traits.reach
        if t.mode is Mode.MEET:
            if near:
                pos = v.T_map_hologram[:3, 3]
                self._look_at(pos, Mode.TAKE, hologram_id=t.hologram_id, until=now + self.traits.grab_time)
            elif not t.path or now >= t.until or math.hypot(xy[0] - t.target[0], xy[1] - t.target[1]) > 0.3:
                self._meet(now)
            return []
        if now >= t.until and not t.gaze:
            if not near:
                self._meet(now)
                return []
            self.task = _Task(Mode.CLAIMING, hologram_id=t.hologram_id)
            return [AcceptIntent(t.hologram_id)]
        return []

    def _standing_spot(self, target: FloatArray, within: float) -> tuple[float, float]:
        """The free floor spot nearest the human among those within ``within``
        of ``target`` (horizontally); the nearest free spot when none."""
        cells = self.grid.free_cells_within(float(target[0]), float(target[1]), within)
        if len(cells) == 0:
            return self.grid.nearest_free(float(target[0]), float(target[1]), max_radius=2.0)
        s = self.state
        k = int(np.argmin(np.hypot(cells[:, 0] - s.x, cells[:, 1] - s.y)))
        return (float(cells[k, 0]), float(cells[k, 1]))

    def _viewpoint(self, target: FloatArray) -> tuple[float, float] | None:
        """A spot from which ``target`` is in sight and within the pitch range,
        nearest to the human."""
        cells = self.grid.free_cells_within(float(target[0]), float(target[1]), 3.5)
        if len(cells) == 0:
            return None
        h = np.hypot(cells[:, 0] - target[0], cells[:, 1] - target[1])
        elev = np.arctan2(target[2] - self.traits.eye_height, np.maximum(h, 1e-6))
        ok = (elev >= -self.traits.pitch_down + math.radians(8.0)) & (elev <= self.traits.pitch_up)
        cells = cells[ok]
        if len(cells) == 0:
            return None
        s = self.state
        order = np.argsort(np.hypot(cells[:, 0] - s.x, cells[:, 1] - s.y), kind="stable")[:200]
        cand = cells[order]
        eyes = np.column_stack([cand, np.full(len(cand), self.traits.eye_height)])
        vis = self.eyes.visible_from(eyes, target)
        if not vis.any():
            return None
        k = int(np.flatnonzero(vis)[0])
        return (float(cand[k, 0]), float(cand[k, 1]))

    def _table_spot(self, table: dict[str, HoloView], hid: str) -> FloatArray:
        """A free spot on the table (not within 12 cm of a hologram already there)."""
        on = [
            v.T_map_hologram[:3, 3]
            for h, v in table.items()
            if h != hid and self.world.on_table(v.T_map_hologram[:3, 3])
        ]
        n = len(self.world.scenario.holograms)
        for k in range(n):
            p = np.asarray(self.world.table_slot(k, n))
            if all(np.hypot(*(p[:2] - q[:2])) > 0.12 for q in on):
                return pose_matrix(p, self.state.walk_yaw)
        return pose_matrix(self.world.table_slot(0, n), self.state.walk_yaw)

    # ------------------------------------------------------------------ replies from the coordinator

    def on_claim(self, hologram_id: str, granted: bool, now: float, table: dict[str, HoloView]) -> None:
        if self.task.mode is not Mode.CLAIMING or self.task.hologram_id != hologram_id:
            return
        self.known.pop(hologram_id, None)
        if not granted:
            self.claims_refused += 1
            self._next(now, table)
            return
        self.holding = hologram_id
        s = self.state
        goal = self.world.table_approach(self.traits.body_radius, (s.x, s.y))
        try:
            path = self._plan(goal)
        except PlanningError:
            path = [goal]
        self.task = _Task(Mode.CARRY, hologram_id=hologram_id, path=path)

    def on_released(self, hologram_id: str, ok: bool, now: float, table: dict[str, HoloView]) -> None:
        if self.task.mode is not Mode.RELEASING or self.task.hologram_id != hologram_id:
            return
        if ok:
            self.holding = ""
            self.collected.append(hologram_id)
            self.task = _Task(Mode.SCAN, gaze=self._scan_targets()[:6])
            if self.known:
                self._next(now, table)
        else:
            self.task = _Task(Mode.RELEASE, hologram_id=hologram_id, until=now + 0.5)
