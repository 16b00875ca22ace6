"""``sim-human``: a simulated participant of the resource-collection game.

Wires :class:`sarw_edge.sim.human.HumanAgent` to the bus. Each tick
(``rate_hz``) the human moves, looks at the *true* scene with its own eyes
(the VPT core on the room and the coordinator's hologram table: never the
robot's VPT output) and acts through the coordinator like a headset app:

* publishes its true head on ``sim/human/<id>/truth`` (HeadPose in ``map``),
  which the ``sim-headset`` turns into what a headset reports and the
  ``sim-robot`` cameras see;
* claims (``OwnershipClaim``, agent kind human) through
  :class:`~sarw_edge.manipulation.ClaimLink`, publishes ``HologramMove`` while
  it holds a hologram, and releases it on the table;
* takes what a robot hands over: a hologram offered to it (``coord/ownership``
  offer events, as a headset shows them) is accepted through the coordinator
  once the human stands by the robot (``accept_offers``);
* with ``avoid_bodies``, keeps clear of the other humans' bodies (their
  ``sim/human/*/truth``) and the robots' (``sim/robot/*/truth``): the body radii
  plus a margin for how far the other moved since it was seen;
* starts acting at the game's start and stops at its end (``game/events``,
  or the referee's ``game/state`` when it starts mid-game), letting go of any
  hologram the coordinator says it held before a restart.

Its :class:`~sarw_edge.sim.traits.HumanTraits` are drawn from the node's seed
(``randomize``), or the table's central values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sarw_edge.errors import ConfigError
from sarw_edge.geometry import pose_msg_from_matrix
from sarw_edge.manipulation import ClaimLink, ClaimStatus, ClaimView
from sarw_edge.node.base import Node
from sarw_edge.node.game_watch import GameWatch
from sarw_edge.node.hologram_table import HologramTable
from sarw_edge.node.uses import GAME, TABLE, Uses, accepts, claims
from sarw_edge.params import file_param
from sarw_edge.protocol.frames import AgentKind, HeadPose, RobotPose
from sarw_edge.sim.bodies import Body
from sarw_edge.sim.eyes import Eyes
from sarw_edge.sim.human import AcceptIntent, ClaimIntent, HoloView, HumanAgent, MoveIntent, ReleaseIntent
from sarw_edge.sim.traits import HumanTraits, sample_traits
from sarw_edge.vpt.fov import Headset, fov_of
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.world import World


@dataclass(frozen=True)
class SimHumanParams:
    """``human_id`` must be one of the scenario's humans. ``eyes_resolution``:
    the size of the places the human remembers having seen (metres)."""

    human_id: str = "h1"
    #: a built-in scenario by name, or a scenario file
    scenario: str = file_param("paper-1h1r", lambda v, p: load_scenario(v), names=True)
    rate_hz: float = 5.0
    randomize: bool = True
    headset: Headset = Headset.HOLOLENS1
    eyes_resolution: float = 0.25
    #: how often the human looks (0: every tick); a crowd of simulated humans
    #: spends most of its time seeing, and a person takes in a scene in
    #: fixations of a few tenths of a second anyway
    look_hz: float = 0.0
    accept_offers: bool = True
    avoid_bodies: bool = True
    robot_radius: float = 0.177
    #: a robot drives at most 0.7 m/s and reports its pose at 5 Hz: 0.14 m
    robot_margin: float = 0.15
    #: another human walks up to 1.6 m/s, seen at 5 Hz: 0.32 m
    human_margin: float = 0.35


class SimHuman(Node[SimHumanParams]):
    KIND = "sim-human"
    Params = SimHumanParams
    USES = (
        TABLE
        + GAME
        + claims("{human_id}")
        + accepts("{human_id}")
        + Uses(
            publishes=("sim.human(human_id)", "hologram.move(agent_id={human_id})"),
            subscribes=("game.events", "sim.robot", "sim.human"),
        )
    )

    def start(self) -> None:
        p = self.params
        if p.rate_hz <= 0:
            raise ConfigError(f"rate_hz: expected > 0, got {p.rate_hz}", field="rate_hz")
        self.world = World.build(load_scenario(p.scenario))
        spec = next((h for h in self.world.scenario.humans if h.id == p.human_id), None)
        if spec is None:
            raise ConfigError(f"human_id: {p.human_id!r} is not a human of scenario {p.scenario!r}", field="human_id")
        self.traits = sample_traits(self.rng) if p.randomize else HumanTraits()
        eyes = Eyes(self.world, fov_of(p.headset), p.eyes_resolution)
        if p.look_hz < 0:
            raise ConfigError(f"look_hz: expected >= 0, got {p.look_hz}", field="look_hz")
        self.agent = HumanAgent(
            p.human_id,
            self.world,
            self.traits,
            spec.start,
            math.radians(spec.yaw_deg),
            self.rng,
            eyes,
            look_period=1.0 / p.look_hz if p.look_hz > 0 else 0.0,
        )
        self.table = HologramTable()
        self.table.attach(self)
        self.claims = ClaimLink(self, AgentKind.HUMAN, agent_id=p.human_id, on_change=self.on_claim)
        self.robots: dict[str, tuple[float, float]] = {}
        self.others: dict[str, tuple[float, float]] = {}
        if p.accept_offers or p.avoid_bodies:
            # where the robot really is (the human sees it), not where it thinks it is
            self.subscribe(self.pattern("sim.robot"), RobotPose, self.on_robot, latest=True)
        if p.avoid_bodies:
            self.subscribe(self.pattern("sim.human"), HeadPose, self.on_other, latest=True)
        # a human restarted mid-game asks the referee rather than wait for a start that has passed
        self.game_watch = GameWatch(self)
        self.tick_hz = p.rate_hz

    @property
    def started(self) -> bool:
        return self.game_watch.started

    @property
    def game_over(self) -> bool:
        return self.game_watch.ended

    def _release_orphans(self) -> None:
        """Holds of an earlier incarnation of this human (the coordinator still
        names it the owner): this one holds nothing, so it lets go of them."""
        for hid in self.claims.orphans(self.table.states.values()):
            self.claims.release(hid)
            self.count("orphans_released")

    def on_robot(self, key: str, frame: RobotPose) -> None:
        self.robots[frame.robot_id] = (frame.pose.position[0], frame.pose.position[1])

    def on_other(self, key: str, frame: HeadPose) -> None:
        if frame.human_id != self.params.human_id:
            self.others[frame.human_id] = (frame.pose.position[0], frame.pose.position[1])

    def _bodies(self) -> list[Body]:
        p = self.params
        r = self.traits.body_radius
        out = [Body(rid, x, y, r + p.robot_radius + p.robot_margin) for rid, (x, y) in self.robots.items()]
        out += [Body(hid, x, y, 2 * r + p.human_margin) for hid, (x, y) in self.others.items()]
        return out

    def _view(self) -> dict[str, HoloView]:
        return {hid: HoloView(self.table.matrix(hid), s.owner) for hid, s in self.table.states.items()}

    def on_claim(self, view: ClaimView) -> None:
        now = self.clock.now()
        if view.status is ClaimStatus.GRANTED:
            self.agent.on_claim(view.hologram_id, True, now, self._view())
            self.count("grabs")
        elif view.status is ClaimStatus.REFUSED:
            self.agent.on_claim(view.hologram_id, False, now, self._view())
            self.count("claims_refused")
        elif view.status is ClaimStatus.RELEASED:
            self.agent.on_released(view.hologram_id, True, now, self._view())
        elif view.status is ClaimStatus.LOST:
            self.agent.holding = ""
            self.agent.on_claim(view.hologram_id, False, now, self._view())

    def tick(self, now: float) -> None:
        self.claims.tick(now)
        self.game_watch.tick(now)
        if self.started and not self.agent.holding:
            self._release_orphans()
        self.publish(
            self.key("sim.human", human_id=self.params.human_id),
            HeadPose(
                self.header("map", stamp=now, stream="truth"),
                self.params.human_id,
                pose_msg_from_matrix(self.agent.T_map_head()),
            ),
        )
        if not self.started or not self.table.states:
            return
        p = self.params
        if p.avoid_bodies:
            self.agent.bodies = self._bodies()
        if p.accept_offers:
            self.agent.offers = self.claims.offers()
            self.agent.robots = dict(self.robots)
        for intent in self.agent.step(now, self._view(), self.game_over):
            if isinstance(intent, ClaimIntent):
                self.claims.claim(intent.hologram_id)
            elif isinstance(intent, MoveIntent):
                if self.claims.status(intent.hologram_id) is ClaimStatus.GRANTED:
                    self.claims.move(intent.hologram_id, pose_msg_from_matrix(intent.T_map_hologram))
            elif isinstance(intent, AcceptIntent):
                self.claims.accept(intent.hologram_id)
                self.count("accepts")
            elif isinstance(intent, ReleaseIntent):
                self.claims.release(intent.hologram_id, pose_msg_from_matrix(intent.T_map_hologram))
                self.count("releases")

    def health_counters(self) -> dict[str, float]:
        return {"collected": float(len(self.agent.collected)), "known": float(len(self.agent.known))}

    @property
    def trace(self) -> list[tuple[float, float, float]]:
        return self.agent.trace


NODE = SimHuman

__all__ = ["NODE", "SimHuman", "SimHumanParams", "np"]
