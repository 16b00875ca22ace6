"""What :class:`~sarw_edge.robot.brain.RobotBrain` is told and what it asks
for: a :class:`View` in, a list of :data:`Intent` out.

The view is what the robot knows at one instant: its pose and speed, the
occupancy grid it plans on, the coordinator's hologram table with the models'
circumscribed spheres, where the other robots are and what they go for, where
the humans are and what their VPT says, whether the game runs, the holograms
the coordinator says it holds that it never claimed (``orphans``), and the
*news* since the last view (a claim's answer, the base's goal status). Its
mappings belong to the caller and are read during the step only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from sarw_edge.holograms.sphere import Sphere
from sarw_edge.manipulation import ClaimView
from sarw_edge.planning import OccupancyGrid
from sarw_edge.protocol.frames import GoalStatus, HologramState, Pose, VptObject

FloatArray = NDArray[np.float64]

#: a claim's answer (granted, refused, released, transferred, lost) or the base's goal status
News = ClaimView | GoalStatus


@dataclass(frozen=True)
class View:
    """``pose``: ``T_map_robot`` (4, 4), None until the base reports one;
    ``speed``: (linear, angular) of the base; ``holograms``: the table by
    hologram id; ``spheres``: the loaded models' circumscribed spheres by model
    hash; ``robots``: every robot's (x, y), this one's included; ``goals``: the
    other robots' current goal ids; ``humans``: each human's eye (x, y);
    ``vpt``: each human's object-level VPT with the time it came; ``started``:
    the robot may act (the game runs, or it waits for no start). ``tick``:
    the step makes the tick's decisions; False: it answers the news only."""

    pose: FloatArray | None = None
    speed: tuple[float, float] = (0.0, 0.0)
    grid: OccupancyGrid | None = None
    holograms: Mapping[str, HologramState] = field(default_factory=dict)
    spheres: Mapping[str, Sphere] = field(default_factory=dict)
    robots: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    goals: Mapping[str, str] = field(default_factory=dict)
    humans: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    vpt: Mapping[str, tuple[float, Sequence[VptObject]]] = field(default_factory=dict)
    started: bool = True
    orphans: Sequence[str] = ()
    news: Sequence[News] = ()
    tick: bool = True


# ---------------------------------------------------------------------- intents


@dataclass(frozen=True)
class SendPath:
    """Command the base along ``path`` (map frame, z = 0) toward ``goal_id``;
    the base gets it ``delay_s`` later (the navigation stack's latency)."""

    path: tuple[tuple[float, float, float], ...]
    goal_id: str
    delay_s: float = 0.0


@dataclass(frozen=True)
class Stop:
    """Stop the base (a path not yet passed on is dropped), turning at ``angular`` rad/s."""

    goal_id: str = ""
    angular: float = 0.0


@dataclass(frozen=True)
class Claim:
    hologram_id: str


@dataclass(frozen=True)
class MoveHologram:
    hologram_id: str
    pose: Pose


@dataclass(frozen=True)
class Release:
    """Let go of a hologram at ``pose`` (None: where the coordinator has it)."""

    hologram_id: str
    pose: Pose | None = None


@dataclass(frozen=True)
class Offer:
    """Offer the held hologram to a human (the coordinator's hand-over)."""

    hologram_id: str
    to_agent: str


@dataclass(frozen=True)
class Withdraw:
    hologram_id: str


@dataclass(frozen=True)
class Count:
    """Count one of ``name`` (the node's health counters)."""

    name: str


Intent = SendPath | Stop | Claim | MoveHologram | Release | Offer | Withdraw | Count
