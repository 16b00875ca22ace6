"""The simulated world built from a :class:`~sarw_edge.workspace.scenario.Scenario`:
the room's triangle mesh (what a headset's spatial mapping and a robot's
camera see), floor footprints for walking, the hologram models, and the
table the game collects onto.

Everything is in ``map``. Meshes are :class:`trimesh.Trimesh`; hologram
models are centred on their own origin (the pose of a hologram is the pose
of that origin in ``map``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import trimesh
from numpy.typing import NDArray

from sarw_edge.data.models import load_named_model
from sarw_edge.errors import ConfigError
from sarw_edge.holograms import HologramModel
from sarw_edge.planning.grid import OccupancyGrid
from sarw_edge.workspace.game import Game, HologramSpec
from sarw_edge.workspace.scenario import FurnitureKind, FurnitureSpec, Scenario


def _yaw_matrix(x: float, y: float, z: float, yaw: float) -> NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = (x, y, z)
    return T


def _box(extents: tuple[float, float, float], T: NDArray[np.float64]) -> trimesh.Trimesh:
    m: trimesh.Trimesh = trimesh.creation.box(extents=extents)
    m.apply_transform(T)
    return m


def furniture_parts(f: FurnitureSpec) -> list[tuple[tuple[float, float, float], NDArray[np.float64]]]:
    """The boxes of one piece: ``[(extents, T_map_box)]``, box-centred."""
    sx, sy, h = f.size
    t = f.top_thickness
    T0 = _yaw_matrix(f.center[0], f.center[1], 0.0, math.radians(f.yaw_deg))

    def at(x: float, y: float, z: float) -> NDArray[np.float64]:
        return T0 @ _yaw_matrix(x, y, z, 0.0)

    if f.kind is FurnitureKind.BOX:
        return [((sx, sy, h), at(0.0, 0.0, h / 2))]
    parts = [((sx, sy, t), at(0.0, 0.0, h - t / 2))]
    leg = 0.05
    if f.kind is FurnitureKind.TABLE:
        for ex in (-1, 1):
            for ey in (-1, 1):
                parts.append(((leg, leg, h - t), at(ex * (sx - leg) / 2, ey * (sy - leg) / 2, (h - t) / 2)))
        return parts
    # desk: side panels along x at both y ends, a modesty panel at the back (-x)
    for ey in (-1, 1):
        parts.append(((sx, leg, h - t), at(0.0, ey * (sy - leg) / 2, (h - t) / 2)))
    parts.append(((leg, sy, h - t), at(-(sx - leg) / 2, 0.0, (h - t) / 2)))
    return parts


def footprint(f: FurnitureSpec) -> tuple[float, float, float, float]:
    """The axis-aligned floor box ``(xmin, ymin, xmax, ymax)`` of a piece."""
    sx, sy, _ = f.size
    c = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]]) / 2
    yaw = math.radians(f.yaw_deg)
    R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    p = c @ R.T + np.asarray(f.center)
    return (float(p[:, 0].min()), float(p[:, 1].min()), float(p[:, 0].max()), float(p[:, 1].max()))


def room_mesh(scenario: Scenario) -> trimesh.Trimesh:
    """A scenario's floor, walls, ceiling and furniture: the real surfaces."""
    r = scenario.room
    w = r.wall_thickness
    cx, cy = (r.xmin + r.xmax) / 2, (r.ymin + r.ymax) / 2
    lx, ly = r.xmax - r.xmin, r.ymax - r.ymin
    parts = [
        _box((lx + 2 * w, ly + 2 * w, 0.02), _yaw_matrix(cx, cy, -0.01, 0.0)),
        _box((lx + 2 * w, ly + 2 * w, 0.02), _yaw_matrix(cx, cy, r.height + 0.01, 0.0)),
        _box((w, ly + 2 * w, r.height), _yaw_matrix(r.xmin - w / 2, cy, r.height / 2, 0.0)),
        _box((w, ly + 2 * w, r.height), _yaw_matrix(r.xmax + w / 2, cy, r.height / 2, 0.0)),
        _box((lx, w, r.height), _yaw_matrix(cx, r.ymin - w / 2, r.height / 2, 0.0)),
        _box((lx, w, r.height), _yaw_matrix(cx, r.ymax + w / 2, r.height / 2, 0.0)),
    ]
    for f in scenario.furniture:
        parts += [_box(e, T) for e, T in furniture_parts(f)]
    mesh: trimesh.Trimesh = trimesh.util.concatenate(parts)  # type: ignore[assignment]
    return mesh


def room_bounds(scenario: Scenario) -> tuple[float, float, float, float]:
    r = scenario.room
    return (r.xmin, r.ymin, r.xmax, r.ymax)


def footprints(scenario: Scenario) -> NDArray[np.float64]:
    """(n, 4) floor boxes of a scenario's furniture."""
    return np.array([footprint(f) for f in scenario.furniture], dtype=np.float64).reshape(-1, 4)


@dataclass(frozen=True, eq=False)
class World:
    """The room of a scenario, with what every simulated device needs."""

    scenario: Scenario
    #: hologram id -> its model
    models: dict[str, HologramModel] = field(default_factory=dict)

    @classmethod
    def build(cls, scenario: Scenario) -> World:
        return cls(scenario, {h.id: load_named_model(h.model, f"hologram {h.id!r}") for h in scenario.holograms})

    # ------------------------------------------------------------------ static geometry

    @cached_property
    def room_mesh(self) -> trimesh.Trimesh:
        """Floor, walls, ceiling and furniture: the real surfaces."""
        return room_mesh(self.scenario)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return room_bounds(self.scenario)

    def footprints(self) -> NDArray[np.float64]:
        """(n, 4) floor boxes of the furniture."""
        return footprints(self.scenario)

    def walk_grid(self, radius: float, resolution: float = 0.1) -> OccupancyGrid:
        """Where a body of ``radius`` can stand (furniture footprints and walls,
        inflated)."""
        return OccupancyGrid.from_boxes(self.bounds, resolution, self.footprints()).inflate(radius)

    # ------------------------------------------------------------------ the table

    @property
    def game(self) -> Game:
        return self.scenario.game

    @property
    def table(self) -> FurnitureSpec:
        return self.scenario.furniture_named(self.scenario.table)

    @property
    def table_top_z(self) -> float:
        return self.table.size[2]

    def on_table(self, position: tuple[float, float, float] | NDArray[np.float64], margin: float = 0.05) -> bool:
        """Whether a hologram whose origin (bottom centre) is at ``position``
        rests on (or just above) the table top."""
        return self.scenario.drop_zone.contains(position, margin)

    def table_slot(self, index: int, n: int) -> tuple[float, float, float]:
        """Where the ``index``-th of ``n`` collected holograms is put down."""
        return self.scenario.drop_zone.slot(index, n)

    def table_approach(self, radius: float, frm: tuple[float, float]) -> tuple[float, float]:
        """The standing point next to the table nearest to ``frm`` for a body of
        ``radius``."""
        grid = self.walk_grid(radius)
        cells = grid.free_cells_within(self.table.center[0], self.table.center[1], 3.0)
        t = self.table
        d_table = np.hypot(cells[:, 0] - t.center[0], cells[:, 1] - t.center[1])
        near = cells[d_table <= max(t.size[:2]) / 2 + radius + 0.25]
        if len(near) == 0:
            near = cells[:1]
        k = int(np.argmin(np.hypot(near[:, 0] - frm[0], near[:, 1] - frm[1])))
        return (float(near[k, 0]), float(near[k, 1]))

    # ------------------------------------------------------------------ holograms

    def hologram(self, hid: str) -> HologramSpec:
        for h in self.scenario.holograms:
            if h.id == hid:
                return h
        raise ConfigError(f"scenario {self.scenario.name!r}: no hologram {hid!r}", field="hologram_id")

    def start_pose(self, hid: str) -> NDArray[np.float64]:
        """``T_map_hologram`` at the start of the game."""
        h = self.hologram(hid)
        return _yaw_matrix(*h.position, math.radians(h.yaw_deg))
