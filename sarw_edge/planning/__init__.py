"""Task priority, grid path planning and multi-robot allocation (paper III-E).

Pure core: arrays and dataclasses in, arrays and dataclasses out; no clock,
no I/O. Positions are metres in ``map`` (x forward, y left, z up).

* :mod:`~sarw_edge.planning.grid` — :class:`OccupancyGrid`, a 2D floor grid
  built from boxes or from a mesh, inflated by the robot's radius;
* :mod:`~sarw_edge.planning.astar` — :class:`AStarPlanner`, 8-connected A*
  with an octile heuristic and line-of-sight smoothing;
* :mod:`~sarw_edge.planning.planner` — the :class:`Planner` protocol any
  planner plugs into (the paper: "the SARW poses no constraints on task and
  motion planning algorithms");
* :mod:`~sarw_edge.planning.priority` — the paper's task rule: holograms
  occluded for the human first, then the one of highest cost;
* :mod:`~sarw_edge.planning.allocation` — several robots split the ranked
  holograms so that no two robots go for the same one.
"""

from __future__ import annotations

from sarw_edge.planning.allocation import Assignment, allocate
from sarw_edge.planning.astar import AStarPlanner
from sarw_edge.planning.grid import OccupancyGrid
from sarw_edge.planning.planner import Path, Planner, StraightLinePlanner
from sarw_edge.planning.priority import Candidate, TaskPriority, rank_targets

__all__ = [
    "AStarPlanner",
    "Assignment",
    "Candidate",
    "OccupancyGrid",
    "Path",
    "Planner",
    "StraightLinePlanner",
    "TaskPriority",
    "allocate",
    "rank_targets",
]
