"""The game's rules (paper section IV): collect every hologram onto the table.

A hologram counts as *collected* when it rests in the game's drop zone (the
table top: :meth:`~sarw_edge.workspace.game.DropZone.contains`) and nobody
holds it; it is credited to the last agent that held it. A collected
hologram taken off the table again stops counting. The game ends when every
hologram of the game is collected (``complete``) or at the time limit
(``timeout``).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from sarw_edge.protocol.frames import HologramState
from sarw_edge.workspace.game import Game


@dataclass(frozen=True)
class Collected:
    hologram_id: str
    agent_id: str
    t: float  # seconds since the start


@dataclass(frozen=True)
class Uncollected:
    hologram_id: str
    agent_id: str
    t: float


@dataclass(frozen=True)
class Ended:
    reason: str  # "complete" | "timeout"
    t: float


RefereeEvent = Collected | Uncollected | Ended


@dataclass
class Referee:
    """Watches the hologram table; ``started_at`` is the game's time zero."""

    game: Game
    started_at: float
    time_limit_s: float = 900.0
    holders: dict[str, str] = field(default_factory=dict)
    collected: dict[str, Collected] = field(default_factory=dict)
    ended: Ended | None = None

    def update(self, states: Iterable[HologramState], now: float) -> list[RefereeEvent]:
        if self.ended is not None:
            return []
        t = now - self.started_at
        out: list[RefereeEvent] = []
        wanted = self.game.hologram_ids
        for s in states:
            if s.hologram_id not in wanted:
                continue
            if s.owner:
                self.holders[s.hologram_id] = s.owner
            on = s.owner == "" and self.game.drop_zone.contains(np.asarray(s.pose.position))
            was = s.hologram_id in self.collected
            if on and not was:
                ev = Collected(s.hologram_id, self.holders.get(s.hologram_id, ""), t)
                self.collected[s.hologram_id] = ev
                out.append(ev)
            elif was and not on:
                del self.collected[s.hologram_id]
                out.append(Uncollected(s.hologram_id, s.owner, t))
        if wanted and set(self.collected) >= wanted:
            self.ended = Ended("complete", t)
            out.append(self.ended)
        elif t >= self.time_limit_s:
            self.ended = Ended("timeout", t)
            out.append(self.ended)
        return out

    def summary(self, game: int = 0, humans: Iterable[str] = (), robots: Iterable[str] = ()) -> str:
        """A few lines: who collected what, and when; who played (``humans``
        and ``robots`` as the caller saw them). ``game`` > 0 names the game's
        number in a series."""
        lines = []
        by: dict[str, int] = {}
        for c in sorted(self.collected.values(), key=lambda c: c.t):
            by[c.agent_id] = by.get(c.agent_id, 0) + 1
        n = len(self.game.holograms)
        end = f"{self.ended.reason} in {self.ended.t:.1f} s" if self.ended else "not ended"
        which = f"game {game} ({self.game.name})" if game > 0 else f"game {self.game.name}"
        lines.append(f"{which}: {len(self.collected)}/{n} collected, {end}")
        for agent, k in sorted(by.items()):
            lines.append(f"  {agent or '?'}: {k} hologram(s)")
        humans, robots = sorted(humans), sorted(robots)
        if humans or robots:
            played = [f"humans {', '.join(humans)}" if humans else "", f"robots {', '.join(robots)}" if robots else ""]
            lines.append(f"  played: {'; '.join(p for p in played if p)}")
        return "\n".join(lines)
