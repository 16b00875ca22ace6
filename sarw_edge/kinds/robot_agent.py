"""``robot-agent``: the robot's decisions in the shared workspace (paper III-E).

Nothing in it is special to the simulation: it reads what a real robot has
on the bus and commands its base.

Inputs: ``human/*/vpt/objects`` (every human's object-level VPT, from the
VPT workers), the coordinator's hologram table (``holograms.state``,
snapshot at start), the models' bytes (``model/<hash>``: their circumscribed
spheres), ``robot/*/pose`` (itself and the other robots), ``robot/*/cmd``
(the other robots' current goals, ``goal_id``), ``coord/ownership``.

Decision, at ``rate_hz``:

1. **Candidates**: holograms not on the table (``map``'s drop zone), held by
   nobody (or by this robot), not refused to it in the last ``backoff_s``.
2. **Rank** them with :func:`sarw_edge.planning.rank_targets` (``rule``; the
   paper's by default: occluded for the humans first, then the highest cost),
   from :func:`~sarw_edge.planning.priority.combine_views` of the fresh VPT.
3. **Split** them between the robots with
   :func:`~sarw_edge.planning.allocate` (every robot agent runs the same rule
   on the robots' poses and current goals); the coordinator's exclusive
   claims settle the rest.
4. **Plan** on the occupancy grid of the room's map (the map's mesh between
   ``z_band``, inflated by ``robot_radius + inflation_margin``) with the
   ``planner`` (A* by default) to a spot from which the interaction rule
   fires, and send the path on ``robot/<id>/cmd`` (RobotCommand, ``goal_id``
   the hologram).
5. When :class:`~sarw_edge.manipulation.GroundRule` fires (floor circles of
   the spheres, enlarged 20%), stop, claim (ClaimLink, agent kind robot); on
   the grant, carry it (:class:`~sarw_edge.manipulation.Carry`: on top of the
   robot at ``carry_height``, ``HologramMove`` at ``move_hz``) to where
   ``delivery`` says:

   * ``handover`` (default; the paper's robot "carries holograms ... to the
     human agent"): drive to the nearest human (their eye in the VPT frames)
     until within ``handover_range_m``, offer it to them through the
     coordinator and wait until they accept (TRANSFERRED: theirs now). Not
     taken within ``handover_timeout_s``: withdraw, and deliver to the table;
   * ``table``: put it on a free spot of the table and release it.

Motion as the navigation stack runs it (the robot's traits,
:mod:`sarw_edge.sim.traits`): a new path reaches the base ``plan_delay_s``
after the decision; the path is replanned every ``replan_s``; before a pick,
an offer or a drop the robot stops, turns to face its target within
``yaw_tolerance`` (``inf``: no turn) and waits ``pick_dwell_s`` /
``drop_dwell_s``. With ``avoid_bodies`` the planner keeps the humans' bodies
(``human_radius``) and the other robots' out of its paths.

The occupancy grid comes from ``map_source``: ``map`` (default: the robot's
prebuilt map of the room, the paper's RTAB-Map, from the file ``map`` names:
a ROS map_server map's YAML, used cell for cell; a room mesh, GLB, PLY or
OBJ in ``map`` with the floor at z = 0, ``mesh_up`` saying which axis is up;
or a scenario, by name or file, whose room the simulation plays in; see
:mod:`sarw_edge.workspace.maps`), ``spatial-mesh`` (the headsets'
spatial-mapping mesh from ``human/*/mesh``, moved into ``map`` with that
human's ``human/*/alignment`` when it is in the headset's world; the agent
waits for one) or ``topic``: the robot's own map on ``robot/<id>/map``
(OccupancyMap, e.g. a ROS 2 map_server's through the ``ros2-bridge``),
thresholded as map_server does and inflated likewise. A
``robot/<id>/goal_status`` saying ``stalled`` for the current goal makes the
agent plan again at once; a second stall on the same target backs off from it
(``backoff_s``). The game (the drop zone, its slots, the holograms) is the
game file ``game`` names, or a scenario's; empty: the map's, when the map is
a scenario. ``sarw-edge check`` loads both (:func:`sarw_edge.params.file_param`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ConfigError, PlanningError
from sarw_edge.geometry import matrix_from_pose_msg, matrix_from_yaw, pose_msg_from_matrix, yaw_from_quat
from sarw_edge.holograms.cache import ModelCache
from sarw_edge.kinds._robot_agent_params import Delivery, Phase, RobotAgentParams, _check_map, game_of
from sarw_edge.manipulation import Carry, CarryState, ClaimLink, ClaimStatus, ClaimView, GroundRule
from sarw_edge.node.base import Node
from sarw_edge.node.game_watch import GameWatch
from sarw_edge.node.hologram_table import HologramTable
from sarw_edge.node.uses import GAME, TABLE, Uses, claims, offers
from sarw_edge.planning import Candidate, OccupancyGrid, allocate, rank_targets
from sarw_edge.planning.planner import planner_by_name
from sarw_edge.planning.priority import combine_views
from sarw_edge.protocol.frames import (
    AgentKind,
    Alignment,
    Frame,
    GoalState,
    GoalStatus,
    ModelBlob,
    OccupancyMap,
    Pose,
    RobotCommand,
    RobotPose,
    SpatialMesh,
    VptObject,
    VptObjects,
)
from sarw_edge.workspace.files import load_map

FloatArray = NDArray[np.float64]

__all__ = ["NODE", "Delivery", "Phase", "RobotAgent", "RobotAgentParams", "game_of"]


class RobotAgent(Node[RobotAgentParams]):
    KIND = "robot-agent"
    Params = RobotAgentParams
    USES = (
        TABLE
        + GAME
        + claims("{robot_id}")
        + offers("{robot_id}")
        + Uses(
            publishes=("robot.cmd(robot_id)", "hologram.move(agent_id={robot_id})"),
            subscribes=(
                "human.mesh",
                "human.alignment",
                "human.vpt.objects",
                "robot.pose",
                "robot.cmd",
                "game.events",
                "robot.map(robot_id)",
                "robot.goal_status(robot_id)",
            ),
            queries=("model",),
        )
    )

    def start(self) -> None:
        p = self.params
        if p.rate_hz <= 0:
            raise ConfigError(f"rate_hz: expected > 0, got {p.rate_hz}", field="rate_hz")
        if p.map_source not in ("map", "spatial-mesh", "topic"):
            raise ConfigError(
                f"map_source: expected 'map', 'spatial-mesh' or 'topic', got {p.map_source!r}", field="map_source"
            )
        self.game = game_of(p)
        self.drop = self.game.drop_zone
        self.n_slots = self.game.n_slots
        self.grid: OccupancyGrid | None = None
        self.alignments: dict[str, FloatArray] = {}
        if p.map_source == "map":
            _check_map(p.map, p)
            room = load_map(p.map, p.mesh_up)
            self.grid = room.grid(p.grid_resolution, p.z_band).inflate(p.robot_radius + p.inflation_margin)
            self.count(f"map_{room.kind.value.replace('-', '_')}")
        elif p.map_source == "topic":
            self.subscribe(self.key("robot.map", robot_id=p.robot_id), OccupancyMap, self.on_map, latest=True)
        else:
            self.subscribe(self.pattern("human.mesh"), SpatialMesh, self.on_mesh)
            self.subscribe(self.pattern("human.alignment"), Alignment, self.on_alignment)
        self.planner = planner_by_name(p.planner)
        self.rule = GroundRule(radius=p.sphere_radius)
        self.models = ModelCache()
        self._model_wait: dict[str, float] = {}
        self.table = HologramTable(on_change=lambda _: self._fetch_models())
        self.table.attach(self)
        self.claims = ClaimLink(self, AgentKind.ROBOT, agent_id=p.robot_id, on_change=self.on_claim)
        self.carry = Carry(rate_hz=p.move_hz)
        self.views: dict[str, tuple[float, list[VptObject]]] = {}
        self.robots: dict[str, tuple[float, float]] = {}
        self.goals: dict[str, str] = {}
        self.pose: FloatArray | None = None
        self.phase = Phase.IDLE
        self.target = ""
        self.target_xy: tuple[float, float] | None = None
        self.path_sent_at = -math.inf
        self.refused: dict[str, float] = {}
        self.decisions: list[tuple[float, str, str]] = []
        self.humans: dict[str, tuple[float, float]] = {}
        self.speed = (0.0, 0.0)
        self.recipient = ""
        self.offered_at = math.inf
        self._goal_ref: tuple[float, float] = (math.inf, math.inf)
        self._settled_at: float | None = None
        self._pending_cmd: tuple[float, RobotCommand] | None = None
        #: no stop, no turn, no dwell: the claim goes out the moment the rule fires
        self.instant = p.pick_dwell_s <= 0 and p.drop_dwell_s <= 0 and not math.isfinite(p.yaw_tolerance)
        self.subscribe(self.pattern("human.vpt.objects"), VptObjects, self.on_vpt)
        self.subscribe(self.pattern("robot.pose"), RobotPose, self.on_pose, latest=True)
        self.subscribe(self.pattern("robot.cmd"), RobotCommand, self.on_cmd)
        self.subscribe(self.key("robot.goal_status", robot_id=p.robot_id), GoalStatus, self.on_goal_status)
        self.stalls: dict[str, int] = {}
        self._map_version: tuple[object, ...] | None = None
        self.active = not p.wait_for_start
        # a robot restarted mid-game asks the referee rather than wait for a start that has passed
        self.game_watch = GameWatch(self, on_start=self._on_game_start) if p.wait_for_start else None
        self.tick_hz = p.rate_hz

    # ------------------------------------------------------------------ inputs

    def on_vpt(self, key: str, frame: VptObjects) -> None:
        self.views[frame.human_id] = (self.clock.now(), list(frame.objects))
        self.humans[frame.human_id] = (frame.eye[0], frame.eye[1])

    def on_pose(self, key: str, frame: RobotPose) -> None:
        self.robots[frame.robot_id] = (frame.pose.position[0], frame.pose.position[1])
        if frame.robot_id == self.params.robot_id:
            self.pose = matrix_from_pose_msg(frame.pose)
            self.speed = (frame.linear[0], frame.angular[2])

    def on_alignment(self, key: str, frame: Alignment) -> None:
        self.alignments[frame.human_id] = matrix_from_pose_msg(frame.transform)

    def on_mesh(self, key: str, frame: SpatialMesh) -> None:
        """Build the grid from a spatial-mapping mesh (moved into ``map``)."""
        v = np.asarray(frame.vertices, dtype=np.float64)
        if frame.header.frame_id != "map":
            T = self.alignments.get(frame.human_id)
            if T is None:
                self.count("meshes_waiting_alignment")
                return
            v = v @ T[:3, :3].T + T[:3, 3]
        if len(v) == 0:
            return
        p = self.params
        lo, hi = v.min(axis=0), v.max(axis=0)
        bounds = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
        raw = OccupancyGrid.from_mesh(bounds, p.grid_resolution, v, frame.faces, p.z_band)
        self.grid = raw.inflate(p.robot_radius + p.inflation_margin)
        self.count("meshes")

    def _on_game_start(self) -> None:
        self.active = True

    def on_map(self, key: str, frame: OccupancyMap) -> None:
        """The robot's own map (the same map again changes nothing)."""
        version = (frame.resolution, frame.origin.position, frame.cells.shape, hash(frame.cells.tobytes()))
        if version == self._map_version:
            return
        p = self.params
        yaw = float(yaw_from_quat(frame.origin.orientation))  # the grid turns with its origin
        raw = OccupancyGrid.from_occupancy(frame.origin.position[:2], frame.resolution, frame.cells, yaw=yaw)
        self.grid = raw.inflate(p.robot_radius + p.inflation_margin)
        self._map_version = version
        self.count("maps")

    def on_goal_status(self, key: str, frame: GoalStatus) -> None:
        """A base that makes no progress: plan again now; twice on one target: leave it a while."""
        if frame.state is not GoalState.STALLED or not frame.goal_id:
            return
        self.count("goals_stalled")
        self.path_sent_at = -math.inf
        n = self.stalls[frame.goal_id] = self.stalls.get(frame.goal_id, 0) + 1
        if n >= 2 and self.phase is Phase.GOTO and frame.goal_id == self.target:
            self.stalls.pop(frame.goal_id)
            self.refused[frame.goal_id] = self.clock.now()
            self._stop(self.clock.now())
            self._idle()

    def on_cmd(self, key: str, frame: RobotCommand) -> None:
        if frame.robot_id != self.params.robot_id:
            self.goals[frame.robot_id] = frame.goal_id

    def _fetch_models(self) -> None:
        now = self.clock.now()
        for s in self.table.states.values():
            h = s.model_hash
            if h in self.models or self._model_wait.get(h, -math.inf) > now:
                continue
            self._model_wait[h] = now + 2.0
            self.request(self.key("model", model_hash=h), None, self.on_model)

    def on_model(self, replies: list[tuple[str, Frame]]) -> None:
        for _key, frame in replies:
            if isinstance(frame, ModelBlob) and frame.model_hash not in self.models:
                self.models.load_blob(frame)
                self.count("models_loaded")

    # ------------------------------------------------------------------ claims

    def on_claim(self, view: ClaimView) -> None:
        """A hologram's claim status changed. Only news of the hologram carried
        (or being claimed, or put down) moves the carry on: a late answer about
        another one (a claim that timed out while the coordinator was cut off,
        a lease that ended on a hologram offered before) is noted and nothing
        more, so the hologram in hand is never dropped for it."""
        now = self.clock.now()
        hid = view.hologram_id
        ours = bool(self.carry.hologram_id) and hid == self.carry.hologram_id
        if view.status is ClaimStatus.REFUSED:
            self.refused[hid] = now
            self.count("claims_refused")
        if not ours:
            if view.status is ClaimStatus.REFUSED and self.carry.state is CarryState.IDLE and hid == self.target:
                self._idle()
            return
        if view.status is ClaimStatus.GRANTED and self.carry.state is CarryState.CLAIMING:
            self.carry.granted()
            self.decisions.append((now, "carry", hid))
            self._deliver(now)
        elif view.status is ClaimStatus.REFUSED:
            if self.carry.state is CarryState.CLAIMING:
                self.carry.refused()
                self._idle()
        elif view.status is ClaimStatus.RELEASED and self.carry.state is CarryState.RELEASING:
            self.carry.released()
            self.decisions.append((now, "released", hid))
            self.count("delivered")
            self._idle()
        elif view.status is ClaimStatus.TRANSFERRED:
            self.carry.lost()  # the human has it now
            self.decisions.append((now, "handed_over", hid))
            self.count("handed_over")
            self._idle()
        elif view.status is ClaimStatus.LOST:
            self.carry.lost()
            self.decisions.append((now, "lost", hid))
            self._idle()

    def _idle(self) -> None:
        self.phase = Phase.IDLE
        self.target = ""
        self.target_xy = None
        self.recipient = ""
        self.offered_at = math.inf
        self._settled_at = None

    # ------------------------------------------------------------------ geometry

    def _sphere(self, hid: str) -> tuple[FloatArray, float] | None:
        s = self.table.states.get(hid)
        if s is None:
            return None
        m = self.models.get(s.model_hash)
        if m is None:
            return None
        return np.asarray(m.sphere.center, dtype=np.float64), float(m.sphere.radius)

    def _reachable(self, hid: str) -> bool:
        sph = self._sphere(hid)
        if sph is None or self.pose is None:
            return False
        c, r = sph
        ok = self.rule.reachable(self.pose, self.table.matrix(hid)[None], c[None], np.array([r]))
        return bool(ok[0])

    def _send_path(self, waypoints: FloatArray, goal_id: str, now: float) -> None:
        rid = self.params.robot_id
        path = [(float(x), float(y), 0.0) for x, y in waypoints]
        cmd = RobotCommand(
            self.header("map", stamp=now, stream="cmd"), rid, path, self.params.max_speed, goal_id=goal_id
        )
        self.path_sent_at = now
        if self.params.plan_delay_s > 0:
            # the navigation stack's latency: the base gets the plan at its controller's next cycle
            self._pending_cmd = (now + self.params.plan_delay_s, cmd)
            return
        self.publish(self.key("robot.cmd", robot_id=rid), cmd)

    def _stop(self, now: float, goal_id: str = "", angular: float = 0.0) -> None:
        rid = self.params.robot_id
        self._pending_cmd = None
        self.publish(
            self.key("robot.cmd", robot_id=rid),
            RobotCommand(self.header("map", stamp=now, stream="cmd"), rid, [], angular=angular, goal_id=goal_id),
        )

    def _planning_grid(self) -> OccupancyGrid:
        """The map's grid, with the humans' and the other robots' bodies when avoiding them."""
        assert self.grid is not None
        p = self.params
        if not p.avoid_bodies:
            return self.grid
        r = p.robot_radius + p.inflation_margin
        discs = [(x, y, p.human_radius + r) for x, y in self.humans.values()]
        discs += [(x, y, p.robot_radius + r) for rid, (x, y) in self.robots.items() if rid != p.robot_id]
        return self.grid.with_discs(discs)

    def _plan_to(self, goal: tuple[float, float], goal_id: str, now: float) -> bool:
        assert self.pose is not None and self.grid is not None
        start = (float(self.pose[0, 3]), float(self.pose[1, 3]))
        try:
            path = self.planner.plan(self._planning_grid(), start, goal)
        except PlanningError:
            self.count("no_path")
            return False
        self._send_path(path.waypoints[1:] if len(path.waypoints) > 1 else path.waypoints, goal_id, now)
        return True

    def _approach(self, hid: str) -> tuple[float, float] | None:
        """A free spot from which the interaction rule fires, nearest the robot."""
        sph = self._sphere(hid)
        if sph is None or self.pose is None or self.grid is None:
            return None
        c, r = sph
        centre = self.table.matrix(hid) @ np.append(c, 1.0)
        reach = (1.0 + self.rule.enlarge) * (self.rule.radius + r) - self.params.reach_margin
        cells = self._planning_grid().free_cells_within(float(centre[0]), float(centre[1]), reach)
        if len(cells) == 0:
            return None
        k = int(np.argmin(np.hypot(cells[:, 0] - self.pose[0, 3], cells[:, 1] - self.pose[1, 3])))
        return (float(cells[k, 0]), float(cells[k, 1]))

    def _table_spot(self, hid: str) -> Pose:
        on = [
            self.table.position(h) for h in self.table.states if h != hid and self.drop.contains(self.table.position(h))
        ]
        n = self.n_slots
        yaw = 0.0 if self.pose is None else math.atan2(self.pose[1, 0], self.pose[0, 0])
        for k in reversed(range(n)):  # robots fill the table from the other end than humans
            p = np.asarray(self.drop.slot(k, n))
            if all(math.hypot(*(p[:2] - q[:2])) > 0.12 for q in on):
                return pose_msg_from_matrix(matrix_from_yaw(yaw, p))
        return pose_msg_from_matrix(matrix_from_yaw(yaw, self.drop.slot(n - 1, n)))

    def _go_to_table(self, now: float) -> None:
        if self.pose is None:
            return
        t = self.drop
        assert self.grid is not None
        cells = self.grid.free_cells_within(t.center[0], t.center[1], t.radius + 0.45)
        if len(cells) == 0:
            cells = self.grid.free_cells_within(t.center[0], t.center[1], 2.0)
        k = int(np.argmin(np.hypot(cells[:, 0] - self.pose[0, 3], cells[:, 1] - self.pose[1, 3])))
        self.target_xy = (float(cells[k, 0]), float(cells[k, 1]))
        if not self._plan_to(self.target_xy, self.carry.hologram_id, now):
            self._send_path(np.array([self.target_xy]), self.carry.hologram_id, now)

    def _deliver(self, now: float) -> None:
        """Carry the granted hologram on: to the nearest human (hand-over), else to the table."""
        self._settled_at = None
        if self.params.delivery is Delivery.HANDOVER and self.humans and self.pose is not None:
            xy = (float(self.pose[0, 3]), float(self.pose[1, 3]))
            self.recipient = min(self.humans, key=lambda h: (math.dist(self.humans[h], xy), h))
            self.phase = Phase.DELIVER
            self._go_to_human(now)
            return
        self.phase = Phase.CARRY
        self._go_to_table(now)

    def _go_to_human(self, now: float) -> None:
        """A free spot within the hand-over range of the recipient, nearest the robot."""
        assert self.pose is not None
        hx, hy = self.humans[self.recipient]
        cells = self._planning_grid().free_cells_within(hx, hy, self.params.handover_range_m - 0.1)
        if len(cells) == 0:
            return  # nowhere to stand by them now: try again at the next replan
        k = int(np.argmin(np.hypot(cells[:, 0] - self.pose[0, 3], cells[:, 1] - self.pose[1, 3])))
        self.target_xy = (float(cells[k, 0]), float(cells[k, 1]))
        self._goal_ref = (hx, hy)
        self._plan_to(self.target_xy, self.carry.hologram_id, now)

    def _settled(self, now: float, face: tuple[float, float] | None, dwell: float) -> bool:
        """Stop, turn to face ``face`` within ``yaw_tolerance``, wait ``dwell``:
        True once done (call every tick until then)."""
        assert self.pose is not None
        p = self.params
        if face is not None and math.isfinite(p.yaw_tolerance):
            yaw = math.atan2(self.pose[1, 0], self.pose[0, 0])
            err = (math.atan2(face[1] - self.pose[1, 3], face[0] - self.pose[0, 3]) - yaw + math.pi) % (
                2 * math.pi
            ) - math.pi
            if abs(err) > p.yaw_tolerance:
                self._stop(now, angular=max(-math.pi, min(math.pi, 2.0 * err)))  # the base clips it to its limits
                self._settled_at = None
                return False
        if self._settled_at is None:
            self._stop(now)
            self._settled_at = now
        if abs(self.speed[0]) > 0.02 or abs(self.speed[1]) > 0.05:
            self._settled_at = now  # still braking or turning: the dwell starts at rest
            return False
        return now - self._settled_at >= dwell

    def _hand_over(self, now: float) -> None:
        """DELIVER: drive to the recipient; by them, stop, face them, offer. OFFERING:
        stay by them until they take it (TRANSFERRED), or give up after the timeout."""
        assert self.pose is not None
        p = self.params
        hid = self.carry.hologram_id
        me = (float(self.pose[0, 3]), float(self.pose[1, 3]))
        there = self.humans.get(self.recipient)
        if there is None:
            return
        d = math.dist(me, there)
        if self.phase is Phase.OFFERING and now - self.offered_at > p.handover_timeout_s:
            self.claims.withdraw(hid)
            self.count("handovers_timed_out")
            self.decisions.append((now, "offer_withdrawn", hid))
            self.phase = Phase.CARRY
            self._settled_at = None
            self._go_to_table(now)
            return
        if d <= p.handover_range_m:
            if self.phase is Phase.DELIVER and self._settled(now, there, p.drop_dwell_s):
                self.phase = Phase.OFFERING
                self.offered_at = now
                self.claims.offer(hid, self.recipient)
                self.decisions.append((now, "offer", hid))
                self.count("offers")
            return
        self._settled_at = None
        if self.target_xy is None or math.dist(self._goal_ref, there) > 0.5 or now - self.path_sent_at > p.replan_s:
            self._go_to_human(now)

    # ------------------------------------------------------------------ decisions

    def candidates(self, now: float) -> list[Candidate]:
        fresh = {h: objs for h, (t, objs) in self.views.items() if now - t <= self.params.vpt_stale_s}
        ids = [
            hid
            for hid, s in self.table.states.items()
            if s.owner in ("", self.params.robot_id)
            and not self.drop.contains(self.table.position(hid))
            and now - self.refused.get(hid, -math.inf) > self.params.backoff_s
            and self._sphere(hid) is not None
        ]
        looks = combine_views(fresh, ids)
        out = []
        for hid in ids:
            occluded, cost = looks[hid]
            p = self.table.position(hid)
            out.append(Candidate(hid, (float(p[0]), float(p[1]), float(p[2])), occluded, cost))
        return out

    def choose(self, now: float) -> str | None:
        """The hologram this robot should fetch now (None: nothing to do)."""
        if self.pose is None:
            return None
        if self.params.needs_vpt and not any(now - t <= self.params.vpt_stale_s for t, _ in self.views.values()):
            return None
        me = self.params.robot_id
        xy = (float(self.pose[0, 3]), float(self.pose[1, 3]))
        ranked = rank_targets(self.candidates(now), self.params.rule, xy, self.params.costly)
        robots = dict(self.robots)
        robots[me] = xy
        current = {r: g for r, g in self.goals.items() if g and r in robots}
        if self.target:
            current[me] = self.target
        return allocate(robots, ranked, current).of(me)

    def tick(self, now: float) -> None:
        self.claims.tick(now)
        if self.game_watch is not None:
            self.game_watch.tick(now)
        if self._pending_cmd is not None and now + 1e-9 >= self._pending_cmd[0]:
            self.publish(self.key("robot.cmd", robot_id=self.params.robot_id), self._pending_cmd[1])
            self._pending_cmd = None
        if self.pose is None or not self.active or self.grid is None:
            return
        self._mend_phase(now)
        if self.phase is Phase.IDLE and self.carry.state is CarryState.IDLE:
            self._adopt_orphan(now)
        if self.carry.state is CarryState.CARRYING:
            pose = self.carry.follow(self.pose, now)
            if pose is not None:
                self.claims.move(self.carry.hologram_id, pose)
        if self.phase is Phase.IDLE or self.phase is Phase.GOTO:
            self._pursue(now)
        elif self.phase is Phase.SETTLE:
            self._settle_pick(now)
        elif self.phase is Phase.DELIVER or self.phase is Phase.OFFERING:
            self._hand_over(now)
        elif self.phase is Phase.CARRY:
            assert self.target_xy is not None
            d = math.hypot(self.pose[0, 3] - self.target_xy[0], self.pose[1, 3] - self.target_xy[1])
            if d < self.params.arrive_m:
                t = self.drop.center
                if self.instant or self._settled(now, (t[0], t[1]), self.params.drop_dwell_s):
                    if self.instant:
                        self._stop(now)
                    place = self.carry.put_down(place=self._table_spot(self.carry.hologram_id))
                    self.phase = Phase.RELEASING
                    self.claims.release(self.carry.hologram_id, place)
            elif now - self.path_sent_at > self.params.replan_s * 3:
                self._go_to_table(now)

    def _mend_phase(self, now: float) -> None:
        """Keep the phase in step with the carry: a hologram in hand is carried
        on, a claim or a release under way is waited for. A disagreement (a
        path nobody foresaw) is mended and counted here instead of leaving the
        robot to fail a new carry on every tick with the old one in hand."""
        c = self.carry.state
        if c is CarryState.CARRYING and self.phase not in (Phase.CARRY, Phase.DELIVER, Phase.OFFERING):
            self.count("phase_mended")
            self._deliver(now)
        elif c is CarryState.CLAIMING and self.phase is not Phase.CLAIMING:
            self.count("phase_mended")
            self.phase = Phase.CLAIMING
        elif c is CarryState.RELEASING and self.phase is not Phase.RELEASING:
            self.count("phase_mended")
            self.phase = Phase.RELEASING

    def _adopt_orphan(self, now: float) -> None:
        """A hologram the coordinator says this robot holds that it does not
        know of (it held it before a restart): claim it again, so the lease
        moves to this incarnation, and carry it on to the table."""
        for hid in self.claims.orphans(self.table.states.values()):
            if self.drop.contains(self.table.position(hid)):
                self.claims.release(hid)  # already delivered: let go of it
                continue
            assert self.pose is not None
            self.target = hid
            T_top = self.pose @ matrix_from_yaw(0.0, (0.0, 0.0, self.params.carry_height))
            self.carry.start(hid, self.pose, T_top)
            self.phase = Phase.CLAIMING
            self.claims.claim(hid)
            self.count("holds_adopted")
            self.decisions.append((now, "adopt", hid))
            return

    def _pursue(self, now: float) -> None:
        hid = self.choose(now)
        if hid is None:
            if self.phase is Phase.GOTO:
                self._stop(now)
            self._idle()
            return
        if hid != self.target:
            self.target = hid
            self.target_xy = None
            self.phase = Phase.GOTO
            self.decisions.append((now, "target", hid))
        assert self.pose is not None
        if self._reachable(hid):
            if self.instant:
                self._stop(now, hid)
                self._claim(hid)
            else:
                self.phase = Phase.SETTLE
                self._settled_at = None
                self._settle_pick(now)
            return
        goal = self._approach(hid)
        if goal is None:
            self.refused[hid] = now
            self._idle()
            return
        moved = self.target_xy is None or math.dist(goal, self.target_xy) > 0.3
        if moved or now - self.path_sent_at > self.params.replan_s:
            self.target_xy = goal
            if not self._plan_to(goal, hid, now):
                self.refused[hid] = now
                self._idle()

    def _claim(self, hid: str) -> None:
        assert self.pose is not None
        T_top = self.pose @ matrix_from_yaw(0.0, (0.0, 0.0, self.params.carry_height))
        self.carry.start(hid, self.pose, T_top)
        self.phase = Phase.CLAIMING
        self.claims.claim(hid)
        self.count("claims")

    def _settle_pick(self, now: float) -> None:
        """By the target: stop, face it, dwell, then claim (back to pursuing when it went)."""
        hid = self.target
        s = self.table.states.get(hid)
        if s is None or s.owner not in ("", self.params.robot_id) or not self._reachable(hid):
            self.phase = Phase.GOTO
            self._settled_at = None
            return
        p = self.table.position(hid)
        if self._settled(now, (float(p[0]), float(p[1])), self.params.pick_dwell_s):
            self._claim(hid)

    def health_counters(self) -> dict[str, float]:
        return {
            "phase_carry": float(self.phase in (Phase.CARRY, Phase.DELIVER, Phase.OFFERING)),
            "active": float(self.active),
        }


NODE = RobotAgent
