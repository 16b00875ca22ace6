"""The room of a configuration: a square room scaled to fit its humans,
robots and holograms, furnished and filled from the seed.

The paper's room is 8 x 8 m for one human, one robot and six holograms; the
harness keeps about that density: the side grows with the square root of
``max(1, (humans + robots) / 4, holograms / 24)`` (8 humans and 8 robots:
16 m; 100 holograms: 16.3 m). The collection table is in the middle, sized
for every hologram; humans stand on a ring around it facing it, robots
along the walls; crates (0.5 to 0.9 m high) and shelves (2 m, one per 25
holograms) are scattered between, at least a robot's passage apart. About
a third of the holograms rest on furniture tops (some on shelves: hard to
see), the rest on the floor. Two more lie on the table for the harness:
:data:`PROBE_HOLOGRAM` (its claims) and :data:`CARRIED_HOLOGRAM` (its moves).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sarw_edge.apps.scale.config import ScaleConfig
from sarw_edge.errors import ConfigError
from sarw_edge.holograms.game import GAME_MESHES
from sarw_edge.workspace.scenario import Scenario, parse_scenario

#: metres kept free around a piece of furniture (a TurtleBot2 is 0.35 m wide)
PASSAGE_M = 0.9
HEIGHT_M = 2.6


def room_side(cfg: ScaleConfig) -> float:
    """The side of the square room, metres (a multiple of 0.5, at least 8)."""
    scale = max(1.0, (cfg.humans + cfg.robots) / 4.0, cfg.holograms / 24.0)
    return math.ceil(8.0 * math.sqrt(scale) * 2.0) / 2.0


def human_id(i: int) -> str:
    return f"h{i + 1}"


def robot_id(i: int) -> str:
    return f"r{i + 1}"


def hologram_id(i: int) -> str:
    return f"holo{i:04d}"


#: the probe's own hologram (on a corner of the table, where nobody collects
#: it): the harness claims and releases it to time the coordinator's claims
PROBE_HOLOGRAM = "probe"
#: the one the probe carries (above the table) so that every configuration has
#: a steady stream of moves to time, as a human carrying a hologram makes
CARRIED_HOLOGRAM = "probe-carried"


class _Layout:
    """Free-space bookkeeping: discs and rectangles already taken."""

    def __init__(self, half: float, rng: np.random.Generator) -> None:
        self.half = half
        self.rng = rng
        self.discs: list[tuple[float, float, float]] = []
        self.rects: list[tuple[float, float, float, float]] = []  # cx, cy, hx, hy

    def free(self, x: float, y: float, r: float, wall: float) -> bool:
        if abs(x) > self.half - wall or abs(y) > self.half - wall:
            return False
        if any(math.hypot(x - a, y - b) < r + c for a, b, c in self.discs):
            return False
        return not any(abs(x - cx) < hx + r and abs(y - cy) < hy + r for cx, cy, hx, hy in self.rects)

    def sample(self, r: float, wall: float, tries: int = 4000) -> tuple[float, float] | None:
        for _ in range(tries):
            x, y = (float(v) for v in self.rng.uniform(-self.half, self.half, 2))
            if self.free(x, y, r, wall):
                return x, y
        return None


def scenario_data(cfg: ScaleConfig) -> dict[str, Any]:
    """The scenario of ``cfg`` as a mapping (what a scenario YAML file holds)."""
    rng = np.random.default_rng(cfg.seed)
    side = room_side(cfg)
    half = side / 2.0
    lay = _Layout(half, rng)
    n = cfg.holograms
    tx = max(1.2, 0.25 * math.ceil(math.sqrt(n * 1.7)))
    ty = max(0.7, round(tx * 0.6, 2))
    table = {"name": "table", "kind": "table", "center": [0.0, 0.0], "size": [tx, ty, 0.75]}
    lay.rects.append((0.0, 0.0, tx / 2 + PASSAGE_M, ty / 2 + PASSAGE_M))

    humans = []
    ring = max(2.0, half / 2.0)
    for i in range(cfg.humans):
        a = 2.0 * math.pi * i / cfg.humans
        x, y = ring * math.cos(a), ring * math.sin(a)
        humans.append(
            {"id": human_id(i), "start": [round(x, 3), round(y, 3)], "yaw_deg": round(math.degrees(a) + 180.0, 2)}
        )
        lay.discs.append((x, y, 0.8))
    robots = []
    for i in range(cfg.robots):
        # along the walls, 0.7 m in, spread around the perimeter
        s = (i + 0.5) / max(1, cfg.robots) * 4.0
        side_i, f = int(s), s - int(s)
        w = half - 0.7
        x, y = [(-w + 2 * w * f, -w), (w, -w + 2 * w * f), (w - 2 * w * f, w), (-w, w - 2 * w * f)][side_i]
        robots.append(
            {
                "id": robot_id(i),
                "start": [round(x, 3), round(y, 3)],
                "yaw_deg": round(math.degrees(math.atan2(-y, -x)), 2),
            }
        )
        lay.discs.append((x, y, 0.7))

    furniture: list[dict[str, Any]] = [table]
    tops: list[tuple[float, float, float, float, float]] = []  # cx, cy, hx, hy, z
    n_shelves = max(1, n // 25)
    n_crates = max(3, n // 8)
    for k in range(n_shelves + n_crates):
        shelf = k < n_shelves
        sx, sy = (0.3, 1.0) if shelf else tuple(float(v) for v in rng.uniform(0.5, 0.9, 2))
        h = 2.0 if shelf else round(float(rng.uniform(0.5, 0.9)), 2)
        spot = lay.sample(max(sx, sy) / 2 + PASSAGE_M, wall=0.3 + max(sx, sy) / 2)
        if spot is None:
            continue
        x, y = spot
        name = f"shelf{k}" if shelf else f"crate{k}"
        furniture.append(
            {"name": name, "kind": "box", "center": [round(x, 3), round(y, 3)], "size": [round(sx, 3), round(sy, 3), h]}
        )
        lay.rects.append((x, y, sx / 2 + 0.3, sy / 2 + 0.3))
        tops.append((x, y, sx / 2, sy / 2, h))

    models = list(GAME_MESHES)
    holograms = []
    on_top = n // 3 if tops else 0
    for i in range(n):
        model = models[i % len(models)]
        if i < on_top:
            cx, cy, hx, hy, z = tops[i % len(tops)]
            x = cx + float(rng.uniform(-0.6, 0.6)) * hx
            y = cy + float(rng.uniform(-0.6, 0.6)) * hy
        else:
            spot = lay.sample(0.25, wall=0.5)
            if spot is None:
                raise ConfigError(f"holograms: {n} do not fit a {side} m room", field="holograms")
            (x, y), z = spot, 0.0
            lay.discs.append((x, y, 0.25))
        yaw = round(float(rng.uniform(-180.0, 180.0)), 1)
        holograms.append(
            {"id": hologram_id(i), "model": model, "position": [round(x, 3), round(y, 3), z], "yaw_deg": yaw}
        )

    holograms.append(
        {"id": PROBE_HOLOGRAM, "model": "apple", "position": [round(tx / 2 - 0.1, 3), round(ty / 2 - 0.1, 3), 0.75]}
    )
    holograms.append(
        {"id": CARRIED_HOLOGRAM, "model": "apple", "position": [round(0.1 - tx / 2, 3), round(0.1 - ty / 2, 3), 0.75]}
    )
    return {
        "name": f"scale-{cfg.label}",
        "description": f"{cfg.humans} humans, {cfg.robots} robots, {n} holograms in a {side} m room (seed {cfg.seed})",
        "room": {"xmin": -half, "xmax": half, "ymin": -half, "ymax": half, "height": HEIGHT_M, "wall_thickness": 0.1},
        "table": "table",
        "furniture": furniture,
        "holograms": holograms,
        "humans": humans,
        "robots": robots,
    }


def scenario(cfg: ScaleConfig) -> Scenario:
    """The scenario of ``cfg``, parsed and checked like a scenario file."""
    return parse_scenario(scenario_data(cfg), where=f"scale {cfg.label}")
