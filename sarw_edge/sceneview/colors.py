"""Colours of the scene: one per agent (stable: from the id alone, so every
renderer, run and recording gives an agent the same colour), and the
region classes of the scene-level VPT map (the paper's Fig. 2e)."""

from __future__ import annotations

import hashlib

import numpy as np
from numpy.typing import NDArray

from sarw_edge.protocol.frames import RegionCode
from sarw_edge.sceneview.primitives import Color

#: a qualitative palette (Tableau 10), distinct on a dark or light background
PALETTE: tuple[Color, ...] = tuple(
    Color(r / 255, g / 255, b / 255)
    for r, g, b in (
        (78, 121, 167),
        (242, 142, 43),
        (225, 87, 89),
        (118, 183, 178),
        (89, 161, 79),
        (237, 201, 72),
        (176, 122, 161),
        (255, 157, 167),
        (156, 117, 95),
        (186, 176, 172),
    )
)

FREE = Color(0.85, 0.85, 0.85)
ROOM = Color(0.55, 0.58, 0.62, 0.35)
FRUSTUM = Color(1.0, 1.0, 1.0, 0.9)
TEXT = Color(1.0, 1.0, 1.0)


def agent_color(agent_id: str) -> Color:
    """The colour of an agent (a human, a robot): the same for the same id everywhere."""
    h = hashlib.sha256(agent_id.encode()).digest()
    return PALETTE[h[0] % len(PALETTE)]


#: region code -> colour (focus green, transition amber, blocked red; unknown and
#: occupied transparent: a floor map shows where a human can see)
REGION_COLORS: dict[int, Color] = {
    int(RegionCode.UNKNOWN): Color(0.0, 0.0, 0.0, 0.0),
    int(RegionCode.FOCUS): Color(0.20, 0.75, 0.30, 0.55),
    int(RegionCode.TRANSITION): Color(0.95, 0.70, 0.15, 0.45),
    int(RegionCode.BLOCKED): Color(0.85, 0.20, 0.20, 0.35),
    int(RegionCode.OCCUPIED): Color(0.3, 0.3, 0.3, 0.6),
}

REGION_NAMES: dict[int, str] = {int(c): c.name.lower() for c in RegionCode}

#: region code -> ROS occupancy value (0 free .. 100 occupied, -1 unknown): how
#: costly it is for the human to see there
_OCCUPANCY = np.full(256, -1, np.int8)
_OCCUPANCY[int(RegionCode.FOCUS)] = 0
_OCCUPANCY[int(RegionCode.TRANSITION)] = 50
_OCCUPANCY[int(RegionCode.BLOCKED)] = 100
_OCCUPANCY[int(RegionCode.OCCUPIED)] = 100


def region_occupancy(cells: NDArray[np.uint8]) -> NDArray[np.int8]:
    """Region codes -> occupancy values (an OccupancyGrid's ``data``): focus 0,
    transition 50, blocked and occupied 100, unknown -1."""
    out: NDArray[np.int8] = _OCCUPANCY[np.asarray(cells, dtype=np.uint8)]
    return out
