"""``claimer``: a tool node that claims one hologram and carries it.

For tests, benchmarks and demos of shared manipulation: it plays an agent
(``kind`` robot or human) that, ``claim_after_s`` after it starts or at the
clock time ``claim_at`` (once it has seen the hologram's state), claims ``hologram`` through
:class:`~sarw_edge.manipulation.ClaimLink`; when granted it carries it with
:class:`~sarw_edge.manipulation.Carry`, its own pose sliding along +x at
``speed`` m/s, publishing ``HologramMove`` at ``carry_hz``; after
``release_after_s`` of carrying (0: never) it puts it down. Its health
counters say ``granted``, ``refused``, ``lost``, ``released`` (0 or 1) and
``moves_sent``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sarw_edge.errors import ConfigError
from sarw_edge.geometry.transforms import matrix_from_pose_msg
from sarw_edge.manipulation import Carry, CarryState, ClaimLink, ClaimStatus, ClaimView
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses, claims
from sarw_edge.protocol.frames import AgentKind, Frame, HologramStates, Pose


@dataclass(frozen=True)
class ClaimerParams:
    hologram: str
    kind: AgentKind = AgentKind.ROBOT
    priority: int = 0
    claim_after_s: float = 0.0
    #: claim at this clock time instead (0: unused), so agents in several
    #: processes claim at one instant
    claim_at: float = 0.0
    carry_hz: float = 30.0
    speed: float = 0.2
    release_after_s: float = 0.0
    tick_hz: float = 50.0
    retry_s: float = 0.03


class Claimer(Node[ClaimerParams]):
    KIND = "claimer"
    Params = ClaimerParams
    USES = claims("{@node}") + Uses(
        publishes=("hologram.move(agent_id={@node})",), subscribes=("holograms.state",), queries=("coord.snapshot",)
    )

    def start(self) -> None:
        if self.params.tick_hz <= 0:
            raise ConfigError(f"tick_hz: expected > 0, got {self.params.tick_hz}", field="tick_hz")
        self.tick_hz = self.params.tick_hz
        self.carry = Carry(self.params.carry_hz)
        self.link = ClaimLink(
            self, self.params.kind, self.params.priority, on_change=self.on_claim, retry_s=self.params.retry_s
        )
        self.holo_pose: Pose | None = None
        self.t0 = self.clock.now()
        self.carry_since = 0.0
        self.claimed = False
        self.outcome: ClaimView | None = None
        for name in ("granted", "refused", "lost", "released", "moves_sent"):
            self.counters[name] = 0.0
        self.subscribe(self.pattern("holograms.state"), HologramStates, self.on_states)
        self._snapshot_at = -1.0

    def _ask_snapshot(self, now: float) -> None:
        """Late joiner: ask the coordinator for the table (again each second until seen)."""
        self._snapshot_at = now

        def on_reply(replies: list[tuple[str, Frame]]) -> None:
            for k, f in replies:
                if isinstance(f, HologramStates):
                    self.on_states(k, f)

        self.request(self.key("coord.snapshot"), None, on_reply)

    def robot_pose(self, now: float) -> Pose:
        return Pose((self.params.speed * (now - self.t0), 0.0, 0.0))

    def on_states(self, key: str, frame: HologramStates) -> None:
        for s in frame.states:
            if s.hologram_id == self.params.hologram and not s.removed:
                self.holo_pose = s.pose

    def on_claim(self, view: ClaimView) -> None:
        self.outcome = view
        now = self.clock.now()
        if view.status is ClaimStatus.GRANTED and self.carry.state is CarryState.CLAIMING:
            self.carry.granted()
            self.carry_since = now
            self.counters["granted"] = 1.0
        elif view.status is ClaimStatus.REFUSED and self.carry.state is CarryState.CLAIMING:
            self.carry.refused()
            self.counters["refused"] = 1.0
        elif view.status is ClaimStatus.LOST:
            self.carry.lost()
            self.counters["lost"] = 1.0
        elif view.status is ClaimStatus.RELEASED and self.carry.state is CarryState.RELEASING:
            self.carry.released()
            self.counters["released"] = 1.0

    def tick(self, now: float) -> None:
        self.link.tick(now)
        p = self.params
        if self.holo_pose is None and (self._snapshot_at < 0 or now - self._snapshot_at >= 1.0):
            self._ask_snapshot(now)
        due = now >= p.claim_at if p.claim_at > 0 else now - self.t0 >= p.claim_after_s
        if not self.claimed and self.holo_pose is not None and due:
            self.claimed = True
            self.carry.start(
                p.hologram, matrix_from_pose_msg(self.robot_pose(now)), matrix_from_pose_msg(self.holo_pose)
            )
            self.link.claim(p.hologram)
        if self.carry.state is CarryState.CARRYING:
            robot = matrix_from_pose_msg(self.robot_pose(now))
            if p.release_after_s > 0 and now - self.carry_since >= p.release_after_s:
                self.link.release(p.hologram, self.carry.put_down(robot))
                return
            pose = self.carry.follow(robot, now)
            if pose is not None and np.all(np.isfinite(pose.position)):
                self.link.move(p.hologram, pose)
                self.count("moves_sent")


NODE = Claimer
