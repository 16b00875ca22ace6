"""Holograms a headset moves, held on the human's behalf (sans-I/O).

Headset apps know no claim protocol: they just publish a hologram's new
pose. :class:`Holds` turns that into the coordinator's protocol, per
connection (each connection has its own liveliness token, so a dropped
connection ends its leases):

* the first move of a hologram sends a :class:`SendClaim` and keeps the
  newest pose while the claim is pending;
* a grant makes the hold ``HELD`` and sends the kept pose; later moves go
  out as :class:`SendMove` (poses in ``map``);
* a refusal drops the hold and the kept pose (the move is never relayed);
  :class:`Refused` tells the adapter to show that client the true state, and
  further moves of that hologram by that client are ignored for
  ``retry_after_s`` (so a drag at 60 Hz does not flood the coordinator);
* a hold the app has not moved for ``release_after_s`` is released, as is
  every hold of a client that asks (a release topic) or goes away;
  ``sticky`` holds (claimed through the ``/sarw/claim`` service) stay until
  released explicitly or the connection ends.

``handle``-style methods take the time and return effects; nothing here reads
a clock or talks to a bus.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from sarw_edge.protocol.frames import Pose


class HoldState(StrEnum):
    CLAIMING = "claiming"
    HELD = "held"


@dataclass
class Hold:
    client: int
    human_id: str
    hologram_id: str
    token: str
    state: HoldState
    since: float
    last_move: float
    pending: Pose | None = None
    sticky: bool = False


@dataclass(frozen=True)
class SendClaim:
    hologram_id: str
    human_id: str
    token: str


@dataclass(frozen=True)
class SendMove:
    hologram_id: str
    human_id: str
    pose: Pose


@dataclass(frozen=True)
class SendRelease:
    hologram_id: str
    human_id: str
    reason: str


@dataclass(frozen=True)
class Granted:
    """A claim succeeded (answers a service call waiting on it)."""

    client: int
    hologram_id: str
    human_id: str


@dataclass(frozen=True)
class Refused:
    client: int
    hologram_id: str
    human_id: str
    owner: str
    reason: str


Effect = SendClaim | SendMove | SendRelease | Granted | Refused


class Holds:
    """Every hold of one gateway, keyed by (client, hologram)."""

    def __init__(self, release_after_s: float = 1.0, retry_after_s: float = 0.5, claim_timeout_s: float = 3.0) -> None:
        self.release_after_s = release_after_s
        self.retry_after_s = retry_after_s
        self.claim_timeout_s = claim_timeout_s
        self.holds: dict[tuple[int, str], Hold] = {}
        self._refused_until: dict[tuple[int, str], float] = {}
        self.counters: dict[str, int] = {"claims": 0, "moves": 0, "moves_refused": 0, "releases": 0, "refusals": 0}

    def held_by(self, client: int, hologram_id: str) -> Hold | None:
        return self.holds.get((client, hologram_id))

    # ------------------------------------------------------------------ from the headset

    def move(self, client: int, human_id: str, hologram_id: str, token: str, pose: Pose, now: float) -> list[Effect]:
        """The app moved ``hologram_id`` to ``pose`` (in ``map``)."""
        k = (client, hologram_id)
        h = self.holds.get(k)
        if h is None:
            if now < self._refused_until.get(k, -1.0):
                self.counters["moves_refused"] += 1
                return []
            self._refused_until.pop(k, None)
            self.holds[k] = Hold(client, human_id, hologram_id, token, HoldState.CLAIMING, now, now, pose)
            self.counters["claims"] += 1
            return [SendClaim(hologram_id, human_id, token)]
        h.last_move = now
        if h.state is HoldState.CLAIMING:
            h.pending = pose
            return []
        self.counters["moves"] += 1
        return [SendMove(hologram_id, h.human_id, pose)]

    def claim(self, client: int, human_id: str, hologram_id: str, token: str, now: float) -> list[Effect]:
        """An explicit claim (a service call): held until released."""
        k = (client, hologram_id)
        h = self.holds.get(k)
        if h is not None:
            h.sticky = True
            return [Granted(client, hologram_id, human_id)] if h.state is HoldState.HELD else []
        self._refused_until.pop(k, None)
        self.holds[k] = Hold(client, human_id, hologram_id, token, HoldState.CLAIMING, now, now, None, sticky=True)
        self.counters["claims"] += 1
        return [SendClaim(hologram_id, human_id, token)]

    def release(self, client: int, hologram_id: str | None, now: float, reason: str = "released") -> list[Effect]:
        """The app let go of ``hologram_id`` (``None``: of everything it holds)."""
        ks = [k for k in self.holds if k[0] == client and (hologram_id is None or k[1] == hologram_id)]
        return [e for k in ks for e in self._drop(k, reason)]

    def disconnect(self, client: int) -> list[Effect]:
        ks = [k for k in self.holds if k[0] == client]
        for k in [k for k in self._refused_until if k[0] == client]:
            del self._refused_until[k]
        return [e for k in ks for e in self._drop(k, "disconnected")]

    def _drop(self, k: tuple[int, str], reason: str) -> list[Effect]:
        h = self.holds.pop(k)
        self.counters["releases"] += 1
        # a pending claim may still be granted: release anyway, the
        # coordinator ignores a release from a non-holder
        return [SendRelease(h.hologram_id, h.human_id, reason)]

    # ------------------------------------------------------------------ from the coordinator

    def find(self, hologram_id: str, human_id: str, token: str) -> Hold | None:
        for h in self.holds.values():
            if h.hologram_id == hologram_id and h.human_id == human_id and (not token or h.token == token):
                return h
        return None

    def granted(self, hologram_id: str, human_id: str, token: str, now: float) -> list[Effect]:
        """The coordinator granted a claim (its answer, or an ownership event)."""
        h = self.find(hologram_id, human_id, token)
        if h is None:
            return []
        out: list[Effect] = []
        if h.state is HoldState.CLAIMING:
            h.state = HoldState.HELD
            h.last_move = max(h.last_move, now) if h.pending is not None else now
            out.append(Granted(h.client, hologram_id, human_id))
            if h.pending is not None:
                self.counters["moves"] += 1
                out.append(SendMove(hologram_id, human_id, h.pending))
                h.pending = None
        return out

    def refused(self, hologram_id: str, human_id: str, token: str, owner: str, reason: str, now: float) -> list[Effect]:
        h = self.find(hologram_id, human_id, token)
        if h is None:
            return []
        k = (h.client, hologram_id)
        del self.holds[k]
        self._refused_until[k] = now + self.retry_after_s
        self.counters["refusals"] += 1
        return [Refused(h.client, hologram_id, human_id, owner, reason)]

    def lost(self, hologram_id: str, owner: str) -> list[Effect]:
        """The coordinator says ``hologram_id`` is no longer held by ``owner``
        (released, lease ended) or now held by someone else."""
        for k, h in list(self.holds.items()):
            if h.hologram_id == hologram_id and h.state is HoldState.HELD and (not owner or h.human_id == owner):
                del self.holds[k]
        return []

    # ------------------------------------------------------------------ time

    def tick(self, now: float) -> list[Effect]:
        out: list[Effect] = []
        for k, h in list(self.holds.items()):
            if h.state is HoldState.HELD and not h.sticky and now - h.last_move >= self.release_after_s:
                out += self._drop(k, "idle")
            elif h.state is HoldState.CLAIMING and now - h.since >= self.claim_timeout_s:
                del self.holds[k]
                out.append(Refused(h.client, h.hologram_id, h.human_id, "", "claim timed out"))
        for k, t in list(self._refused_until.items()):
            if now >= t:
                del self._refused_until[k]
        return out
