"""The robot's decisions in the shared workspace (paper III-E), as a pure state
machine: :meth:`RobotBrain.step` takes the time and a
:class:`~sarw_edge.robot.view.View` of what the robot knows and returns
:data:`~sarw_edge.robot.view.Intent` s (send a path, stop, claim, move,
release, offer, withdraw, count) for its node (``robot-agent``) to carry out.
Nothing in it is special to the simulation.

Decision, at each tick:

1. **Candidates**: holograms not on the table (the game's drop zone), held by
   nobody (or by this robot), not refused to it in the last ``backoff_s``.
2. **Rank** them with :func:`sarw_edge.planning.rank_targets` (``rule``; the
   paper's by default: occluded for the humans first, then the highest cost),
   from :func:`~sarw_edge.planning.priority.combine_views` of the fresh VPT.
3. **Split** them between the robots with
   :func:`~sarw_edge.planning.allocate` (every robot agent runs the same rule
   on the robots' poses and current goals); the coordinator's exclusive
   claims settle the rest.
4. **Plan** on the view's occupancy grid with the ``planner`` (A* by default)
   to a spot from which the interaction rule fires, and send the path
   (``goal_id`` the hologram).
5. When :class:`~sarw_edge.manipulation.GroundRule` fires (floor circles of
   the spheres, enlarged 20%), stop, claim; on the grant, carry it
   (:class:`~sarw_edge.manipulation.Carry`: on top of the robot at
   ``carry_height``, moved at ``move_hz``) to where ``delivery`` says:

   * ``handover`` (default; the paper's robot "carries holograms ... to the
     human agent"): drive to the nearest human (their eye in the VPT frames)
     until within ``handover_range_m``, offer it to them through the
     coordinator and wait until they accept (TRANSFERRED: theirs now). Not
     taken within ``handover_timeout_s``: withdraw, and deliver to the table;
   * ``table``: put it on a free spot of the table and release it.

A refused claim, a target with no approach or no path, and a second stall of
the base on one target (its goal status ``stalled``; the first one only
makes it plan again at once) each leave that hologram alone for
``backoff_s``. A hologram the coordinator says this robot holds that it never
claimed (it held it before a restart) is claimed again, through the same
path as any claim, and carried on; one already on the table is let go.

Motion as the navigation stack runs it (the robot's traits,
:mod:`sarw_edge.sim.traits`): a new path reaches the base ``plan_delay_s``
after the decision; the path is replanned every ``replan_s``; before a pick,
an offer or a drop the robot stops, turns to face its target within
``yaw_tolerance`` (``inf``: no turn) and waits ``pick_dwell_s`` /
``drop_dwell_s``. With ``avoid_bodies`` the planner keeps the humans' bodies
(``human_radius``) and the other robots' out of its paths.

The carry is the one state: :attr:`RobotBrain.phase` is derived from it (and
from what the robot goes for while it carries nothing), never kept beside it.
"""

from __future__ import annotations

import math
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import PlanningError
from sarw_edge.geometry import matrix_from_pose_msg, matrix_from_yaw, pose_msg_from_matrix
from sarw_edge.manipulation import Carry, CarryState, ClaimStatus, ClaimView, GroundRule
from sarw_edge.planning import Candidate, OccupancyGrid, allocate, rank_targets
from sarw_edge.planning.planner import planner_by_name
from sarw_edge.planning.priority import combine_views
from sarw_edge.protocol.frames import GoalState, GoalStatus, Pose
from sarw_edge.robot.params import Delivery, RobotAgentParams
from sarw_edge.robot.view import (
    Claim,
    Count,
    Intent,
    MoveHologram,
    Offer,
    Release,
    SendPath,
    Stop,
    View,
    Withdraw,
)
from sarw_edge.workspace.game import Game

FloatArray = NDArray[np.float64]


class Phase(StrEnum):
    """What the robot does, read off the carry (:attr:`RobotBrain.phase`)."""

    IDLE = "idle"
    GOTO = "goto"
    #: stopped by a hologram: turning to it, waiting the pick's dwell
    SETTLE = "settle"
    CLAIMING = "claiming"
    CARRY = "carry"
    #: carrying to a human for a hand-over
    DELIVER = "deliver"
    #: offered to the human, waiting for them to take it
    OFFERING = "offering"
    RELEASING = "releasing"


class RobotBrain:
    """One robot's decisions (see the module docstring). ``decisions``: what it
    decided, ``(t, kind, hologram_id)``; ``refused``: holograms left alone
    since ``t``."""

    def __init__(self, params: RobotAgentParams, game: Game) -> None:
        p = self.params = params
        self.drop = game.drop_zone
        self.n_slots = game.n_slots
        self.planner = planner_by_name(p.planner)
        self.rule = GroundRule(radius=p.sphere_radius)
        self.carry = Carry(rate_hz=p.move_hz)
        #: no stop, no turn, no dwell: the claim goes out the moment the rule fires
        self.instant = p.pick_dwell_s <= 0 and p.drop_dwell_s <= 0 and not math.isfinite(p.yaw_tolerance)
        #: the hologram it goes for ("": none)
        self.target = ""
        #: by the target, carrying nothing: stopping, turning to it, dwelling
        self.settling = False
        #: where it drives (by the target, the recipient or the table)
        self.target_xy: tuple[float, float] | None = None
        #: the human it carries the hologram to ("": to the table)
        self.recipient = ""
        #: when it offered the hologram to the recipient (inf: not yet)
        self.offered_at = math.inf
        self.path_sent_at = -math.inf
        self.refused: dict[str, float] = {}
        self.stalls: dict[str, int] = {}
        self.decisions: list[tuple[float, str, str]] = []
        self._goal_ref: tuple[float, float] = (math.inf, math.inf)
        self._settled_at: float | None = None
        self._v = View()
        self._out: list[Intent] = []

    @property
    def phase(self) -> Phase:
        """The carry's state, and, carrying nothing, whether it goes for a
        hologram (and is settling by it); carrying, whom to."""
        c = self.carry.state
        if c is CarryState.CLAIMING:
            return Phase.CLAIMING
        if c is CarryState.RELEASING:
            return Phase.RELEASING
        if c is CarryState.CARRYING:
            if not self.recipient:
                return Phase.CARRY
            return Phase.OFFERING if math.isfinite(self.offered_at) else Phase.DELIVER
        if not self.target:
            return Phase.IDLE
        return Phase.SETTLE if self.settling else Phase.GOTO

    def step(self, now: float, view: View) -> list[Intent]:
        """Answer the view's news; with ``view.tick``, make the tick's decisions."""
        self._v, self._out = view, []
        try:
            for news in view.news:
                if isinstance(news, ClaimView):
                    self._on_claim(now, news)
                else:
                    self._on_goal_status(now, news)
            if view.tick:
                self._tick(now)
            return self._out
        finally:
            self._v, self._out = View(), []

    # ------------------------------------------------------------------ news

    def _on_claim(self, now: float, view: ClaimView) -> None:
        """Only news of the hologram carried (or being claimed, or put down)
        moves the carry on: a late answer about another one (a claim that timed
        out while the coordinator was cut off, a lease that ended on a hologram
        offered before) is noted and nothing more, so the hologram in hand is
        never dropped for it."""
        hid = view.hologram_id
        ours = bool(self.carry.hologram_id) and hid == self.carry.hologram_id
        if view.status is ClaimStatus.REFUSED:
            self.refused[hid] = now
            self._out.append(Count("claims_refused"))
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
            self._out.append(Count("delivered"))
            self._idle()
        elif view.status is ClaimStatus.TRANSFERRED:
            self.carry.lost()  # the human has it now
            self.decisions.append((now, "handed_over", hid))
            self._out.append(Count("handed_over"))
            self._idle()
        elif view.status is ClaimStatus.LOST:
            self.carry.lost()
            self.decisions.append((now, "lost", hid))
            self._idle()

    def _on_goal_status(self, now: float, frame: GoalStatus) -> None:
        """A base that makes no progress: plan again now; twice on one target: leave it a while."""
        if frame.state is not GoalState.STALLED or not frame.goal_id:
            return
        self._out.append(Count("goals_stalled"))
        self.path_sent_at = -math.inf
        n = self.stalls[frame.goal_id] = self.stalls.get(frame.goal_id, 0) + 1
        if n >= 2 and self.phase is Phase.GOTO and frame.goal_id == self.target:
            self.stalls.pop(frame.goal_id)
            self.refused[frame.goal_id] = now
            self._stop()
            self._idle()

    def _idle(self) -> None:
        self.target = ""
        self.settling = False
        self.target_xy = None
        self.recipient = ""
        self.offered_at = math.inf
        self._settled_at = None

    # ------------------------------------------------------------------ the view's geometry

    @property
    def _pose(self) -> FloatArray:
        assert self._v.pose is not None
        return self._v.pose

    @property
    def _grid(self) -> OccupancyGrid:
        assert self._v.grid is not None
        return self._v.grid

    def _matrix(self, hid: str) -> FloatArray:
        return matrix_from_pose_msg(self._v.holograms[hid].pose)

    def _position(self, hid: str) -> FloatArray:
        return np.asarray(self._v.holograms[hid].pose.position, dtype=np.float64)

    def _sphere(self, hid: str) -> tuple[FloatArray, float] | None:
        s = self._v.holograms.get(hid)
        if s is None:
            return None
        m = self._v.spheres.get(s.model_hash)
        if m is None:
            return None
        return np.asarray(m.center, dtype=np.float64), float(m.radius)

    def _reachable(self, hid: str) -> bool:
        sph = self._sphere(hid)
        if sph is None or self._v.pose is None:
            return False
        c, r = sph
        ok = self.rule.reachable(self._v.pose, self._matrix(hid)[None], c[None], np.array([r]))
        return bool(ok[0])

    def _nearest(self, cells: FloatArray) -> tuple[float, float]:
        k = int(np.argmin(np.hypot(cells[:, 0] - self._pose[0, 3], cells[:, 1] - self._pose[1, 3])))
        return (float(cells[k, 0]), float(cells[k, 1]))

    def _planning_grid(self) -> OccupancyGrid:
        """The grid, with the humans' and the other robots' bodies when avoiding them."""
        p = self.params
        if not p.avoid_bodies:
            return self._grid
        r = p.robot_radius + p.inflation_margin
        discs = [(x, y, p.human_radius + r) for x, y in self._v.humans.values()]
        discs += [(x, y, p.robot_radius + r) for rid, (x, y) in self._v.robots.items() if rid != p.robot_id]
        return self._grid.with_discs(discs)

    # ------------------------------------------------------------------ motion

    def _send_path(self, waypoints: FloatArray, goal_id: str, now: float) -> None:
        path = tuple((float(x), float(y), 0.0) for x, y in waypoints)
        self.path_sent_at = now
        self._out.append(SendPath(path, goal_id, self.params.plan_delay_s))

    def _stop(self, goal_id: str = "", angular: float = 0.0) -> None:
        self._out.append(Stop(goal_id, angular))

    def _plan_to(self, goal: tuple[float, float], goal_id: str, now: float) -> bool:
        start = (float(self._pose[0, 3]), float(self._pose[1, 3]))
        try:
            path = self.planner.plan(self._planning_grid(), start, goal)
        except PlanningError:
            self._out.append(Count("no_path"))
            return False
        self._send_path(path.waypoints[1:] if len(path.waypoints) > 1 else path.waypoints, goal_id, now)
        return True

    def _settled(self, now: float, face: tuple[float, float] | None, dwell: float) -> bool:
        """Stop, turn to face ``face`` within ``yaw_tolerance``, wait ``dwell``:
        True once done (call every tick until then)."""
        pose, p = self._pose, self.params
        if face is not None and math.isfinite(p.yaw_tolerance):
            yaw = math.atan2(pose[1, 0], pose[0, 0])
            err = (math.atan2(face[1] - pose[1, 3], face[0] - pose[0, 3]) - yaw + math.pi) % (2 * math.pi) - math.pi
            if abs(err) > p.yaw_tolerance:
                self._stop(angular=max(-math.pi, min(math.pi, 2.0 * err)))  # the base clips it to its limits
                self._settled_at = None
                return False
        if self._settled_at is None:
            self._stop()
            self._settled_at = now
        if abs(self._v.speed[0]) > 0.02 or abs(self._v.speed[1]) > 0.05:
            self._settled_at = now  # still braking or turning: the dwell starts at rest
            return False
        return now - self._settled_at >= dwell

    # ------------------------------------------------------------------ choosing

    def candidates(self, now: float) -> list[Candidate]:
        p = self.params
        fresh = {h: objs for h, (t, objs) in self._v.vpt.items() if now - t <= p.vpt_stale_s}
        ids = [
            hid
            for hid, s in self._v.holograms.items()
            if s.owner in ("", p.robot_id)
            and not self.drop.contains(self._position(hid))
            and now - self.refused.get(hid, -math.inf) > p.backoff_s
            and self._sphere(hid) is not None
        ]
        looks = combine_views(fresh, ids)
        out = []
        for hid in ids:
            occluded, cost = looks[hid]
            pos = self._position(hid)
            out.append(Candidate(hid, (float(pos[0]), float(pos[1]), float(pos[2])), occluded, cost))
        return out

    def choose(self, now: float) -> str | None:
        """The hologram this robot should fetch now (None: nothing to do)."""
        p, v = self.params, self._v
        if v.pose is None:
            return None
        if p.needs_vpt and not any(now - t <= p.vpt_stale_s for t, _ in v.vpt.values()):
            return None
        me = p.robot_id
        xy = (float(v.pose[0, 3]), float(v.pose[1, 3]))
        ranked = rank_targets(self.candidates(now), p.rule, xy, p.costly)
        robots = dict(v.robots)
        robots[me] = xy
        current = {r: g for r, g in v.goals.items() if g and r in robots}
        if self.target:
            current[me] = self.target
        return allocate(robots, ranked, current).of(me)

    # ------------------------------------------------------------------ the tick

    def _tick(self, now: float) -> None:
        v = self._v
        if v.pose is None or not v.started or v.grid is None:
            return
        if self.phase is Phase.IDLE:
            self._adopt_orphan(now)
        if self.carry.state is CarryState.CARRYING:
            pose = self.carry.follow(v.pose, now)
            if pose is not None:
                self._out.append(MoveHologram(self.carry.hologram_id, pose))
        phase = self.phase
        if phase is Phase.IDLE or phase is Phase.GOTO:
            self._pursue(now)
        elif phase is Phase.SETTLE:
            self._settle_pick(now)
        elif phase is Phase.DELIVER or phase is Phase.OFFERING:
            self._hand_over(now)
        elif phase is Phase.CARRY:
            self._to_table(now)

    def _adopt_orphan(self, now: float) -> None:
        """A hologram the coordinator says this robot holds that it does not
        know of (it held it before a restart): claim it again, so the lease
        moves to this incarnation, and carry it on."""
        for hid in self._v.orphans:
            if self.drop.contains(self._position(hid)):
                self._out.append(Release(hid))  # already delivered: let go of it
                continue
            self.target = hid
            self._claim(hid, "holds_adopted")
            self.decisions.append((now, "adopt", hid))
            return

    def _pursue(self, now: float) -> None:
        hid = self.choose(now)
        if hid is None:
            if self.phase is Phase.GOTO:
                self._stop()
            self._idle()
            return
        if hid != self.target:
            self.target = hid
            self.target_xy = None
            self.settling = False
            self.decisions.append((now, "target", hid))
        if self._reachable(hid):
            if self.instant:
                self._stop(hid)
                self._claim(hid)
            else:
                self.settling = True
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

    def _approach(self, hid: str) -> tuple[float, float] | None:
        """A free spot from which the interaction rule fires, nearest the robot."""
        sph = self._sphere(hid)
        if sph is None or self._v.pose is None or self._v.grid is None:
            return None
        c, r = sph
        centre = self._matrix(hid) @ np.append(c, 1.0)
        reach = (1.0 + self.rule.enlarge) * (self.rule.radius + r) - self.params.reach_margin
        cells = self._planning_grid().free_cells_within(float(centre[0]), float(centre[1]), reach)
        if len(cells) == 0:
            return None
        return self._nearest(cells)

    def _claim(self, hid: str, counter: str = "claims") -> None:
        """Claim ``hid``, to carry it on top of the robot once granted."""
        T_top = self._pose @ matrix_from_yaw(0.0, (0.0, 0.0, self.params.carry_height))
        self.carry.start(hid, self._pose, T_top)
        self.settling = False
        self._out += [Claim(hid), Count(counter)]

    def _settle_pick(self, now: float) -> None:
        """By the target: stop, face it, dwell, then claim (back to pursuing when it went)."""
        hid = self.target
        s = self._v.holograms.get(hid)
        if s is None or s.owner not in ("", self.params.robot_id) or not self._reachable(hid):
            self.settling = False
            self._settled_at = None
            return
        pos = self._position(hid)
        if self._settled(now, (float(pos[0]), float(pos[1])), self.params.pick_dwell_s):
            self._claim(hid)

    # ------------------------------------------------------------------ delivering

    def _deliver(self, now: float) -> None:
        """Carry the granted hologram on: to the nearest human (hand-over), else to the table."""
        self._settled_at = None
        humans, pose = self._v.humans, self._v.pose
        if self.params.delivery is Delivery.HANDOVER and humans and pose is not None:
            xy = (float(pose[0, 3]), float(pose[1, 3]))
            self.recipient = min(humans, key=lambda h: (math.dist(humans[h], xy), h))
            self._go_to_human(now)
            return
        self.recipient = ""
        self._go_to_table(now)

    def _go_to_human(self, now: float) -> None:
        """A free spot within the hand-over range of the recipient, nearest the robot."""
        hx, hy = self._v.humans[self.recipient]
        cells = self._planning_grid().free_cells_within(hx, hy, self.params.handover_range_m - 0.1)
        if len(cells) == 0:
            return  # nowhere to stand by them now: try again at the next replan
        self.target_xy = self._nearest(cells)
        self._goal_ref = (hx, hy)
        self._plan_to(self.target_xy, self.carry.hologram_id, now)

    def _hand_over(self, now: float) -> None:
        """DELIVER: drive to the recipient; by them, stop, face them, offer. OFFERING:
        stay by them until they take it (TRANSFERRED), or give up after the timeout."""
        p = self.params
        hid = self.carry.hologram_id
        me = (float(self._pose[0, 3]), float(self._pose[1, 3]))
        there = self._v.humans.get(self.recipient)
        if there is None:
            return
        if self.phase is Phase.OFFERING and now - self.offered_at > p.handover_timeout_s:
            self._out += [Withdraw(hid), Count("handovers_timed_out")]
            self.decisions.append((now, "offer_withdrawn", hid))
            self.recipient, self.offered_at = "", math.inf  # to the table
            self._settled_at = None
            self._go_to_table(now)
            return
        if math.dist(me, there) <= p.handover_range_m:
            if self.phase is Phase.DELIVER and self._settled(now, there, p.drop_dwell_s):
                self.offered_at = now
                self._out += [Offer(hid, self.recipient), Count("offers")]
                self.decisions.append((now, "offer", hid))
            return
        self._settled_at = None
        if self.target_xy is None or math.dist(self._goal_ref, there) > 0.5 or now - self.path_sent_at > p.replan_s:
            self._go_to_human(now)

    def _go_to_table(self, now: float) -> None:
        if self._v.pose is None:
            return
        t = self.drop
        cells = self._grid.free_cells_within(t.center[0], t.center[1], t.radius + 0.45)
        if len(cells) == 0:
            cells = self._grid.free_cells_within(t.center[0], t.center[1], 2.0)
        self.target_xy = self._nearest(cells)
        if not self._plan_to(self.target_xy, self.carry.hologram_id, now):
            self._send_path(np.array([self.target_xy]), self.carry.hologram_id, now)

    def _to_table(self, now: float) -> None:
        """CARRY: drive to the table; there, stop, face it, dwell, put it down on a free spot."""
        p = self.params
        assert self.target_xy is not None
        d = math.hypot(self._pose[0, 3] - self.target_xy[0], self._pose[1, 3] - self.target_xy[1])
        if d < p.arrive_m:
            t = self.drop.center
            if self.instant or self._settled(now, (t[0], t[1]), p.drop_dwell_s):
                if self.instant:
                    self._stop()
                place = self.carry.put_down(place=self._table_spot(self.carry.hologram_id))
                self._out.append(Release(self.carry.hologram_id, place))
        elif now - self.path_sent_at > p.replan_s * 3:
            self._go_to_table(now)

    def _table_spot(self, hid: str) -> Pose:
        on = [self._position(h) for h in self._v.holograms if h != hid and self.drop.contains(self._position(h))]
        n = self.n_slots
        yaw = math.atan2(self._pose[1, 0], self._pose[0, 0])
        for k in reversed(range(n)):  # robots fill the table from the other end than humans
            spot = np.asarray(self.drop.slot(k, n))
            if all(math.hypot(*(spot[:2] - q[:2])) > 0.12 for q in on):
                return pose_msg_from_matrix(matrix_from_yaw(yaw, spot))
        return pose_msg_from_matrix(matrix_from_yaw(yaw, self.drop.slot(n - 1, n)))
