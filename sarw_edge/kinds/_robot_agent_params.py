"""The robot agent's parameters and states (:mod:`sarw_edge.kinds.robot_agent`
has the behaviour they steer)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

from sarw_edge.planning import TaskPriority


class Phase(StrEnum):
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


class Delivery(StrEnum):
    HANDOVER = "handover"
    TABLE = "table"


@dataclass(frozen=True)
class RobotAgentParams:
    """``sphere_radius``: the robot's circumscribed sphere for the interaction
    rule (a TurtleBot2 with its Kinect: about 0.3 m). ``z_band``: heights of
    the map that block the base (floor excluded, up to the robot's top)."""

    robot_id: str = "r1"
    map: str = "paper-1h1r"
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
    #: act only after a ``game/events`` ``start`` (a game's rule), else at once
    wait_for_start: bool = False
    #: "map" or "spatial-mesh" (see the module docstring)
    map_source: str = "map"
    #: the drop table ``[cx, cy, sx, sy, height, yaw_deg]``; empty: the map's
    table: list[float] = field(default_factory=list)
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
