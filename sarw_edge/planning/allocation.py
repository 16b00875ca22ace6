"""Multi-robot allocation: several robots split the ranked holograms.

Every robot agent runs the same deterministic rule on what it knows (the
ranked candidates and every robot's position), so robots agree without a
negotiation; the coordinator's exclusive claims settle the rare case where
their inputs differ (one claim wins, the loser re-allocates without it).

Rule: robots keep the target they already go for while it is still a
candidate (no dithering); then, in rank order, each remaining candidate goes
to the nearest robot without a target (ties: robot id).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from sarw_edge.planning.priority import Candidate


@dataclass(frozen=True)
class Assignment:
    """``targets``: robot id -> hologram id; robots left out get nothing."""

    targets: dict[str, str] = field(default_factory=dict)

    def of(self, robot_id: str) -> str | None:
        return self.targets.get(robot_id)


def allocate(
    robots: Mapping[str, tuple[float, float]],
    ranked: Sequence[Candidate],
    current: Mapping[str, str] | None = None,
) -> Assignment:
    """Assign each robot at most one candidate, no candidate to two robots.

    ``robots``: robot id -> (x, y) in ``map``; ``ranked``: best first;
    ``current``: robot id -> hologram id it is already going for.
    """
    by_id = {c.hologram_id: c for c in ranked}
    targets: dict[str, str] = {}
    taken: set[str] = set()
    for rid in sorted(current or {}):
        hid = (current or {})[rid]
        if rid in robots and hid in by_id and hid not in taken:
            targets[rid] = hid
            taken.add(hid)
    for c in ranked:
        free = [r for r in sorted(robots) if r not in targets]
        if not free:
            break
        if c.hologram_id in taken:
            continue
        best = min(
            free,
            key=lambda r: ((robots[r][0] - c.position[0]) ** 2 + (robots[r][1] - c.position[1]) ** 2, r),
        )
        targets[best] = c.hologram_id
        taken.add(c.hologram_id)
    return Assignment(targets)
