"""``robot-agent``: the robot's decisions in the shared workspace (paper III-E)
on the bus: :class:`sarw_edge.robot.RobotBrain` decides (its docstring says
how); this node tells it what the robot knows and carries out its intents.
Nothing in it is special to the simulation.

In: every human's ``human/*/vpt/objects``, the coordinator's hologram table
and the models' bytes (``model/<hash>``: their spheres), ``robot/*/pose``,
the other robots' goals (``robot/*/cmd``), ``robot/<id>/goal_status``,
``coord/ownership``, the game's start (``wait_for_start``). Out: paths on
``robot/<id>/cmd`` (``goal_id`` the hologram; held ``plan_delay_s``), claims,
offers, releases and moves through :class:`~sarw_edge.manipulation.ClaimLink`.

The grid (:mod:`sarw_edge.robot.grids`) comes from ``map_source``: ``map``
(default: the robot's prebuilt map, the paper's RTAB-Map, from the file
``map`` names: a map_server YAML, a room mesh with ``mesh_up`` its up axis,
or a scenario; :mod:`sarw_edge.workspace.maps`), ``spatial-mesh`` (the
headsets' ``human/*/mesh``, moved into ``map`` with ``human/*/alignment``;
it waits for one) or ``topic`` (the robot's own OccupancyMap on
``robot/<id>/map``, e.g. through the ``ros2-bridge``). The game is the file
``game`` names, or, empty, the map's scenario; ``sarw-edge check`` loads both.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ConfigError
from sarw_edge.geometry import matrix_from_pose_msg
from sarw_edge.holograms.cache import ModelCache
from sarw_edge.holograms.sphere import Sphere
from sarw_edge.manipulation import CarryState, ClaimLink, ClaimView
from sarw_edge.node.base import Node
from sarw_edge.node.game_watch import GameWatch
from sarw_edge.node.hologram_table import HologramTable
from sarw_edge.node.uses import GAME, TABLE, Uses, claims, offers
from sarw_edge.planning import OccupancyGrid
from sarw_edge.protocol.frames import (
    AgentKind,
    Alignment,
    Frame,
    GoalStatus,
    ModelBlob,
    OccupancyMap,
    RobotCommand,
    RobotPose,
    SpatialMesh,
    VptObject,
    VptObjects,
)
from sarw_edge.robot import RobotAgentParams, RobotBrain, View, game_of
from sarw_edge.robot import view as intents
from sarw_edge.robot.grids import map_grid, mesh_grid, room_grid

__all__ = ["NODE", "RobotAgent", "RobotAgentParams"]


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
        self.brain = RobotBrain(p, game_of(p))
        self.grid: OccupancyGrid | None = None
        self.alignments: dict[str, NDArray[np.float64]] = {}
        if p.map_source == "map":
            self.grid, kind = room_grid(p)
            self.count(f"map_{kind.replace('-', '_')}")
        elif p.map_source == "topic":
            self.subscribe(self.key("robot.map", robot_id=p.robot_id), OccupancyMap, self.on_map, latest=True)
        else:
            self.subscribe(self.pattern("human.mesh"), SpatialMesh, self.on_mesh)
            self.subscribe(self.pattern("human.alignment"), Alignment, self.on_alignment)
        self.models = ModelCache()
        self.spheres: dict[str, Sphere] = {}
        self._model_wait: dict[str, float] = {}
        self.table = HologramTable(on_change=lambda _: self._fetch_models())
        self.table.attach(self)
        self.claims = ClaimLink(self, AgentKind.ROBOT, agent_id=p.robot_id, on_change=self.on_claim)
        self.views: dict[str, tuple[float, Sequence[VptObject]]] = {}
        self.robots: dict[str, tuple[float, float]] = {}
        self.goals: dict[str, str] = {}
        self.humans: dict[str, tuple[float, float]] = {}
        self.pose: NDArray[np.float64] | None = None
        self.speed = (0.0, 0.0)
        #: a path decided and not yet passed to the base (``plan_delay_s``): (when, command)
        self._held: tuple[float, RobotCommand] | None = None
        self.subscribe(self.pattern("human.vpt.objects"), VptObjects, self.on_vpt)
        self.subscribe(self.pattern("robot.pose"), RobotPose, self.on_pose, latest=True)
        self.subscribe(self.pattern("robot.cmd"), RobotCommand, self.on_cmd)
        self.subscribe(self.key("robot.goal_status", robot_id=p.robot_id), GoalStatus, self.on_goal_status)
        self._map_version: tuple[object, ...] | None = None
        # a robot restarted mid-game asks the referee rather than wait for a start that has passed
        self.game_watch = GameWatch(self) if p.wait_for_start else None
        self.tick_hz = p.rate_hz

    @property
    def active(self) -> bool:
        return self.game_watch is None or self.game_watch.started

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
        T = None if frame.header.frame_id == "map" else self.alignments.get(frame.human_id)
        if T is None and frame.header.frame_id != "map":
            self.count("meshes_waiting_alignment")
            return
        grid = mesh_grid(frame, T, self.params)
        if grid is not None:
            self.grid = grid
            self.count("meshes")

    def on_map(self, key: str, frame: OccupancyMap) -> None:
        """The robot's own map (the same map again changes nothing)."""
        version = (frame.resolution, frame.origin.position, frame.cells.shape, hash(frame.cells.tobytes()))
        if version != self._map_version:
            self.grid, self._map_version = map_grid(frame, self.params), version
            self.count("maps")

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
                self.spheres[frame.model_hash] = self.models.load_blob(frame).sphere
                self.count("models_loaded")

    def on_claim(self, view: ClaimView) -> None:
        self._act(self.clock.now(), (view,))

    def on_goal_status(self, key: str, frame: GoalStatus) -> None:
        self._act(self.clock.now(), (frame,))

    def tick(self, now: float) -> None:
        self.claims.tick(now)
        if self.game_watch is not None:
            self.game_watch.tick(now)
        if self._held is not None and now + 1e-9 >= self._held[0]:
            self.publish(self.key("robot.cmd", robot_id=self.params.robot_id), self._held[1])
            self._held = None
        self._act(now, ())

    def _act(self, now: float, news: tuple[ClaimView | GoalStatus, ...]) -> None:
        """Step the brain with what the node knows (the news only, or the tick's decisions); carry out its intents."""
        tick = not news
        view = View(
            pose=self.pose,
            speed=self.speed,
            grid=self.grid,
            holograms=self.table.states,
            spheres=self.spheres,
            robots=self.robots,
            goals=self.goals,
            humans=self.humans,
            vpt=self.views,
            started=self.active,
            orphans=self.claims.orphans(self.table.states.values()) if tick else (),
            news=news,
            tick=tick,
        )
        rid = self.params.robot_id
        key = self.key("robot.cmd", robot_id=rid)
        for i in self.brain.step(now, view):
            if isinstance(i, intents.SendPath):
                hdr = self.header("map", stamp=now, stream="cmd")
                cmd = RobotCommand(hdr, rid, list(i.path), self.params.max_speed, goal_id=i.goal_id)
                if i.delay_s > 0:
                    self._held = (now + i.delay_s, cmd)  # the base gets it at its controller's next cycle
                else:
                    self.publish(key, cmd)
            elif isinstance(i, intents.Stop):
                self._held = None
                hdr = self.header("map", stamp=now, stream="cmd")
                self.publish(key, RobotCommand(hdr, rid, [], angular=i.angular, goal_id=i.goal_id))
            elif isinstance(i, intents.Claim):
                self.claims.claim(i.hologram_id)
            elif isinstance(i, intents.MoveHologram):
                self.claims.move(i.hologram_id, i.pose)
            elif isinstance(i, intents.Release):
                self.claims.release(i.hologram_id, i.pose)
            elif isinstance(i, intents.Offer):
                self.claims.offer(i.hologram_id, i.to_agent)
            elif isinstance(i, intents.Withdraw):
                self.claims.withdraw(i.hologram_id)
            else:
                self.count(i.name)

    def health_counters(self) -> dict[str, float]:
        return {"phase_carry": float(self.brain.carry.state is CarryState.CARRYING), "active": float(self.active)}


NODE = RobotAgent
