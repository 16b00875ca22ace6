"""The robot's task rule (paper III-E): "the robot prioritizes to help the
occluded holograms and then switch to the one with the highest cost".

Inputs are the object-level VPT of each human (``VptObject`` per hologram)
and which holograms are still to be collected. With several humans a
hologram is *occluded* when it is occluded for every human and its *cost* is
the lowest cost over the humans (the easiest view any of them has): the
robot helps where no human is about to help himself.

Rules (:class:`TaskPriority`):

* ``occluded-then-cost``: the paper's text (section IV-B): every hologram,
  occluded ones first, then the highest cost.
* ``hardest-nearest``: the paper's released prototype: only holograms that
  are hard for the humans, *occluded* or *costly* (cost at least
  ``costly``), and of those the nearest of the hardest class (occluded before
  costly). An easy hologram is left to the human.
* ``cost``, ``nearest``: for comparison.

``costly`` defaults to 0.5, an angle of 90 degrees from the gaze: beyond the
head's own turn (active cervical rotation about 70-80 degrees, Youdas et al.
1992, Phys Ther 72:770-780) plus half the HoloLens FoV, the human must turn
the body to see it. A modelling choice.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum

from sarw_edge.errors import PlanningError
from sarw_edge.protocol.frames import VptObject


class TaskPriority(StrEnum):
    """Orderings of the candidates. ``occluded-then-cost`` is the paper's."""

    OCCLUDED_THEN_COST = "occluded-then-cost"
    HARDEST_NEAREST = "hardest-nearest"
    COST = "cost"
    NEAREST = "nearest"


#: the cost from which a hologram counts as costly for ``hardest-nearest``
COSTLY = 0.5


@dataclass(frozen=True)
class Candidate:
    """A hologram the robot may fetch. ``position``: metres in ``map``."""

    hologram_id: str
    position: tuple[float, float, float]
    occluded: bool
    cost: float


def combine_views(
    views: Mapping[str, Sequence[VptObject]], hologram_ids: Iterable[str]
) -> dict[str, tuple[bool, float]]:
    """``{hologram_id: (occluded, cost)}`` over every human's view. A hologram no
    human's VPT mentions counts as occluded with infinite cost (nobody sees it)."""
    out: dict[str, tuple[bool, float]] = {}
    wanted = set(hologram_ids)
    for hid in sorted(wanted):
        seen = [o for objs in views.values() for o in objs if o.hologram_id == hid]
        if not seen:
            out[hid] = (True, float("inf"))
        else:
            out[hid] = (all(o.occluded for o in seen), min(o.cost for o in seen))
    return out


def rank_targets(
    candidates: Iterable[Candidate],
    rule: TaskPriority = TaskPriority.OCCLUDED_THEN_COST,
    robot_xy: tuple[float, float] | None = None,
    costly: float = COSTLY,
) -> list[Candidate]:
    """Candidates best first (``hardest-nearest`` drops the easy ones). Ties go
    to the nearer one (when ``robot_xy`` is given), then to the smaller id, so
    the order is deterministic."""
    items = list(candidates)

    def dist(c: Candidate) -> float:
        if robot_xy is None:
            return 0.0
        return math.hypot(c.position[0] - robot_xy[0], c.position[1] - robot_xy[1])

    if rule is TaskPriority.OCCLUDED_THEN_COST:
        return sorted(items, key=lambda c: (not c.occluded, -c.cost, dist(c), c.hologram_id))
    if rule is TaskPriority.HARDEST_NEAREST:
        hard = [c for c in items if c.occluded or c.cost >= costly]
        return sorted(hard, key=lambda c: (not c.occluded, dist(c), c.hologram_id))
    if rule is TaskPriority.COST:
        return sorted(items, key=lambda c: (-c.cost, dist(c), c.hologram_id))
    if rule is TaskPriority.NEAREST:
        if robot_xy is None:
            raise PlanningError("rank_targets: rule 'nearest' needs robot_xy", field="robot_xy")
        return sorted(items, key=lambda c: (dist(c), c.hologram_id))
    raise PlanningError(f"rank_targets: unknown rule {rule!r}", field="rule")  # pragma: no cover
