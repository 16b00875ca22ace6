"""Hand-overs offered to this gateway's humans, from the coordinator's
``coord/ownership/<id>`` stream (sans I/O).

The holder's offer is published there as an
:class:`~sarw_edge.protocol.frames.OwnershipOffer` naming ``to_agent`` (an
empty ``to_agent``: withdrawn); it ends with the next grant of that hologram
(taken by the one it was offered to, or anyone) or its release (put down,
or the holder's lease ended). An offer to another agent ends an offer to
this human. :class:`OfferBook` turns those events into :class:`OfferNote`
values, one per change a human sees (``/<human_id>/offers``): ``offered``
true once, false once.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass

from sarw_edge.protocol.frames import Frame, OwnershipGrant, OwnershipOffer, OwnershipRelease


@dataclass(frozen=True)
class OfferNote:
    """``from_agent`` offers ``hologram_id`` to ``human_id`` (``offered``), or no longer does."""

    human_id: str
    hologram_id: str
    from_agent: str
    offered: bool

    def data(self) -> str:
        """The ``std_msgs/String`` data: ``{"hologram_id", "from_agent", "offered"}`` as JSON."""
        return json.dumps({"hologram_id": self.hologram_id, "from_agent": self.from_agent, "offered": self.offered})


class OfferBook:
    """The open offers to ``humans``: hologram id -> (holder, human)."""

    def __init__(self, humans: Iterable[str]) -> None:
        self.humans = frozenset(humans)
        self._open: dict[str, tuple[str, str]] = {}

    def on_ownership(self, frame: Frame) -> list[OfferNote]:
        """An event of ``coord/ownership/<id>``: what this gateway's humans are told."""
        if isinstance(frame, OwnershipOffer):
            hid = frame.hologram_id
            new = (frame.agent_id, frame.to_agent)
            old = self._open.get(hid)
            if old == new:
                return []  # the same offer again
            out = self._end(hid)
            if frame.to_agent in self.humans:
                self._open[hid] = new
                out.append(OfferNote(frame.to_agent, hid, frame.agent_id, True))
            return out
        if isinstance(frame, OwnershipGrant | OwnershipRelease):
            return self._end(frame.hologram_id)
        return []

    def _end(self, hologram_id: str) -> list[OfferNote]:
        old = self._open.pop(hologram_id, None)
        return [] if old is None else [OfferNote(old[1], hologram_id, old[0], False)]

    def current(self, human_id: str) -> list[OfferNote]:
        """The offers open to ``human_id`` (what a new subscriber is told)."""
        return [OfferNote(h, hid, f, True) for hid, (f, h) in sorted(self._open.items()) if h == human_id]

    def clear(self) -> list[OfferNote]:
        """Every open offer ends (a new coordinator incarnation keeps none)."""
        out = [OfferNote(h, hid, f, False) for hid, (f, h) in sorted(self._open.items())]
        self._open.clear()
        return out
