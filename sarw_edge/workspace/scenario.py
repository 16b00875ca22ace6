"""Scenario files: the room, its furniture, the holograms and the agents of a
resource-collection game, as YAML (``sarw_edge/data/scenarios/*.yaml``): a
room and a game (:mod:`sarw_edge.workspace.game`) bundled, with the simulated
humans and robots who play it.

Loading is strict (unknown keys, wrong types and missing fields are errors
naming the field, as device files are). All positions are metres in ``map``
(x forward, y left, z up); yaws in degrees about z.

Furniture kinds: ``box`` (a solid block from the floor), ``table`` (a top on
four legs: open below), ``desk`` (a top with side panels and a modesty panel
on its back side: open only at its front, along its local +x). A desk's
``yaw`` turns its front.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from sarw_edge.errors import ConfigError
from sarw_edge.params import parse_params
from sarw_edge.workspace.game import DropZone, Game, HologramSpec, check_unique_ids

__all__ = ["FurnitureKind", "FurnitureSpec", "HologramSpec", "RoomSpec", "Scenario", "parse_scenario"]


class FurnitureKind(StrEnum):
    BOX = "box"
    TABLE = "table"
    DESK = "desk"


@dataclass(frozen=True)
class RoomSpec:
    """An axis-aligned room ``[xmin, xmax] x [ymin, ymax]``, walls outside it."""

    xmin: float = -4.0
    xmax: float = 4.0
    ymin: float = -4.0
    ymax: float = 4.0
    height: float = 2.6
    wall_thickness: float = 0.1


@dataclass(frozen=True)
class FurnitureSpec:
    name: str
    kind: FurnitureKind
    center: tuple[float, float]
    size: tuple[float, float, float]  # x, y (local, before yaw), height
    yaw_deg: float = 0.0
    top_thickness: float = 0.04


@dataclass(frozen=True)
class HeadsetOffset:
    """``T_map_holo`` of a headset's own world: where the headset's origin sits
    in ``map`` (the alignment estimates it)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class HumanSpec:
    id: str
    start: tuple[float, float]
    yaw_deg: float = 0.0
    headset: HeadsetOffset = field(default_factory=HeadsetOffset)


@dataclass(frozen=True)
class RobotSpec:
    id: str
    start: tuple[float, float]
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class Scenario:
    """A whole game. ``table`` names the furniture the holograms go onto."""

    name: str
    room: RoomSpec
    furniture: list[FurnitureSpec]
    table: str
    holograms: list[HologramSpec]
    humans: list[HumanSpec]
    robots: list[RobotSpec] = field(default_factory=list)
    description: str = ""

    def furniture_named(self, name: str) -> FurnitureSpec:
        for f in self.furniture:
            if f.name == name:
                return f
        raise ConfigError(f"scenario {self.name!r}: no furniture named {name!r}", field="table")

    @property
    def drop_zone(self) -> DropZone:
        """The top of the ``table`` furniture."""
        t = self.furniture_named(self.table)
        return DropZone(t.center, (t.size[0], t.size[1]), t.size[2], t.yaw_deg, t.name)

    @property
    def game(self) -> Game:
        """The game this scenario bundles: its holograms onto its table."""
        return Game(self.name, self.drop_zone, self.holograms, 0, self.description)

    def without_robots(self) -> Scenario:
        """The same game for the Human group."""
        return Scenario(
            self.name, self.room, self.furniture, self.table, self.holograms, self.humans, [], self.description
        )


def parse_scenario(data: Any, where: str = "scenario") -> Scenario:
    """A :class:`Scenario` from a mapping (a parsed YAML file), checked."""
    sc = parse_params(Scenario, data, where)
    names = [f.name for f in sc.furniture]
    if len(set(names)) != len(names):
        raise ConfigError(f"{where}.furniture: names must be unique, got {names}", field=f"{where}.furniture")
    sc.furniture_named(sc.table)
    for kind, items in (("holograms", sc.holograms), ("humans", sc.humans), ("robots", sc.robots)):
        check_unique_ids(items, where, kind)
    if not sc.humans:
        raise ConfigError(f"{where}.humans: expected at least one human", field=f"{where}.humans")
    r = sc.room
    for i, h in enumerate(sc.holograms):
        x, y, z = h.position
        if not (r.xmin < x < r.xmax and r.ymin < y < r.ymax and 0.0 <= z < r.height):
            raise ConfigError(
                f"{where}.holograms[{i}].position: expected inside the room, got {h.position}",
                field=f"{where}.holograms[{i}].position",
            )
    return sc
