"""Holograms a headset moves, held on the human's behalf (sans-I/O).

Headset apps know no claim protocol: they just publish a hologram's new
pose. :class:`Holds` turns that into the coordinator's protocol through the
workspace's one claimant, :class:`~sarw_edge.manipulation.ClaimClient`
(its retries of a claim left unanswered or answered ``pending``, its check
that an answer is for the hologram asked about): one ClaimClient per
connection and human it speaks for, with that connection's own liveliness
token, so a dropped connection ends its leases.

* the first move of a hologram starts a claim (:class:`SendClaim`) and keeps
  the newest pose while it is pending;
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

Methods take the time and return effects; the adapter sends each
:class:`SendClaim` / :class:`SendRelease` request and hands the replies back
(:meth:`Holds.on_claim_reply`, :meth:`Holds.on_release_reply`), as well as
every ``coord/ownership`` event (:meth:`Holds.on_ownership`). Nothing here
reads a clock or talks to a bus.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from sarw_edge.manipulation.client import ClaimClient, ClaimStatus, ClaimView, Outgoing
from sarw_edge.protocol.frames import AgentKind, Frame, Pose, Reply


class HoldState(StrEnum):
    CLAIMING = "claiming"
    HELD = "held"


@dataclass
class Hold:
    client: int
    human_id: str
    hologram_id: str
    state: HoldState
    since: float
    last_move: float
    pending: Pose | None = None
    sticky: bool = False


@dataclass(frozen=True)
class SendClaim:
    """A claim request to send; its replies go to :meth:`Holds.on_claim_reply`."""

    client: int
    human_id: str
    out: Outgoing


@dataclass(frozen=True)
class SendRelease:
    """A release request to send; its replies go to :meth:`Holds.on_release_reply`.
    ``call``: the service call waiting for its answer (``None``: nobody waits)."""

    client: int
    human_id: str
    out: Outgoing
    call: int | None = None


@dataclass(frozen=True)
class SendOffer:
    """An offer or withdrawal sent again (nobody answered it yet); its replies
    go to :meth:`Holds.on_offer_reply`."""

    client: int
    human_id: str
    out: Outgoing


@dataclass(frozen=True)
class SendMove:
    hologram_id: str
    human_id: str
    pose: Pose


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


@dataclass(frozen=True)
class Released:
    """The coordinator's answer to a :class:`SendRelease` that a call waits for."""

    call: int
    hologram_id: str
    ok: bool
    reason: str


Effect = SendClaim | SendRelease | SendOffer | SendMove | Granted | Refused | Released


class Holds:
    """Every hold of one gateway, keyed by (client, hologram); one
    :class:`ClaimClient` per (client, human)."""

    def __init__(
        self,
        workspace: str,
        source: str,
        release_after_s: float = 1.0,
        retry_after_s: float = 0.5,
        claim_timeout_s: float = 3.0,
        claim_retry_s: float = 0.1,
    ) -> None:
        self.workspace = workspace
        self.source = source
        self.release_after_s = release_after_s
        self.retry_after_s = retry_after_s
        self.claim_timeout_s = claim_timeout_s
        self.claim_retry_s = claim_retry_s
        self.holds: dict[tuple[int, str], Hold] = {}
        self.claimants: dict[tuple[int, str], ClaimClient] = {}
        self._refused_until: dict[tuple[int, str], float] = {}
        self.counters: dict[str, int] = {"claims": 0, "moves": 0, "moves_refused": 0, "releases": 0, "refusals": 0}

    def held_by(self, client: int, hologram_id: str) -> Hold | None:
        return self.holds.get((client, hologram_id))

    def claimant(self, client: int, human_id: str, token: str) -> ClaimClient:
        """The claimant of ``human_id`` on connection ``client`` (made on first use)."""
        k = (client, human_id)
        cc = self.claimants.get(k)
        if cc is None:
            cc = self.claimants[k] = ClaimClient(
                self.workspace,
                human_id,
                AgentKind.HUMAN,
                token,
                self.source,
                retry_s=self.claim_retry_s,
                timeout_s=self.claim_timeout_s,
            )
        return cc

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
            self.holds[k] = Hold(client, human_id, hologram_id, HoldState.CLAIMING, now, now, pose)
            return [self._claim(client, human_id, hologram_id, token, now)]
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
            return [Granted(client, hologram_id, h.human_id)] if h.state is HoldState.HELD else []
        self._refused_until.pop(k, None)
        self.holds[k] = Hold(client, human_id, hologram_id, HoldState.CLAIMING, now, now, None, sticky=True)
        return [self._claim(client, human_id, hologram_id, token, now)]

    # --- hand-over: the human takes a hologram a robot offers it
    def accept(self, client: int, human_id: str, hologram_id: str, token: str, now: float) -> list[Effect]:
        """Take the hologram offered to ``human_id`` (a service call): answered
        like a claim, and held until released."""
        k = (client, hologram_id)
        self._refused_until.pop(k, None)
        self.holds[k] = Hold(client, human_id, hologram_id, HoldState.CLAIMING, now, now, None, sticky=True)
        self.counters["accepts"] = self.counters.get("accepts", 0) + 1
        return [SendClaim(client, human_id, self.claimant(client, human_id, token).accept(hologram_id, now))]

    def _claim(self, client: int, human_id: str, hologram_id: str, token: str, now: float) -> SendClaim:
        self.counters["claims"] += 1
        return SendClaim(client, human_id, self.claimant(client, human_id, token).claim(hologram_id, now))

    def release(self, client: int, hologram_id: str | None, now: float, reason: str = "released") -> list[Effect]:
        """The app let go of ``hologram_id`` (``None``: of everything it holds)."""
        ks = [k for k in self.holds if k[0] == client and (hologram_id is None or k[1] == hologram_id)]
        return [self._drop(k, reason, now) for k in ks]

    def release_for(
        self, client: int, human_id: str, hologram_id: str, token: str, call: int, now: float
    ) -> list[Effect]:
        """An explicit release (a service call) of ``hologram_id`` for
        ``human_id``, held here or not; its answer comes as :class:`Released`."""
        h = self.holds.pop((client, hologram_id), None)
        if h is not None:
            self.counters["releases"] += 1
            human_id = h.human_id
        out = self.claimant(client, human_id, token).release(hologram_id, now, reason="released")
        return [SendRelease(client, human_id, out, call)]

    def disconnect(self, client: int, now: float) -> list[Effect]:
        ks = [k for k in self.holds if k[0] == client]
        for k in [k for k in self._refused_until if k[0] == client]:
            del self._refused_until[k]
        out: list[Effect] = [self._drop(k, "disconnected", now) for k in ks]
        for k in [k for k in self.claimants if k[0] == client]:
            del self.claimants[k]
        return out

    def _drop(self, k: tuple[int, str], reason: str, now: float) -> SendRelease:
        h = self.holds.pop(k)
        self.counters["releases"] += 1
        # a pending claim may still be granted: release anyway (it withdraws
        # the claim; the coordinator ignores a release from a non-holder)
        cc = self.claimants[(h.client, h.human_id)]
        return SendRelease(h.client, h.human_id, cc.release(h.hologram_id, now, reason=reason))

    # ------------------------------------------------------------------ from the coordinator

    def on_claim_reply(
        self, client: int, human_id: str, hologram_id: str, replies: list[tuple[str, Frame]], now: float
    ) -> list[Effect]:
        cc = self.claimants.get((client, human_id))
        if cc is None:
            return []  # the connection went away meanwhile
        return self._settle(client, human_id, cc.on_claim_reply(hologram_id, replies, now), now)

    def on_release_reply(self, e: SendRelease, replies: list[tuple[str, Frame]], now: float) -> list[Effect]:
        hid = e.out.hologram_id
        cc = self.claimants.get((e.client, e.human_id))
        if cc is not None and cc.on_release_reply(hid, replies, now).status is ClaimStatus.RELEASED:
            cc.forget(hid)  # nothing left to remember of it
        if e.call is None:
            return []
        answers = [f for _, f in replies if isinstance(f, Reply)]
        if not answers:
            return [Released(e.call, hid, False, "no coordinator answered")]
        ok = any(f.ok for f in answers)
        return [Released(e.call, hid, ok, "" if ok else answers[0].reason)]

    def on_offer_reply(self, e: SendOffer, replies: list[tuple[str, Frame]], now: float) -> list[Effect]:
        """The answer to an offer or withdrawal sent again: the claimant reads it
        (nobody waits for it: the service call was answered at the first send)."""
        cc = self.claimants.get((e.client, e.human_id))
        if cc is not None:
            cc.on_offer_reply(e.out.hologram_id, replies, now)
        return []

    def on_ownership(self, key: str, frame: Frame, now: float) -> list[Effect]:
        """An event of ``coord/ownership/<id>``: a grant decided after a claim
        window, a lease ended, a hologram taken."""
        out: list[Effect] = []
        for (client, human), cc in list(self.claimants.items()):
            view = cc.on_ownership(key, frame, now)
            if view is not None:
                out += self._settle(client, human, view, now)
        return out

    def _settle(self, client: int, human_id: str, view: ClaimView, now: float) -> list[Effect]:
        """What the claimant's new view of a hologram means for the hold."""
        k = (client, view.hologram_id)
        h = self.holds.get(k)
        if h is None or h.human_id != human_id:
            return []
        if view.status is ClaimStatus.GRANTED and h.state is HoldState.CLAIMING:
            h.state = HoldState.HELD
            h.last_move = max(h.last_move, now) if h.pending is not None else now
            out: list[Effect] = [Granted(client, view.hologram_id, human_id)]
            if h.pending is not None:
                self.counters["moves"] += 1
                out.append(SendMove(view.hologram_id, human_id, h.pending))
                h.pending = None
            return out
        if view.status is ClaimStatus.REFUSED and h.state is HoldState.CLAIMING:
            del self.holds[k]
            self._refused_until[k] = now + self.retry_after_s
            self.counters["refusals"] += 1
            reason = "claim timed out" if view.reason == "timeout" else view.reason
            return [Refused(client, view.hologram_id, human_id, view.owner, reason)]
        if view.status in (ClaimStatus.LOST, ClaimStatus.TRANSFERRED) and h.state is HoldState.HELD:
            del self.holds[k]  # released by the coordinator (lease ended), taken, or handed over
        return []

    # ------------------------------------------------------------------ time

    def tick(self, now: float) -> list[Effect]:
        """Retries of pending claims and unanswered releases, claims given up,
        idle holds released."""
        out: list[Effect] = []
        for (client, human), cc in list(self.claimants.items()):
            waiting = cc.pending()
            # the retries of claims and of releases not answered yet (an outage)
            out += [_resend(client, human, o) for o in cc.due(now)]
            for hid in waiting:
                view = cc.view(hid)
                if view.status is not ClaimStatus.PENDING:  # given up (timeout)
                    out += self._settle(client, human, view, now)
        for k, h in list(self.holds.items()):
            if h.state is HoldState.HELD and not h.sticky and now - h.last_move >= self.release_after_s:
                out.append(self._drop(k, "idle", now))
        for k, t in list(self._refused_until.items()):
            if now >= t:
                del self._refused_until[k]
        return out


def _resend(client: int, human_id: str, out: Outgoing) -> SendClaim | SendRelease | SendOffer:
    """The effect that sends ``out`` again, by its kind."""
    if out.kind == "claim":
        return SendClaim(client, human_id, out)
    if out.kind == "offer":
        return SendOffer(client, human_id, out)
    return SendRelease(client, human_id, out)
