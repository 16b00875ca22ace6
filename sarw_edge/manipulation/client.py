"""The claimant's side of the ownership protocol, sans I/O.

A :class:`ClaimClient` builds the frames to send and reads what comes back;
whoever owns the bus (a node, the gateway, a test) sends them::

    client = ClaimClient("ws", "robot1", AgentKind.ROBOT, node.token_key, source=node.source)
    out = client.claim("h1", now)                      # Outgoing(key, frame)
    node.request(out.key, out.frame, lambda r: client.on_claim_reply("h1", r, clock.now()))
    # subscribe keys.pattern(ws, "coord.ownership") -> client.on_ownership(key, frame, now)
    # in tick: for out in client.due(now): send it the same way (retries of pending claims)
    client.view("h1").status        # PENDING, GRANTED, REFUSED (with owner), LOST, ...

Protocol (see :mod:`sarw_edge.kinds.coordinator`): a claim is answered with a
grant or a refusal naming the owner; for a free hologram the answer comes when
the coordinator's claim window settles. The decision is also published as an
``OwnershipGrant`` on ``coord/ownership/<id>``. A claim left unanswered, or
answered ``"pending"`` (a window that did not settle in time, an older
coordinator), is sent again every ``retry_s`` and given up after
``timeout_s`` (status REFUSED, reason ``"timeout"``). A release of our
hologram by the coordinator (lease ended, removed) makes it LOST; so does a
hologram state newer than our grant that names another owner or none
(:meth:`ClaimClient.on_state`: the release event was missed, e.g. while our
host was cut off and the coordinator ended the lease). Keys name the agent
(``coord/claim/<hologram>/<agent>``, ``hologram/<hologram>/move/<agent>``).

**Hand-over** (an atomic transfer in the coordinator)::

    out = client.offer("h1", "alice", now)     # the holder: OFFERED (still ours)
    # alice's client: client.offers() == {"h1": "robot1"} once the offer event arrived
    out = client.accept("h1", now)             # alice: PENDING -> GRANTED
    # robot1's client reads alice's grant: TRANSFERRED

``withdraw`` takes an offer back (GRANTED again). An accept is answered at
once; one left unanswered is sent again like a claim.
**Outages** (the coordinator restarting): a release is sent again every
``release_retry_s`` until it is answered, and given up after
``release_timeout_s`` (status RELEASED, reason ``"undelivered"``); releasing
is idempotent (the coordinator answers a release of what one does not hold
``not_holder`` and changes nothing), so a repeated one is harmless. Offers
and withdrawals are sent again likewise until answered (a repeated offer
replaces itself, a repeated withdrawal is answered ``no_offer``); an offer
given up leaves the hologram ours (GRANTED, reason ``"undelivered"``). ``due``
returns the retries of claims, releases and offers alike (``Outgoing.kind``;
answer them through :meth:`ClaimClient.on_reply`). Whoever watches the
coordinator's ``coord/epoch/<n>`` token tells the client with
:meth:`ClaimClient.on_coordinator`: while it is gone nothing is resent and
:meth:`ClaimClient.move` holds the newest move of each held hologram
instead of returning it; when it is back every retry is due at once and the
held moves come back to be published. A hologram the coordinator says we hold
that we do not (a restarted agent, a release given up) is an orphan
(:meth:`ClaimClient.orphans`): claim it again to carry on, or release it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from enum import StrEnum

from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    AgentKind,
    Frame,
    Header,
    HologramMove,
    HologramState,
    OwnershipAccept,
    OwnershipClaim,
    OwnershipGrant,
    OwnershipOffer,
    OwnershipRefusal,
    OwnershipRelease,
    Pose,
    Reply,
)


class ClaimStatus(StrEnum):
    NONE = "none"
    PENDING = "pending"
    GRANTED = "granted"
    REFUSED = "refused"
    RELEASING = "releasing"
    RELEASED = "released"
    #: the coordinator released it (our lease ended, or it was removed)
    LOST = "lost"
    #: ours, offered to ``offered_to`` (sending or standing)
    OFFERED = "offered"
    #: the agent we offered it to accepted it: it is theirs now
    TRANSFERRED = "transferred"


@dataclass(frozen=True)
class ClaimView:
    """Where one hologram stands for this agent. ``owner`` names the holder
    when refused; ``version`` the hologram's version at the grant."""

    hologram_id: str
    status: ClaimStatus = ClaimStatus.NONE
    owner: str = ""
    reason: str = ""
    version: int = 0
    since: float = 0.0
    #: the coordinator incarnation of ``version`` (versions compare as (epoch, version))
    epoch: int = 0
    #: the agent our hologram is offered to (status OFFERED)
    offered_to: str = ""


@dataclass(frozen=True)
class Outgoing:
    """A request to send: ``node.request(out.key, out.frame, ...)``."""

    hologram_id: str
    key: str
    frame: OwnershipClaim | OwnershipRelease | OwnershipOffer | OwnershipAccept

    @property
    def kind(self) -> str:
        """``"claim"`` (an accept is answered like one), ``"release"`` or ``"offer"``."""
        if isinstance(self.frame, OwnershipClaim | OwnershipAccept):
            return "claim"
        return "offer" if isinstance(self.frame, OwnershipOffer) else "release"


@dataclass
class _PendingOffer:
    #: the agent offered to ("": a withdrawal)
    to_agent: str
    since: float
    next_at: float


@dataclass
class _PendingRelease:
    pose: Pose | None
    reason: str
    since: float
    next_at: float


class ClaimClient:
    """Claims and releases of one agent (any number of holograms)."""

    def __init__(
        self,
        workspace: str,
        agent_id: str,
        agent_kind: AgentKind,
        token: str,
        source: str = "",
        priority: int = 0,
        retry_s: float = 0.03,
        timeout_s: float = 3.0,
        release_retry_s: float = 0.25,
        release_timeout_s: float = 60.0,
    ) -> None:
        self.workspace = workspace
        self.agent_id = agent_id
        self.agent_kind = agent_kind
        self.token = token
        self.source = source or agent_id
        self.priority = priority
        self.retry_s = retry_s
        self.timeout_s = timeout_s
        self.release_retry_s = release_retry_s
        self.release_timeout_s = release_timeout_s
        #: whether the coordinator is there (as its token says); unknown counts as up
        self.coordinator_up = True
        self._views: dict[str, ClaimView] = {}
        self._retry_at: dict[str, float] = {}
        self._accepting: set[str] = set()
        #: hologram id -> the holder offering it to us
        self._offers: dict[str, str] = {}
        self._releases: dict[str, _PendingRelease] = {}
        #: offers and withdrawals of our holograms not yet answered
        self._offers_out: dict[str, _PendingOffer] = {}
        self._held_moves: dict[str, HologramMove] = {}
        self._seq = 0
        #: figures for health frames: releases resent, given up; moves held
        self.counters: dict[str, int] = {
            "releases_resent": 0,
            "releases_undelivered": 0,
            "offers_resent": 0,
            "offers_undelivered": 0,
            "moves_held": 0,
        }

    # ------------------------------------------------------------------ reads

    def view(self, hologram_id: str) -> ClaimView:
        return self._views.get(hologram_id) or ClaimView(hologram_id)

    def status(self, hologram_id: str) -> ClaimStatus:
        return self.view(hologram_id).status

    def pending(self) -> list[str]:
        """Holograms with a claim waiting for its decision."""
        return list(self._retry_at)

    def knows(self, hologram_id: str) -> bool:
        return hologram_id in self._views

    def known(self) -> list[str]:
        """Every hologram this client has a view of."""
        return list(self._views)

    def holding(self) -> list[str]:
        return [h for h, v in self._views.items() if v.status in (ClaimStatus.GRANTED, ClaimStatus.OFFERED)]

    def offers(self) -> dict[str, str]:
        """Holograms offered to us: hologram id -> the holder offering it."""
        return dict(self._offers)

    # ------------------------------------------------------------------ requests

    def _header(self, now: float) -> Header:
        self._seq += 1
        return Header(stamp=now, frame_id="map", source=self.source, seq=self._seq)

    def _claim_frame(self, hologram_id: str, now: float) -> Outgoing:
        frame = OwnershipClaim(
            self._header(now), hologram_id, self.agent_id, self.agent_kind, self.token, self.priority
        )
        return Outgoing(
            hologram_id, keys.key(self.workspace, "coord.claim", hologram_id=hologram_id, agent_id=self.agent_id), frame
        )

    def _accept_frame(self, hologram_id: str, now: float) -> Outgoing:
        frame = OwnershipAccept(self._header(now), hologram_id, self.agent_id, self.agent_kind, self.token)
        return Outgoing(
            hologram_id,
            keys.key(self.workspace, "coord.accept", hologram_id=hologram_id, agent_id=self.agent_id),
            frame,
        )

    def claim(self, hologram_id: str, now: float) -> Outgoing:
        """Start claiming ``hologram_id`` (PENDING until an answer decides). A
        release of it still undelivered is dropped: claiming says we want it."""
        self._views[hologram_id] = ClaimView(hologram_id, ClaimStatus.PENDING, since=now)
        self._retry_at[hologram_id] = now + self.retry_s
        self._accepting.discard(hologram_id)
        self._releases.pop(hologram_id, None)
        self._offers_out.pop(hologram_id, None)
        return self._claim_frame(hologram_id, now)

    def accept(self, hologram_id: str, now: float) -> Outgoing:
        """Take the hologram offered to us (PENDING until the answer: GRANTED or REFUSED)."""
        self._views[hologram_id] = ClaimView(hologram_id, ClaimStatus.PENDING, since=now)
        self._retry_at[hologram_id] = now + self.retry_s
        self._accepting.add(hologram_id)
        return self._accept_frame(hologram_id, now)

    def offer(self, hologram_id: str, to_agent: str, now: float) -> Outgoing:
        """Offer our hologram to ``to_agent`` (OFFERED; ours until they accept).
        Not ours: sent all the same, the coordinator refuses it. Sent again
        by :meth:`due` until answered."""
        v = self.view(hologram_id)
        if v.status in (ClaimStatus.GRANTED, ClaimStatus.OFFERED):
            self._views[hologram_id] = replace(v, status=ClaimStatus.OFFERED, offered_to=to_agent, since=now)
            self._offers_out[hologram_id] = _PendingOffer(to_agent, now, now + self.release_retry_s)
        return self._offer_frame(hologram_id, to_agent, now)

    def withdraw(self, hologram_id: str, now: float) -> Outgoing:
        """Take an offer back: ours again (GRANTED), unless it was accepted meanwhile."""
        v = self.view(hologram_id)
        if v.status is ClaimStatus.OFFERED:
            self._views[hologram_id] = replace(v, status=ClaimStatus.GRANTED, offered_to="", since=now)
            self._offers_out[hologram_id] = _PendingOffer("", now, now + self.release_retry_s)
        return self._offer_frame(hologram_id, "", now)

    def _offer_frame(self, hologram_id: str, to_agent: str, now: float) -> Outgoing:
        frame = OwnershipOffer(self._header(now), hologram_id, self.agent_id, to_agent)
        return Outgoing(
            hologram_id, keys.key(self.workspace, "coord.offer", hologram_id=hologram_id, agent_id=self.agent_id), frame
        )

    def _release_frame(self, hologram_id: str, now: float, r: _PendingRelease) -> Outgoing:
        frame = OwnershipRelease(self._header(now), hologram_id, self.agent_id, r.pose, r.reason)
        return Outgoing(
            hologram_id,
            keys.key(self.workspace, "coord.release", hologram_id=hologram_id, agent_id=self.agent_id),
            frame,
        )

    def release(self, hologram_id: str, now: float, pose: Pose | None = None, reason: str = "") -> Outgoing:
        """Put ``hologram_id`` down (at ``pose``, else where it is), or withdraw a
        pending claim. Sent again by :meth:`due` until answered."""
        v = self.view(hologram_id)
        self._views[hologram_id] = replace(v, status=ClaimStatus.RELEASING, since=now)
        self._retry_at.pop(hologram_id, None)
        self._held_moves.pop(hologram_id, None)
        self._offers_out.pop(hologram_id, None)
        r = self._releases[hologram_id] = _PendingRelease(pose, reason, now, now + self.release_retry_s)
        return self._release_frame(hologram_id, now, r)

    def due(self, now: float) -> list[Outgoing]:
        """Requests to send again now: pending claims every ``retry_s``, releases,
        offers and withdrawals not yet answered every ``release_retry_s`` (none
        while the coordinator is known to be gone: :meth:`on_coordinator` makes
        them due when it is back). An offer unanswered for ``release_timeout_s``
        is given up: the hologram is ours as before (GRANTED, reason
        ``"undelivered"``)."""
        out = []
        for hid, o in list(self._offers_out.items()):
            v = self._views.get(hid)
            wanted = ClaimStatus.OFFERED if o.to_agent else ClaimStatus.GRANTED
            if v is None or v.status is not wanted or v.offered_to != o.to_agent:
                del self._offers_out[hid]
            elif now - o.since > self.release_timeout_s:
                del self._offers_out[hid]
                self.counters["offers_undelivered"] += 1
                self._views[hid] = replace(
                    v, status=ClaimStatus.GRANTED, offered_to="", reason="undelivered", since=now
                )
            elif self.coordinator_up and now >= o.next_at:
                o.next_at = now + self.release_retry_s
                self.counters["offers_resent"] += 1
                out.append(self._offer_frame(hid, o.to_agent, now))
        for hid, r in list(self._releases.items()):
            v = self._views.get(hid)
            if v is None or v.status is not ClaimStatus.RELEASING:
                del self._releases[hid]
            elif now - r.since > self.release_timeout_s:
                del self._releases[hid]
                self.counters["releases_undelivered"] += 1
                self._views[hid] = replace(v, status=ClaimStatus.RELEASED, reason="undelivered", since=now)
            elif self.coordinator_up and now >= r.next_at:
                r.next_at = now + self.release_retry_s
                self.counters["releases_resent"] += 1
                out.append(self._release_frame(hid, now, r))
        for hid, at in list(self._retry_at.items()):
            v = self._views.get(hid)
            if v is None or v.status is not ClaimStatus.PENDING:
                self._retry_at.pop(hid, None)
                continue
            if now - v.since > self.timeout_s:
                self._retry_at.pop(hid, None)
                self._views[hid] = replace(v, status=ClaimStatus.REFUSED, reason="timeout", since=now)
                continue
            if now >= at and self.coordinator_up:
                self._retry_at[hid] = now + self.retry_s
                out.append(self._accept_frame(hid, now) if hid in self._accepting else self._claim_frame(hid, now))
        return out

    def on_coordinator(self, alive: bool, now: float) -> list[Outgoing]:
        """The coordinator's token came (``alive``) or went. When it comes back,
        every pending claim, release, offer and withdrawal is due now: the
        requests to send."""
        self.coordinator_up = alive
        if not alive:
            return []
        for r in self._releases.values():
            r.next_at = now
        for o in self._offers_out.values():
            o.next_at = now
        for hid in self._retry_at:
            self._retry_at[hid] = now
        return self.due(now)

    def move(self, hologram_id: str, pose: Pose, now: float) -> HologramMove:
        """The ``HologramMove`` of a held hologram to ``pose``; while the
        coordinator is gone it is also kept (the newest only) for
        :meth:`held_moves`. Publish it on ``hologram/<id>/move`` either way
        (it costs nothing and reaches the coordinator if it is in fact there)."""
        frame = HologramMove(self._header(now), hologram_id, self.agent_id, pose)
        if not self.coordinator_up:
            self._held_moves[hologram_id] = frame
            self.counters["moves_held"] += 1
        return frame

    def held_moves(self) -> list[tuple[str, HologramMove]]:
        """The newest move of each hologram still held, made while the
        coordinator was gone, with its key: publish them once it is back."""
        out = [
            (keys.key(self.workspace, "hologram.move", hologram_id=hid, agent_id=self.agent_id), m)
            for hid, m in self._held_moves.items()
            if self.status(hid) in (ClaimStatus.GRANTED, ClaimStatus.OFFERED)
        ]
        self._held_moves.clear()
        return out

    def orphans(self, states: Iterable[HologramState]) -> list[str]:
        """Holograms the coordinator's table says this agent holds that this
        client never asked for (a hold of a previous incarnation of the agent)
        or whose release it gave up. (Any other view is this client's own
        business: a table a moment behind its answers says nothing new.)"""
        out = []
        for s in states:
            if s.owner != self.agent_id:
                continue
            v = self.view(s.hologram_id)
            if v.status is ClaimStatus.NONE or (v.status is ClaimStatus.RELEASED and v.reason == "undelivered"):
                out.append(s.hologram_id)
        return out

    # ------------------------------------------------------------------ answers and events

    def on_claim_reply(self, hologram_id: str, replies: list[tuple[str, Frame]], now: float) -> ClaimView:
        """Read the answer of a claim (``[]``: no coordinator answered; retried)."""
        v = self.view(hologram_id)
        if v.status is not ClaimStatus.PENDING:
            return v  # decided already (e.g. by the ownership event)
        for _key, f in replies:
            if isinstance(f, OwnershipGrant) and f.hologram_id == hologram_id:
                if f.agent_id == self.agent_id:
                    return self._set(hologram_id, ClaimStatus.GRANTED, f.agent_id, "", f.version, now, f.epoch)
                return self._set(hologram_id, ClaimStatus.REFUSED, f.agent_id, "held", 0, now)
            if isinstance(f, OwnershipRefusal) and f.hologram_id == hologram_id:
                if f.reason == "pending" and not f.owner:
                    return v
                return self._set(hologram_id, ClaimStatus.REFUSED, f.owner, f.reason, 0, now)
        return v

    def on_reply(self, out: Outgoing, replies: list[tuple[str, Frame]], now: float) -> ClaimView:
        """Read the answer to ``out``, a claim (or an accept), a release or an offer."""
        if out.kind == "claim":
            return self.on_claim_reply(out.hologram_id, replies, now)
        if out.kind == "offer":
            return self.on_offer_reply(out.hologram_id, replies, now)
        return self.on_release_reply(out.hologram_id, replies, now)

    def on_offer_reply(self, hologram_id: str, replies: list[tuple[str, Frame]], now: float) -> ClaimView:
        """Read the answer of an offer or a withdrawal (``[]``: no coordinator
        answered; sent again): an offer refused (not ours any more, ...) -> back
        to GRANTED."""
        v = self.view(hologram_id)
        for _key, f in replies:
            if not isinstance(f, Reply):
                continue
            self._offers_out.pop(hologram_id, None)
            if not f.ok and v.status is ClaimStatus.OFFERED:
                self._views[hologram_id] = replace(v, status=ClaimStatus.GRANTED, offered_to="", reason=f.reason)
                return self._views[hologram_id]
            return v
        return v

    def on_release_reply(self, hologram_id: str, replies: list[tuple[str, Frame]], now: float) -> ClaimView:
        v = self.view(hologram_id)
        if v.status is not ClaimStatus.RELEASING:
            return v
        for _key, f in replies:
            if isinstance(f, Reply):
                if f.ok:
                    return self._set(hologram_id, ClaimStatus.RELEASED, "", f.reason, f.version, now)
                # not ours (any more): nothing to release
                return self._set(hologram_id, ClaimStatus.RELEASED, "", f.reason or "not_holder", f.version, now)
        return v

    def on_ownership(self, key: str, frame: Frame, now: float) -> ClaimView | None:
        """Read an event of ``coord/ownership/<id>``; the new view when it concerns us."""
        hid = getattr(frame, "hologram_id", "")
        if isinstance(frame, OwnershipOffer):
            if frame.to_agent == self.agent_id:
                self._offers[hid] = frame.agent_id
            else:
                self._offers.pop(hid, None)
            return None
        if isinstance(frame, OwnershipGrant | OwnershipRelease):
            self._offers.pop(hid, None)  # the offer ended: taken (by us or not), or put down
        if isinstance(frame, OwnershipGrant):
            v = self._views.get(frame.hologram_id)
            if v is None:
                return None
            if v.status is ClaimStatus.OFFERED and frame.agent_id == v.offered_to:
                return self._set(frame.hologram_id, ClaimStatus.TRANSFERRED, frame.agent_id, "transferred", 0, now)
            if v.status is ClaimStatus.PENDING:
                if frame.agent_id == self.agent_id and frame.token == self.token:
                    return self._set(
                        frame.hologram_id, ClaimStatus.GRANTED, frame.agent_id, "", frame.version, now, frame.epoch
                    )
                if frame.agent_id != self.agent_id:
                    return self._set(frame.hologram_id, ClaimStatus.REFUSED, frame.agent_id, "held", 0, now)
            if v.status in (ClaimStatus.GRANTED, ClaimStatus.OFFERED) and frame.agent_id != self.agent_id:
                return self._set(frame.hologram_id, ClaimStatus.LOST, frame.agent_id, "taken", 0, now)
            return None
        if isinstance(frame, OwnershipRelease) and frame.agent_id == self.agent_id:
            v = self._views.get(frame.hologram_id)
            if v is None:
                return None
            if v.status in (ClaimStatus.GRANTED, ClaimStatus.OFFERED):
                return self._set(frame.hologram_id, ClaimStatus.LOST, "", frame.reason, 0, now)
            if v.status is ClaimStatus.RELEASING:
                return self._set(frame.hologram_id, ClaimStatus.RELEASED, "", frame.reason, 0, now)
        return None

    def on_state(self, state: HologramState, epoch: int, now: float) -> ClaimView | None:
        """Read a hologram state of the coordinator (incarnation ``epoch``); the
        new view when it shows that a hologram we hold, or release, is no longer ours."""
        v = self._views.get(state.hologram_id)
        if v is None or (epoch, state.version) <= (v.epoch, v.version) or state.owner == self.agent_id:
            return None
        if v.status is ClaimStatus.OFFERED and state.owner == v.offered_to and not state.removed:
            # the accept's grant event was missed: the state shows the hand-over
            return self._set(
                state.hologram_id, ClaimStatus.TRANSFERRED, state.owner, "transferred", state.version, now, epoch
            )
        if v.status in (ClaimStatus.GRANTED, ClaimStatus.OFFERED):
            reason = "removed" if state.removed else "lease ended"
            return self._set(state.hologram_id, ClaimStatus.LOST, state.owner, reason, state.version, now, epoch)
        if v.status is ClaimStatus.RELEASING:
            # our release was applied if the hologram lies where we put it
            # down; else the lease had ended first and it lies where it was then
            r = self._releases.get(state.hologram_id)
            put = r.pose if r is not None else None
            if put is not None and not _same_place(put, state.pose):
                return self._set(
                    state.hologram_id, ClaimStatus.LOST, state.owner, "lease ended", state.version, now, epoch
                )
            return self._set(state.hologram_id, ClaimStatus.RELEASED, "", "released", state.version, now, epoch)
        return None

    def forget(self, hologram_id: str) -> None:
        self._views.pop(hologram_id, None)
        self._retry_at.pop(hologram_id, None)
        self._accepting.discard(hologram_id)
        self._releases.pop(hologram_id, None)
        self._offers_out.pop(hologram_id, None)
        self._held_moves.pop(hologram_id, None)

    def _set(
        self, hid: str, status: ClaimStatus, owner: str, reason: str, version: int, now: float, epoch: int = 0
    ) -> ClaimView:
        v = ClaimView(hid, status, owner, reason, version, now, epoch)
        self._views[hid] = v
        if status is not ClaimStatus.PENDING:
            self._retry_at.pop(hid, None)
            self._accepting.discard(hid)
        if status is not ClaimStatus.RELEASING:
            self._releases.pop(hid, None)
        if status not in (ClaimStatus.GRANTED, ClaimStatus.OFFERED):
            self._held_moves.pop(hid, None)
            self._offers_out.pop(hid, None)
        return v


def _same_place(a: Pose, b: Pose, tol_m: float = 1e-3) -> bool:
    return all(abs(float(x) - float(y)) <= tol_m for x, y in zip(a.position, b.position, strict=True))
