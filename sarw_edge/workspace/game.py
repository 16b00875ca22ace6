"""The resource-collection game, apart from the room it is played in: where
holograms are collected (the drop zone: a table top or a patch of floor), its
slots, and the holograms to collect.

A game file (YAML, loaded by :func:`sarw_edge.workspace.files.load_game`)::

    name: lab
    description: six holograms onto the lab table
    drop_zone: {name: table, center: [0.0, 0.0], size: [1.2, 0.8], height: 0.75, yaw_deg: 0.0}
    slots: 6                       # optional: the put-down lattice, default one per hologram
    holograms:
      - {id: bottle, model: bottle, position: [2.62, 1.0, 0.9]}
      - {id: carrot, model: carrot, position: [-2.5, -2.8, 0.0], yaw_deg: 30}

A scenario bundles a room and a game (:attr:`Scenario.game
<sarw_edge.workspace.scenario.Scenario.game>`: its ``table`` furniture is the
drop zone). ``game-referee`` and ``robot-agent`` load the same game, from a
game file or a scenario. Metres in ``map``, yaws in degrees about z.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ConfigError
from sarw_edge.params import parse_params


@dataclass(frozen=True)
class HologramSpec:
    """A hologram and where it starts. ``model`` names one of the game's models
    (:data:`sarw_edge.holograms.GAME_MESHES`: tomato, roman_tomato, bottle,
    carrot, apple, cabbage) or a file under ``sarw_edge/data/models``.
    ``position`` is the model origin (its bottom centre): z is the height of
    the surface it rests on."""

    id: str
    model: str
    position: tuple[float, float, float]
    yaw_deg: float = 0.0
    name: str = ""


@dataclass(frozen=True)
class DropZone:
    """A rectangle of ``size`` (x, y before ``yaw_deg``) centred at ``center``,
    at ``height`` above the floor (a table top; 0 for the floor itself)."""

    center: tuple[float, float]
    size: tuple[float, float]
    height: float = 0.0
    yaw_deg: float = 0.0
    name: str = "drop zone"

    def _local(self, x: float, y: float) -> tuple[float, float]:
        yaw = math.radians(self.yaw_deg)
        dx, dy = x - self.center[0], y - self.center[1]
        return (dx * math.cos(yaw) + dy * math.sin(yaw), -dx * math.sin(yaw) + dy * math.cos(yaw))

    def contains(self, position: tuple[float, float, float] | NDArray[np.float64], margin: float = 0.05) -> bool:
        """Whether a hologram whose origin (bottom centre) is at ``position``
        rests on (or just above, within 0.5 m) the zone."""
        p = np.asarray(position, dtype=np.float64)
        lx, ly = self._local(float(p[0]), float(p[1]))
        inside = abs(lx) <= self.size[0] / 2 + margin and abs(ly) <= self.size[1] / 2 + margin
        return bool(inside and self.height - margin <= p[2] <= self.height + 0.5)

    def slot(self, index: int, n: int) -> tuple[float, float, float]:
        """Where the ``index``-th of ``n`` collected holograms is put down (its
        bottom centre): a row-major lattice over the zone."""
        sx, sy = self.size
        cols = max(1, math.ceil(math.sqrt(n * sx / max(sy, 1e-6))))
        rows = max(1, math.ceil(n / cols))
        i, j = index % cols, (index // cols) % rows
        lx = (i + 0.5) / cols * sx - sx / 2
        ly = (j + 0.5) / rows * sy - sy / 2
        yaw = math.radians(self.yaw_deg)
        x = self.center[0] + lx * math.cos(yaw) - ly * math.sin(yaw)
        y = self.center[1] + lx * math.sin(yaw) + ly * math.cos(yaw)
        return (x, y, self.height)

    @property
    def radius(self) -> float:
        """Half the zone's longer side."""
        return max(self.size) / 2


@dataclass(frozen=True)
class Game:
    """What is collected, and where to."""

    name: str
    drop_zone: DropZone
    holograms: list[HologramSpec]
    #: the put-down lattice's size; 0: one slot per hologram
    slots: int = 0
    description: str = ""

    @property
    def n_slots(self) -> int:
        return self.slots or len(self.holograms)

    @property
    def hologram_ids(self) -> set[str]:
        return {h.id for h in self.holograms}

    def slot(self, index: int) -> tuple[float, float, float]:
        return self.drop_zone.slot(index, self.n_slots)


def check_unique_ids(items: Sequence[Any], where: str, kind: str) -> None:
    """``items`` (with an ``id`` each) have distinct ids, else a ConfigError at ``where.kind``."""
    ids = [x.id for x in items]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"{where}.{kind}: ids must be unique, got {ids}", field=f"{where}.{kind}")


def parse_game(data: Any, where: str = "game") -> Game:
    """A :class:`Game` from a mapping (a parsed game file), checked."""
    g = parse_params(Game, data, where)
    z = g.drop_zone
    if not (z.size[0] > 0 and z.size[1] > 0):
        raise ConfigError(
            f"{where}.drop_zone.size: expected two lengths > 0, got {list(z.size)}", field=f"{where}.drop_zone.size"
        )
    if not z.height >= 0:
        raise ConfigError(f"{where}.drop_zone.height: expected >= 0, got {z.height}", field=f"{where}.drop_zone.height")
    if not g.holograms:
        raise ConfigError(f"{where}.holograms: expected at least one hologram", field=f"{where}.holograms")
    check_unique_ids(g.holograms, where, "holograms")
    if g.slots < 0:
        raise ConfigError(f"{where}.slots: expected >= 0, got {g.slots}", field=f"{where}.slots")
    return g
