"""The robot agent's parameters (:class:`sarw_edge.robot.brain.RobotBrain` has
the decisions they steer; ``robot-agent`` the node that runs it)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from sarw_edge.errors import ConfigError
from sarw_edge.params import file_param
from sarw_edge.planning import TaskPriority
from sarw_edge.workspace.files import is_scenario_source, load_game, load_map
from sarw_edge.workspace.game import Game


class Delivery(StrEnum):
    """Where a carried hologram goes: to the nearest human, or onto the table."""

    HANDOVER = "handover"
    TABLE = "table"


def check_map(value: str, p: RobotAgentParams) -> None:
    """A map that loads; none only when the map comes from elsewhere (``map_source``)."""
    if value:
        load_map(value, p.mesh_up)
    elif p.map_source == "map":
        raise ConfigError("map: needed with map_source 'map'", field="map")


def _check_game(value: str, p: RobotAgentParams) -> None:
    game_of(p)


def game_of(p: RobotAgentParams) -> Game:
    """The game file's game, or the map's when the map is a scenario."""
    if p.game:
        return load_game(p.game)
    if p.map and is_scenario_source(p.map):
        return load_game(p.map)
    raise ConfigError(f"game: needed: the map {p.map!r} is not a scenario, so it names no game", field="game")


@dataclass(frozen=True)
class RobotAgentParams:
    """``sphere_radius``: the robot's circumscribed sphere for the interaction
    rule (a TurtleBot2 with its Kinect: about 0.3 m). ``z_band``: heights of
    the map that block the base (floor excluded, up to the robot's top)."""

    robot_id: str = "r1"
    #: a map_server YAML, a mesh file or a scenario (see :mod:`sarw_edge.kinds.robot_agent`)
    map: str = file_param("paper-1h1r", check_map, names=True)
    #: a game file or a scenario; empty: the map's
    game: str = file_param("", _check_game, names=True)
    #: which axis of a mesh map is up: auto (y for glTF, z otherwise), y or z
    mesh_up: str = "auto"
    rate_hz: float = 5.0
    rule: TaskPriority = TaskPriority.HARDEST_NEAREST
    #: the cost from which a hologram is costly for the humans (rule hardest-nearest)
    costly: float = 0.5
    planner: str = "astar"
    grid_resolution: float = 0.1
    robot_radius: float = 0.177
    inflation_margin: float = 0.05
    z_band: tuple[float, float] = (0.05, 0.6)
    sphere_radius: float = 0.3
    carry_height: float = 0.5
    move_hz: float = 10.0
    max_speed: float = 0.0
    replan_s: float = 3.0
    backoff_s: float = 5.0
    vpt_stale_s: float = 3.0
    #: metres inside the interaction distance that the approach spot keeps
    reach_margin: float = 0.03
    #: act only once the game started (a ``game/events`` ``start``, or the
    #: referee's ``game/state`` for a robot that starts mid-game), else at once
    wait_for_start: bool = False
    #: "map", "spatial-mesh" or "topic" (see :mod:`sarw_edge.kinds.robot_agent`)
    map_source: str = "map"
    delivery: Delivery = Delivery.HANDOVER
    #: the personal-distance zone (Hall 1966: 0.46-1.2 m): close enough for the
    #: human to step up and take it; a modelling choice
    handover_range_m: float = 1.0
    #: modelling choice: how long an offer stands before the robot takes it to the table
    handover_timeout_s: float = 60.0
    plan_delay_s: float = 0.0
    yaw_tolerance: float = math.inf
    pick_dwell_s: float = 0.0
    drop_dwell_s: float = 0.0
    #: how near the table spot counts as arrived (metres, the base's goal tolerance and the pose's error)
    arrive_m: float = 0.15
    avoid_bodies: bool = True
    human_radius: float = 0.25
    #: decide only with a fresh VPT of some human (the paper's robot "first
    #: estimates the cost for a human agent"); False: without one every
    #: hologram counts as unseen
    needs_vpt: bool = True
