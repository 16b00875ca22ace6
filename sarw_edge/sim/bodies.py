"""Bodies on the floor: how far an agent may go before it comes too close to
another's body.

Humans and robots are discs (a human's ``body_radius``, a Kobuki's 0.177 m).
Each agent keeps a *clearance* to every other body: the sum of the two radii
plus a margin that covers how far the other may have moved since its position
was last seen (its top speed times the age of what we know of it). An agent
only checks the bodies ahead of it: moving away or sideways past a body is
always allowed, so two agents never lock each other in place by both
refusing to move.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class Body:
    """Another agent's body: centre in ``map`` and the clearance to keep from it."""

    agent_id: str
    x: float
    y: float
    clearance: float


def free_run(x: float, y: float, heading: float, bodies: Iterable[Body]) -> float:
    """How far (metres) a disc at ``(x, y)`` may move straight along
    ``heading`` (radians) before it is closer than a body's clearance to it;
    ``inf`` when nothing is in the way, 0 when it is already too close to a
    body ahead."""
    ux, uy = math.cos(heading), math.sin(heading)
    best = math.inf
    for b in bodies:
        dx, dy = b.x - x, b.y - y
        along = dx * ux + dy * uy
        if along <= 0.0:
            continue  # behind or beside: moving on takes us away from it
        lateral = abs(dx * uy - dy * ux)
        if lateral >= b.clearance:
            continue  # we pass it at more than the clearance
        s = along - math.sqrt(b.clearance * b.clearance - lateral * lateral)
        best = min(best, max(0.0, s))
    return best


def nearest_gap(x: float, y: float, bodies: Iterable[Body]) -> float:
    """The smallest ``distance - clearance`` over ``bodies`` (negative: too close)."""
    return min((math.hypot(b.x - x, b.y - y) - b.clearance for b in bodies), default=math.inf)
