"""Scenario variants for the sensitivity sweep: the paper's room with 1 to 3
humans, 0 to 3 robots and 0 to 3 holograms occluded from the humans' start.

The room, its furniture, the table and the six holograms stay the paper's
(``paper-1h1r``); what changes:

* **humans**: the first stands where the paper's participant stood; more
  stand beside them, facing the same way, each headset's world switched on
  somewhere else (an offset the alignment must find);
* **robots**: the first in the paper's corner; more in the other free
  corners, facing the room;
* **occluded holograms**, counted from the first human's start: the paper's
  layout hides two in our model of the room (the cabbage under the desk,
  whose open front faces the wall, and the roman tomato, on the floor behind
  the table's top: the paper counts only the cabbage, whose occlusion no turn
  of the head undoes). With one, the roman tomato lies in the open beside
  the table; with none, the cabbage lies in front of the desk too; with
  three, the carrot lies behind the crate.

The spots are chosen by hand for this room (a modelling choice); a test
checks that the first human sees exactly ``occluded`` of them occluded from
the start.
"""

from __future__ import annotations

from dataclasses import asdict, replace
from enum import Enum
from typing import Any

from sarw_edge.errors import ConfigError
from sarw_edge.workspace.scenario import HeadsetOffset, HumanSpec, RobotSpec, Scenario

#: (x, y, yaw_deg) and headset offsets of the humans, first the paper's
HUMAN_SPOTS = (
    ((0.0, 0.0), 0.0, HeadsetOffset(0.4, -0.2, 0.0, 15.0)),
    ((-0.3, 1.2), 0.0, HeadsetOffset(-1.0, 0.4, 0.0, -35.0)),
    ((-0.3, -1.2), 0.0, HeadsetOffset(0.8, 0.9, 0.0, 60.0)),
)
#: the robots' corners, first the paper's
ROBOT_SPOTS = (((3.2, -3.2), 135.0), ((-3.2, 3.2), -45.0), ((-3.3, -3.3), 45.0))
#: occluded count -> holograms moved from the paper's layout (which hides 2)
MOVES: dict[int, dict[str, tuple[float, float, float]]] = {
    0: {"cabbage": (2.2, 2.0, 0.0), "roman_tomato": (2.6, -1.0, 0.0)},  # in front of the desk; in the open
    1: {"roman_tomato": (2.6, -1.0, 0.0)},
    2: {},
    3: {"carrot": (-1.5, 3.4, 0.0)},  # behind the crate
}
PAPER_OCCLUDED = 2

MAX_HUMANS = len(HUMAN_SPOTS)
MAX_ROBOTS = len(ROBOT_SPOTS)
MAX_OCCLUDED = max(MOVES)


def variant(base: Scenario, humans: int = 1, robots: int = 1, occluded: int = PAPER_OCCLUDED) -> Scenario:
    """``base`` (the paper's room) with ``humans``, ``robots`` and ``occluded``
    as the module says."""
    for name, n, lo, hi in (
        ("humans", humans, 1, MAX_HUMANS),
        ("robots", robots, 0, MAX_ROBOTS),
        ("occluded", occluded, 0, MAX_OCCLUDED),
    ):
        if not lo <= n <= hi:
            raise ConfigError(f"scenario variant {name}: expected {lo}..{hi}, got {n}", field=name)
    moved = MOVES[occluded]
    holograms = [replace(h, position=moved[h.id]) if h.id in moved else h for h in base.holograms]
    missing = set(moved) - {h.id for h in base.holograms}
    if missing:
        raise ConfigError(f"scenario variant: base {base.name!r} lacks holograms {sorted(missing)}", field="base")
    hs = [HumanSpec(f"h{i + 1}", xy, yaw, off) for i, (xy, yaw, off) in enumerate(HUMAN_SPOTS[:humans])]
    rs = [RobotSpec(f"r{i + 1}", xy, yaw) for i, (xy, yaw) in enumerate(ROBOT_SPOTS[:robots])]
    name = f"{base.name}-h{humans}-r{robots}-o{occluded}"
    desc = f"{base.name} with {humans} human(s), {robots} robot(s), {occluded} occluded hologram(s)"
    return Scenario(name, base.room, base.furniture, base.table, holograms, hs, rs, desc)


def _plain(x: Any) -> Any:
    if isinstance(x, Enum):
        return x.value
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    return x


def scenario_data(sc: Scenario) -> dict[str, Any]:
    """A scenario as the mapping a scenario file holds (parses back to ``sc``)."""
    data: dict[str, Any] = _plain(asdict(sc))
    return data


__all__ = ["MAX_HUMANS", "MAX_OCCLUDED", "MAX_ROBOTS", "PAPER_OCCLUDED", "scenario_data", "variant"]
