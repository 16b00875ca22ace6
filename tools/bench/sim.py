"""Benchmarks of the simulated game and the robot's planner. One JSON object
per line: {"name", "value", "unit"[, "baseline", "ratio"]}; ratio > 1 is better.

* ``sim_game_speedup``: simulated seconds per wall second of one full game
  (paper-1h1r, lockstep, every node of the study); baseline: real time (1.0).
* ``astar_plan_ms``: one A* plan across the paper's room (10 cm grid, robot
  radius inflated); baseline: the same search without the heuristic
  (Dijkstra), the naive way.
* ``sim_camera_photo_hz``: frames per second of the simulated camera at
  640 x 480 with one person 2 m ahead drawn as the photograph
  (``sarw_edge.sim.photo``), the room's rays on every 4th pixel, the cloud
  built; baseline: every pixel's ray cast (``room_step`` 1), the same person.
  The rehearsal needs at least 5 Hz of colour.
"""

from __future__ import annotations

import json
import time

from sarw_edge.apps.study.study import run_game
from sarw_edge.planning.astar import astar_cells
from sarw_edge.planning.grid import OccupancyGrid
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.world import World


def emit(**kw: object) -> None:
    print(json.dumps(kw), flush=True)


def bench_game() -> None:
    sc = load_scenario("paper-1h1r")
    t0 = time.perf_counter()
    tr = run_game(sc, "paper-1h1r", seed=1)
    wall = time.perf_counter() - t0
    emit(
        name="sim_game_speedup",
        value=round(tr.time_s / wall, 2),
        unit="x real time",
        baseline=1.0,
        ratio=round(tr.time_s / wall, 2),
    )


def bench_astar() -> None:
    w = World.build(load_scenario("paper-1h1r"))
    m = w.room_mesh
    grid = OccupancyGrid.from_mesh(w.bounds, 0.1, m.vertices, m.faces, (0.05, 0.6))
    grid = grid.union(OccupancyGrid.from_boxes(w.bounds, 0.1, w.footprints())).inflate(0.227)
    free = ~grid.occupied
    s, g = grid.cell_of(3.2, -3.2), grid.cell_of(2.2, 3.6)

    def run(heuristic: bool, n: int = 10) -> float:
        t0 = time.perf_counter()
        for _ in range(n):
            if heuristic:
                astar_cells(free, s, g)
            else:
                _dijkstra(free, s, g)
        return (time.perf_counter() - t0) / n * 1000

    ours, base = run(True), run(False)
    emit(name="astar_plan_ms", value=round(ours, 2), unit="ms", baseline=round(base, 2), ratio=round(base / ours, 2))


def bench_camera(frames: int = 10) -> None:
    import math

    from sarw_edge.geometry import camera_mount, matrix_from_yaw
    from sarw_edge.sim.camera import CameraModel, render
    from sarw_edge.vpt.raycast import make_caster

    w = World.build(load_scenario("compact-1h1r"))
    caster = make_caster(w.room_mesh.vertices, w.room_mesh.faces)
    cam = CameraModel(640, 480)
    T_cam = matrix_from_yaw(0.0, (-2.2, 0.0, 0.0)) @ camera_mount((0.10, 0.0, 0.45), 0.0, -0.35, 0.0)
    head = matrix_from_yaw(math.pi, (T_cam[0, 3] + 2.0, 0.0, 1.6))

    def hz(step: int) -> float:
        render(caster, cam, T_cam, w.scenario.room.height, {"h1": head}, room_step=step)  # warm
        t0 = time.perf_counter()
        for _ in range(frames):
            render(caster, cam, T_cam, w.scenario.room.height, {"h1": head}, room_step=step)
        return frames / (time.perf_counter() - t0)

    ours, base = hz(4), hz(1)
    emit(
        name="sim_camera_photo_hz",
        value=round(ours, 1),
        unit="Hz",
        baseline=round(base, 1),
        ratio=round(ours / base, 2),
    )


def _dijkstra(free: object, s: tuple[int, int], g: tuple[int, int]) -> float:
    import heapq
    import math

    import numpy as np

    f = np.asarray(free)
    nx, ny = f.shape
    dist = np.full(f.shape, np.inf)
    dist[s] = 0.0
    heap = [(0.0, s)]
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if (i, j) == g:
            return d
        if d > dist[i, j]:
            continue
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if (di or dj) and 0 <= a < nx and 0 <= b < ny and f[a, b]:
                    if di and dj and not (f[i + di, j] and f[i, j + dj]):
                        continue
                    nd = d + math.hypot(di, dj)
                    if nd < dist[a, b]:
                        dist[a, b] = nd
                        heapq.heappush(heap, (nd, (a, b)))
    return math.inf


if __name__ == "__main__":
    bench_camera()
    bench_astar()
    bench_game()
