"""A* on an occupancy grid: 8-connected, octile heuristic, no corner cutting,
then line-of-sight smoothing of the cell path.

The grid must already be inflated by the robot's radius
(:meth:`~sarw_edge.planning.grid.OccupancyGrid.inflate`). A start or goal in
an occupied cell is moved to the nearest free cell within ``snap_radius``
(a robot localised against a wall, a goal next to furniture).
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import PlanningError
from sarw_edge.planning.grid import OccupancyGrid
from sarw_edge.planning.planner import Path

_SQRT2 = math.sqrt(2.0)
_MOVES = (
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, _SQRT2),
    (1, -1, _SQRT2),
    (-1, 1, _SQRT2),
    (-1, -1, _SQRT2),
)


def astar_cells(free: NDArray[np.bool_], start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]]:
    """The shortest 8-connected cell path on ``free`` ((nx, ny) bool) from
    ``start`` to ``goal``, both included; diagonal steps may not cut an
    occupied corner. Raises PlanningError when there is none."""
    nx, ny = free.shape
    for name, c in (("start", start), ("goal", goal)):
        if not (0 <= c[0] < nx and 0 <= c[1] < ny) or not free[c]:
            raise PlanningError(f"A* {name} {c}: expected a free cell", field=name, cause="no_path")
    gx, gy = goal

    def h(i: int, j: int) -> float:
        dx, dy = abs(i - gx), abs(j - gy)
        return (dx + dy) + (_SQRT2 - 2.0) * min(dx, dy)

    g = np.full((nx, ny), np.inf)
    parent = np.full((nx, ny, 2), -1, dtype=np.int64)
    closed = np.zeros((nx, ny), dtype=bool)
    g[start] = 0.0
    heap: list[tuple[float, float, int, int]] = [(h(*start), 0.0, start[0], start[1])]
    while heap:
        _, gc, i, j = heapq.heappop(heap)
        if closed[i, j]:
            continue
        closed[i, j] = True
        if (i, j) == goal:
            break
        for di, dj, cost in _MOVES:
            a, b = i + di, j + dj
            if not (0 <= a < nx and 0 <= b < ny) or closed[a, b] or not free[a, b]:
                continue
            if di and dj and not (free[i + di, j] and free[i, j + dj]):
                continue
            ng = gc + cost
            if ng < g[a, b]:
                g[a, b] = ng
                parent[a, b] = (i, j)
                heapq.heappush(heap, (ng + h(a, b), ng, a, b))
    if not closed[goal]:
        raise PlanningError(f"A*: no path from cell {start} to cell {goal}", field="goal", cause="no_path")
    path = [goal]
    c = goal
    while c != start:
        p = parent[c]
        c = (int(p[0]), int(p[1]))
        path.append(c)
    path.reverse()
    return path


def smooth(grid: OccupancyGrid, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Drop waypoints while the straight segment between the kept ones stays
    free (greedy line of sight). ``points``: (n, 2) metres."""
    if len(points) <= 2:
        return points
    keep = [0]
    i = 0
    n = len(points)
    while i < n - 1:
        j = n - 1
        while j > i + 1 and not grid.segment_free(points[i], points[j]):
            j -= 1
        keep.append(j)
        i = j
    return points[keep]


class AStarPlanner:
    """The default :class:`~sarw_edge.planning.planner.Planner`."""

    name = "astar"

    def __init__(self, snap_radius: float = 1.0, smooth_path: bool = True) -> None:
        self.snap_radius = snap_radius
        self.smooth_path = smooth_path

    def plan(self, grid: OccupancyGrid, start: tuple[float, float], goal: tuple[float, float]) -> Path:
        s_xy = start if grid.is_free_xy(*start) else grid.nearest_free(*start, max_radius=self.snap_radius)
        g_xy = goal if grid.is_free_xy(*goal) else grid.nearest_free(*goal, max_radius=self.snap_radius)
        s = grid.cell_of(*s_xy)
        g = grid.cell_of(*g_xy)
        cells = astar_cells(~grid.occupied, s, g)
        pts = grid.centre_of(np.array(cells, dtype=np.int64))
        pts[0] = s_xy
        pts[-1] = g_xy
        if self.smooth_path:
            pts = smooth(grid, pts)
        if not np.allclose(pts[0], start):
            pts = np.vstack([np.asarray(start, dtype=np.float64)[None, :], pts])
        return Path(pts)
