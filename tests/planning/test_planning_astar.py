"""A* on occupancy grids, inflation, smoothing, and the planner plug-in point."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarw_edge.errors import PlanningError
from sarw_edge.planning import AStarPlanner, OccupancyGrid, Planner, StraightLinePlanner
from sarw_edge.planning.astar import astar_cells
from sarw_edge.planning.planner import planner_by_name

ROOM = (0.0, 0.0, 4.0, 4.0)


def wall_grid() -> OccupancyGrid:
    # a wall across the room at x in [1.9, 2.1] with a gap at y in [3.0, 3.8]
    return OccupancyGrid.from_boxes(ROOM, 0.1, [[1.9, 0.0, 2.1, 3.0]])


def test_open_grid_straight_path_length() -> None:
    grid = OccupancyGrid.empty(ROOM, 0.1)
    path = AStarPlanner().plan(grid, (0.55, 0.55), (3.45, 0.55))
    assert path.length == pytest.approx(2.9, abs=1e-9)
    assert len(path.waypoints) == 2


def test_path_goes_through_the_gap_and_never_touches_inflated_obstacles() -> None:
    grid = wall_grid().inflate(0.2)
    path = AStarPlanner().plan(grid, (0.5, 0.5), (3.5, 0.5))
    wp = path.waypoints
    assert np.allclose(wp[0], (0.5, 0.5)) and np.allclose(wp[-1], (3.5, 0.5))
    assert wp[:, 1].max() > 3.0  # it went round the wall
    for a, b in itertools.pairwise(wp):
        assert grid.segment_free(a, b)
    # longer than the straight line, shorter than a generous detour
    assert 3.0 < path.length < 3.0 + 2 * 3.3


def test_no_path_raises_planning_error() -> None:
    grid = OccupancyGrid.from_boxes(ROOM, 0.1, [[1.9, 0.0, 2.1, 4.0]])
    with pytest.raises(PlanningError) as err:
        AStarPlanner().plan(grid, (0.5, 0.5), (3.5, 0.5))
    assert err.value.field == "goal"
    with pytest.raises(PlanningError):
        StraightLinePlanner().plan(grid, (0.5, 0.5), (3.5, 0.5))


def test_goal_in_obstacle_snaps_to_nearest_free_cell() -> None:
    grid = OccupancyGrid.from_boxes(ROOM, 0.1, [[1.5, 1.5, 2.5, 2.5]]).inflate(0.2)
    path = AStarPlanner().plan(grid, (0.5, 0.5), (2.0, 2.0))
    end = path.waypoints[-1]
    assert grid.is_free_xy(float(end[0]), float(end[1]))
    assert math.dist(end, (2.0, 2.0)) < 0.95


def test_inflation_grows_by_radius() -> None:
    grid = OccupancyGrid.from_boxes(ROOM, 0.05, [[1.95, 1.95, 2.05, 2.05]])
    inflated = grid.inflate(0.3)
    assert not inflated.is_free_xy(2.0 + 0.3, 2.0)
    assert inflated.is_free_xy(2.0 + 0.45, 2.0)
    # the border counts as an obstacle
    assert not inflated.is_free_xy(0.1, 2.0) and inflated.is_free_xy(0.5, 2.0)


def test_grid_from_mesh_marks_a_box_and_ignores_the_floor() -> None:
    import trimesh

    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    box.apply_translation((2.0, 2.0, 0.5))
    floor = trimesh.creation.box(extents=(4.0, 4.0, 0.02))
    floor.apply_translation((2.0, 2.0, -0.01))
    mesh = trimesh.util.concatenate([box, floor])
    grid = OccupancyGrid.from_mesh(ROOM, 0.1, mesh.vertices, mesh.faces, z_band=(0.05, 0.6))
    # the box's walls are marked (the surface, not the inside, as a sensor sees it)
    assert not (grid.is_free_xy(1.45, 2.0) and grid.is_free_xy(1.55, 2.0))
    assert not (grid.is_free_xy(2.45, 2.4) and grid.is_free_xy(2.55, 2.4))
    assert grid.is_free_xy(1.0, 1.0)


def test_diagonal_moves_do_not_cut_corners() -> None:
    free = np.ones((3, 3), dtype=bool)
    free[1, 0] = False
    free[0, 1] = False
    with pytest.raises(PlanningError):
        astar_cells(free, (0, 0), (2, 2))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_astar_is_optimal_against_dijkstra(seed: int) -> None:
    rng = np.random.default_rng(seed)
    free = rng.random((12, 12)) > 0.3
    free[0, 0] = free[11, 11] = True
    ref = _dijkstra(free, (0, 0), (11, 11))
    try:
        cells = astar_cells(free, (0, 0), (11, 11))
    except PlanningError:
        assert math.isinf(ref)
        return
    steps = np.diff(np.array(cells), axis=0)
    length = float(np.linalg.norm(steps, axis=1).sum())
    assert length == pytest.approx(ref)
    assert all(free[c] for c in cells)


def _dijkstra(free: np.ndarray, s: tuple[int, int], g: tuple[int, int]) -> float:
    import heapq

    dist = {s: 0.0}
    heap = [(0.0, s)]
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if (i, j) == g:
            return d
        if d > dist.get((i, j), math.inf):
            continue
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if (di or dj) and 0 <= a < 12 and 0 <= b < 12 and free[a, b]:
                    if di and dj and not (free[i + di, j] and free[i, j + dj]):
                        continue
                    nd = d + math.hypot(di, dj)
                    if nd < dist.get((a, b), math.inf):
                        dist[(a, b)] = nd
                        heapq.heappush(heap, (nd, (a, b)))
    return math.inf


def test_planners_satisfy_the_protocol_and_are_found_by_name() -> None:
    assert isinstance(planner_by_name("astar"), Planner)
    assert isinstance(planner_by_name("straight"), Planner)
    with pytest.raises(PlanningError) as err:
        planner_by_name("rrt")
    assert err.value.field == "planner"
    # a planner of one's own plugs in by its import path
    assert planner_by_name("sarw_edge.planning.planner:StraightLinePlanner").name == "straight"
    with pytest.raises(PlanningError):
        planner_by_name("sarw_edge.planning.planner:Path")
