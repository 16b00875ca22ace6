"""The planner interface: any motion planner plugs in behind it.

A planner maps a start and a goal (metres in ``map``) on an occupancy grid
already inflated by the robot's radius to a :class:`Path`: waypoints from the
start to the goal, or a :class:`~sarw_edge.errors.PlanningError` when no path
exists. Planners are selected by name (:func:`planner_by_name`), so a device
file names one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import PlanningError
from sarw_edge.planning.grid import OccupancyGrid


@dataclass(frozen=True, eq=False)
class Path:
    """Waypoints, (n, 2) metres in ``map``, from the start (row 0) to the goal."""

    waypoints: NDArray[np.float64]

    @property
    def length(self) -> float:
        if len(self.waypoints) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1).sum())


@runtime_checkable
class Planner(Protocol):
    """Plans on a grid inflated by the robot's radius."""

    name: str

    def plan(self, grid: OccupancyGrid, start: tuple[float, float], goal: tuple[float, float]) -> Path:
        """A collision-free path from ``start`` to ``goal``; raises PlanningError."""
        ...


class StraightLinePlanner:
    """The trivial planner: a straight line when it is free (for open rooms and
    tests of the plug-in point)."""

    name = "straight"

    def plan(self, grid: OccupancyGrid, start: tuple[float, float], goal: tuple[float, float]) -> Path:
        if not grid.segment_free(start, goal):
            raise PlanningError(f"straight line from {start} to {goal} is blocked", field="goal", cause="no_path")
        return Path(np.array([start, goal], dtype=np.float64))


def planner_by_name(name: str) -> Planner:
    """``"astar"`` (the default), ``"straight"``, or ``"package.module:Class"``:
    any class whose instances satisfy :class:`Planner` (built without
    arguments), so a device file can plug in a planner of its own."""
    import importlib

    from sarw_edge.planning.astar import AStarPlanner

    if name == "astar":
        return AStarPlanner()
    if name == "straight":
        return StraightLinePlanner()
    if ":" in name:
        mod_name, _, cls_name = name.partition(":")
        try:
            cls = getattr(importlib.import_module(mod_name), cls_name)
        except (ImportError, AttributeError) as err:
            raise PlanningError(f"planner {name!r}: cannot load it ({err})", field="planner") from err
        try:
            planner = cls()
        except TypeError as err:
            raise PlanningError(
                f"planner {name!r}: cannot build it without arguments ({err})", field="planner"
            ) from err
        if not isinstance(planner, Planner):
            raise PlanningError(f"planner {name!r}: expected a Planner (name, plan), got {cls!r}", field="planner")
        return planner
    raise PlanningError(f"planner: expected 'astar', 'straight' or 'module:Class', got {name!r}", field="planner")
