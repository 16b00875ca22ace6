"""The coordinator's state machine: the authoritative hologram table and its
ownership rules, sans I/O. ``handle(event, now) -> list[Effect]``.

Rules (paper section III-D):

* **Exclusive ownership.** A hologram has at most one owner. A claim never
  takes a hologram from its holder: it is refused naming the owner. The
  holder claiming again is granted again (its lease moves to the token it
  names, e.g. after a restart of the same agent).
* **Claim window.** The first claim for a free hologram opens a window of
  ``claim_window_s``; every claim for it inside the window is a candidate
  and is answered ``PENDING`` (with the settle time). When the window ends
  the winner is the candidate with the smallest
  ``(kind rank, -priority, claim stamp, agent id)``, kind rank being
  human 0, robot 1, system 2: a human before a robot, then the higher
  ``priority``, then the earlier claim, then the smaller id. The grant is
  journaled and published as an ownership event; a candidate that claims
  again after the window gets the decision (grant, or refusal naming the
  owner). With ``claim_window_s == 0`` claims are settled on arrival.
* **Leases.** A grant is tied to the claimant's liveliness token. When the
  token goes the hologram is released where it last was (``lease_ended``).
  A lease whose token has not been seen alive (yet) must be confirmed within
  ``token_grace_s`` (``restart_grace_s`` for leases restored after a
  restart) or it ends (``lease_unconfirmed``). A claim naming a token already
  seen gone is refused.
* **Hand-over.** The holder may offer its hologram to one named agent
  (:class:`Offer`); the hologram stays the holder's, so a claim by anyone
  else is refused, as without an offer. When the named agent accepts (:class:`Accept`)
  ownership passes to it in one step: one journaled row, one grant
  (``reason="transferred"``), never a moment in which the hologram is free.
  An accept by anyone but the named agent is refused (``not_offered``). A
  new offer replaces the old; the offer ends when the holder withdraws it
  (an empty ``to_agent``), releases the hologram or loses its lease. An
  offer is journaled with its hologram's row before it is acknowledged, so a
  restarted coordinator still has it (and the named agent's accept works);
  a restored offer ends with its restored lease, when the holder is not seen
  within ``restart_grace_s``.
* **Moves** are applied only from the holder; any other move changes nothing
  and is counted (``moves_refused``, ``moves_unknown``).
* **Spawn and remove** are open to every agent unless ``spawners`` lists the
  allowed ones; removing a held hologram is for its holder only. A spawn
  must name a model whose bytes the adapter stored (:class:`ModelAdded`).
* **Reset** (between two games): each hologram named goes back to the pose
  given, free: a holder's lease ends (an ownership release with the reset's
  reason), an offer goes, a removed hologram is spawned again (its model
  must be stored). One journaled row per hologram, one ``StatesChanged``
  with them all, and an ``Ack`` whose version is the first the reset handed
  out, so every hologram it put back has that version or a later one.
  Holograms not named are left alone; open claim windows stay open.
* **State rows**: ``owner`` and ``attached_to`` both name the holder while
  a hologram is held (the carried hologram moves with that agent), and are
  empty when it is free; a removal is published once with ``removed=True``.
* **Versions** come from one counter over the whole table, so they only grow,
  per hologram and overall. The counter is reserved in blocks
  (:class:`JournalVersions`, journaled before a version of the block is
  used), so a restart resumes above every version ever handed out.

Effects come in the order the adapter must run them (journal before ack);
see :mod:`sarw_edge.coordinator.events`.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from sarw_edge.coordinator.events import (
    Accept,
    Ack,
    Answer,
    Claim,
    ClaimAnswer,
    ClaimResult,
    Effect,
    Event,
    FlushPoses,
    JournalRemove,
    JournalRow,
    JournalVersions,
    KeepAlive,
    ModelAdded,
    Move,
    Offer,
    Offered,
    OwnershipChanged,
    Release,
    Remove,
    Reset,
    Row,
    Spawn,
    Spawned,
    StatesChanged,
    Tick,
    TokenGone,
    TokenSeen,
)
from sarw_edge.errors import CoordinatorError
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import AgentKind, HologramState, Pose

KIND_RANK: dict[AgentKind, int] = {AgentKind.HUMAN: 0, AgentKind.ROBOT: 1, AgentKind.SYSTEM: 2}


def claim_rank(claim: Claim) -> tuple[int, int, float, str]:
    """The settling order of a claim window: smallest wins."""
    return (KIND_RANK.get(claim.agent_kind, 3), -claim.priority, claim.stamp, claim.agent_id)


@dataclass(frozen=True)
class CoordinatorConfig:
    """Times in seconds."""

    claim_window_s: float = 0.02
    token_grace_s: float = 3.0
    restart_grace_s: float = 3.0
    flush_interval_s: float = 0.05
    keepalive_s: float = 1.0
    version_block: int = 10_000
    #: agent ids allowed to spawn and remove; ``None``: every agent
    spawners: frozenset[str] | None = None
    #: how many gone tokens to remember (claims naming them are refused)
    gone_memory: int = 10_000

    def __post_init__(self) -> None:
        for name in ("claim_window_s", "token_grace_s", "restart_grace_s"):
            if getattr(self, name) < 0:
                raise CoordinatorError(f"config {name}: expected >= 0, got {getattr(self, name)}", field=name)
        if not 0 < self.flush_interval_s <= 0.1:
            raise CoordinatorError(
                f"config flush_interval_s: expected in (0, 0.1], got {self.flush_interval_s}", field="flush_interval_s"
            )
        if self.keepalive_s <= 0:
            raise CoordinatorError(f"config keepalive_s: expected > 0, got {self.keepalive_s}", field="keepalive_s")
        if self.version_block < 1:
            raise CoordinatorError(
                f"config version_block: expected >= 1, got {self.version_block}", field="version_block"
            )


class _Entry:
    """One live hologram (mutable: the core owns it alone)."""

    __slots__ = (
        "_state",
        "confirm_by",
        "hologram_id",
        "model_hash",
        "offer_to",
        "owner",
        "owner_kind",
        "pose",
        "token",
        "version",
    )

    def __init__(self, hologram_id: str, model_hash: str, pose: Pose, version: int) -> None:
        self.hologram_id = hologram_id
        self.model_hash = model_hash
        self.pose = pose
        self.version = version
        self.owner = ""
        self.owner_kind: AgentKind | None = None
        self.token = ""
        #: an unconfirmed lease ends at this time; ``inf`` when confirmed or free
        self.confirm_by = math.inf
        #: the agent the holder offered it to ("" none)
        self.offer_to = ""
        self._state: HologramState | None = None

    def state(self) -> HologramState:
        s = self._state
        if s is None:
            s = self._state = HologramState(
                self.hologram_id, self.model_hash, self.pose, self.owner, self.owner, self.version, False
            )
        return s

    def row(self) -> Row:
        return Row(
            self.hologram_id,
            self.model_hash,
            self.pose,
            self.version,
            self.owner,
            self.owner_kind,
            self.token,
            self.offer_to,
        )


class _Window:
    __slots__ = ("candidates", "settle_at")

    def __init__(self, settle_at: float) -> None:
        self.settle_at = settle_at
        self.candidates: dict[str, Claim] = {}


def check_token(token: str) -> str:
    """A claim's token must be a ``live/<device>/<node>/<incarnation>`` key."""
    try:
        parsed = keys.parse(token)
    except Exception:
        parsed = None
    if parsed is None or parsed.stream != "live":
        raise CoordinatorError(f"field 'token': expected a live/<device>/<node>/<incarnation> key, got {token!r}")
    return token


class Coordinator:
    """The hologram table. Not thread-safe: one adapter thread calls ``handle``."""

    def __init__(self, config: CoordinatorConfig | None = None, now: float = 0.0) -> None:
        self.config = config or CoordinatorConfig()
        self._rows: dict[str, _Entry] = {}
        self._windows: dict[str, _Window] = {}  # in settle order (constant window)
        self._unconfirmed: list[tuple[float, str]] = []  # heap of (confirm_by, hologram id); stale ones skipped
        self._by_token: dict[str, set[str]] = {}
        self._alive: set[str] = set()
        self._gone: dict[str, None] = {}
        self._checked: dict[str, None] = {}  # tokens that parsed (bounded)
        self._models: set[str] = set()
        self._dirty: dict[str, None] = {}
        self._version = 0
        self._reserved = 0
        self._last_flush = now
        self._last_keepalive = now
        self.counters: dict[str, int] = {}
        self._dispatch: dict[type[Any], Callable[[Any, float], list[Effect]]] = {
            Move: self._move,
            Claim: self._claim,
            Release: self._release,
            Offer: self._offer,
            Accept: self._accept,
            Spawn: self._spawn,
            Remove: self._remove,
            Reset: self._reset,
            TokenSeen: self._token_seen,
            TokenGone: self._token_gone,
            ModelAdded: self._model_added,
            Tick: self._tick,
        }

    # ------------------------------------------------------------------ restore and reads

    @classmethod
    def restore(
        cls,
        rows: Iterable[Row],
        reserved: int,
        models: Iterable[str],
        now: float,
        config: CoordinatorConfig | None = None,
    ) -> Coordinator:
        """A coordinator resuming a journal: every row back, every ownership kept
        as an unconfirmed lease (confirmed when its token is seen within
        ``restart_grace_s``) with its open offer, versions resuming above
        ``reserved``."""
        self = cls(config, now)
        self._models.update(models)
        top = reserved
        for r in rows:
            e = _Entry(r.hologram_id, r.model_hash, r.pose, r.version)
            top = max(top, r.version)
            if r.owner:
                e.owner, e.owner_kind, e.token, e.offer_to = r.owner, r.owner_kind, r.token, r.offer_to
                self._index_token(e)
                e.confirm_by = now + self.config.restart_grace_s
                self._unconfirmed.append((e.confirm_by, e.hologram_id))
            self._rows[r.hologram_id] = e
        heapq.heapify(self._unconfirmed)
        self._version = self._reserved = top
        return self

    def restart_grace_from(self, now: float) -> None:
        """Start the restart grace of the restored, unconfirmed leases at ``now``
        (an adapter calls it once it watches the tokens, so a slow start does
        not eat the holders' time to be seen)."""
        self._unconfirmed = []
        for e in self._rows.values():
            if e.owner and e.confirm_by != math.inf:
                e.confirm_by = now + self.config.restart_grace_s
                self._unconfirmed.append((e.confirm_by, e.hologram_id))
        heapq.heapify(self._unconfirmed)

    def states(self) -> list[HologramState]:
        return [e.state() for e in self._rows.values()]

    def state(self, hologram_id: str) -> HologramState | None:
        e = self._rows.get(hologram_id)
        return e.state() if e is not None else None

    def owner(self, hologram_id: str) -> str:
        e = self._rows.get(hologram_id)
        return e.owner if e is not None else ""

    def rows(self) -> list[Row]:
        return [e.row() for e in self._rows.values()]

    def offers(self) -> list[tuple[str, str, str, int]]:
        """The open offers: ``(hologram id, holder, offered to, version)``."""
        return [(e.hologram_id, e.owner, e.offer_to, e.version) for e in self._rows.values() if e.offer_to]

    def knows_model(self, model_hash: str) -> bool:
        return model_hash in self._models

    def pending(self, hologram_id: str) -> list[str]:
        """Candidates of the open window of ``hologram_id`` (agent ids)."""
        w = self._windows.get(hologram_id)
        return list(w.candidates) if w is not None else []

    @property
    def version(self) -> int:
        return self._version

    def __len__(self) -> int:
        return len(self._rows)

    def flush(self, now: float) -> list[Effect]:
        """The coalesced poses now, whatever the interval (before a clean stop)."""
        if not self._dirty:
            return []
        rows = self._rows
        out: list[Effect] = [FlushPoses(tuple((h, rows[h].pose, rows[h].version) for h in self._dirty))]
        self._dirty = {}
        self._last_flush = now
        return out

    # ------------------------------------------------------------------ the entry point

    def handle(self, event: Event, now: float) -> list[Effect]:
        """Apply ``event`` at time ``now``; the effects to run, in order."""
        out: list[Effect] = []
        if self._windows or self._unconfirmed:
            self._expire(now, out)
        try:
            fn = self._dispatch[type(event)]
        except KeyError:
            raise CoordinatorError(f"unknown event {type(event).__name__}") from None
        produced = fn(event, now)
        if out:
            out.extend(produced)
            return out
        return produced

    # ------------------------------------------------------------------ helpers

    def _count(self, name: str) -> None:
        self.counters[name] = self.counters.get(name, 0) + 1

    def _next_version(self, out: list[Effect]) -> int:
        v = self._version + 1
        if v > self._reserved:
            self._reserved = v + self.config.version_block - 1
            out.append(JournalVersions(self._reserved))
        self._version = v
        return v

    def _index_token(self, e: _Entry) -> None:
        self._by_token.setdefault(e.token, set()).add(e.hologram_id)

    def _unindex_token(self, e: _Entry) -> None:
        held = self._by_token.get(e.token)
        if held is not None:
            held.discard(e.hologram_id)
            if not held:
                del self._by_token[e.token]

    def _touch(self, e: _Entry, out: list[Effect]) -> None:
        e.version = self._next_version(out)
        e._state = None

    def _expire(self, now: float, out: list[Effect]) -> None:
        while self._windows:
            hid, w = next(iter(self._windows.items()))
            if w.settle_at > now:
                break
            del self._windows[hid]
            self._settle(hid, w, now, out)
        while self._unconfirmed:
            deadline, hid = self._unconfirmed[0]
            if deadline > now:
                break
            heapq.heappop(self._unconfirmed)
            e = self._rows.get(hid)
            if e is not None and e.owner and e.confirm_by == deadline:
                self._count("leases_unconfirmed")
                self._free(e, None, "lease_unconfirmed", out)

    def _settle(self, hid: str, w: _Window, now: float, out: list[Effect]) -> None:
        e = self._rows.get(hid)
        if e is None or e.owner or not w.candidates:
            return
        winner = min(w.candidates.values(), key=claim_rank)
        self._grant(e, winner, now, out)
        self.counters["claims_lost"] = self.counters.get("claims_lost", 0) + len(w.candidates) - 1

    def _grant(self, e: _Entry, c: Claim, now: float, out: list[Effect], from_agent: str = "") -> None:
        e.offer_to = ""
        if e.token and e.token != c.token:
            self._unindex_token(e)
        e.owner, e.owner_kind = c.agent_id, c.agent_kind
        if e.token != c.token:
            e.token = c.token
            self._index_token(e)
        if c.token in self._alive:
            e.confirm_by = math.inf
        else:
            e.confirm_by = now + self.config.token_grace_s
            heapq.heappush(self._unconfirmed, (e.confirm_by, e.hologram_id))
        self._touch(e, out)
        self._dirty.pop(e.hologram_id, None)
        out.append(JournalRow(e.row()))
        reason = "transferred" if from_agent else "granted"
        out.append(OwnershipChanged(e.hologram_id, c.agent_id, True, e.version, c.token, e.pose, reason, from_agent))
        out.append(StatesChanged((e.state(),)))
        self._count("grants")

    def _free(self, e: _Entry, pose: Pose | None, reason: str, out: list[Effect]) -> None:
        agent = e.owner
        e.offer_to = ""
        self._unindex_token(e)
        e.owner, e.owner_kind, e.token, e.confirm_by = "", None, "", math.inf
        if pose is not None:
            e.pose = pose
        self._touch(e, out)
        self._dirty.pop(e.hologram_id, None)
        out.append(JournalRow(e.row()))
        out.append(OwnershipChanged(e.hologram_id, agent, False, e.version, "", e.pose, reason))
        out.append(StatesChanged((e.state(),)))

    # ------------------------------------------------------------------ handlers

    def _move(self, ev: Move, now: float) -> list[Effect]:
        out: list[Effect] = []
        if self.move(ev.hologram_id, ev.agent_id, ev.pose, out):
            out.append(StatesChanged((self._rows[ev.hologram_id].state(),)))
        return out

    def move(self, hologram_id: str, agent_id: str, pose: Pose, out: list[Effect]) -> bool:
        """The fast path of :class:`Move` for adapters under load: apply it
        (``True``) or count the refusal (``False``); the only effects it may add
        to ``out`` are journal ones (a version block). The caller publishes the
        new state itself (``state(hologram_id)``). Windows and leases are
        expired by the next ``handle``."""
        e = self._rows.get(hologram_id)
        if e is None:
            self._count("moves_unknown")
            return False
        if e.owner != agent_id:
            self._count("moves_refused")
            return False
        e.pose = pose
        self._touch(e, out)
        self._dirty[hologram_id] = None
        return True

    def _claim(self, ev: Claim, now: float) -> list[Effect]:
        self._count("claims")
        e = self._rows.get(ev.hologram_id)
        if e is None:
            return self._refuse(ev, "", "unknown_hologram")
        bad = self._token_problem(ev.token)
        if bad:
            return self._refuse(ev, e.owner, bad)
        out: list[Effect] = []
        if e.owner:
            if e.owner != ev.agent_id:
                return self._refuse(ev, e.owner, "held")
            if e.token != ev.token:  # the same agent, a new incarnation: the lease moves
                self._grant(e, ev, now, out)
            else:
                self._count("grants_again")
            out.append(
                Answer(ClaimAnswer(e.hologram_id, ev.agent_id, ClaimResult.GRANTED, e.owner, "", e.version, e.token))
            )
            return out
        if self.config.claim_window_s <= 0:
            self._grant(e, ev, now, out)
            out.append(
                Answer(
                    ClaimAnswer(e.hologram_id, ev.agent_id, ClaimResult.GRANTED, ev.agent_id, "", e.version, ev.token)
                )
            )
            return out
        w = self._windows.get(e.hologram_id)
        if w is None:
            w = self._windows[e.hologram_id] = _Window(now + self.config.claim_window_s)
        w.candidates.setdefault(ev.agent_id, ev)
        self._count("claims_pending")
        return [
            Answer(ClaimAnswer(e.hologram_id, ev.agent_id, ClaimResult.PENDING, "", "window", 0, ev.token, w.settle_at))
        ]

    def _token_problem(self, token: str) -> str:
        """Why a claim or an accept naming ``token`` is refused ("" none)."""
        if token not in self._checked:
            try:
                check_token(token)
            except CoordinatorError:
                return "bad_token"
            if len(self._checked) >= self.config.gone_memory:
                del self._checked[next(iter(self._checked))]
            self._checked[token] = None
        if token in self._gone:
            return "token_gone"
        return ""

    def _offer(self, ev: Offer, now: float) -> list[Effect]:
        e = self._rows.get(ev.hologram_id)
        if e is None:
            return [Answer(Ack(False, "unknown_hologram"))]
        if e.owner != ev.agent_id:
            self._count("offers_refused")
            held = f"owner {e.owner!r}" if e.owner else "free"
            return [Answer(Ack(False, f"not_holder ({held})", e.version))]
        if ev.to_agent == ev.agent_id:
            self._count("offers_refused")
            return [Answer(Ack(False, "to_agent: the holder itself", e.version))]
        if not ev.to_agent:
            if not e.offer_to:
                return [Answer(Ack(True, "no_offer", e.version))]
            e.offer_to = ""
            self._count("offers_withdrawn")
            return [
                JournalRow(e.row()),
                Offered(e.hologram_id, e.owner, "", e.version, "withdrawn"),
                Answer(Ack(True, "", e.version)),
            ]
        e.offer_to = ev.to_agent
        self._count("offers")
        return [
            JournalRow(e.row()),
            Offered(e.hologram_id, e.owner, ev.to_agent, e.version),
            Answer(Ack(True, "", e.version)),
        ]

    def _accept(self, ev: Accept, now: float) -> list[Effect]:
        self._count("accepts")
        claim = Claim(ev.hologram_id, ev.agent_id, ev.agent_kind, ev.token, ev.stamp)
        e = self._rows.get(ev.hologram_id)
        if e is None:
            return self._refuse(claim, "", "unknown_hologram")
        bad = self._token_problem(ev.token)
        if bad:
            return self._refuse(claim, e.owner, bad)
        if e.owner == ev.agent_id and e.token == ev.token:  # an accept sent again
            self._count("accepts_again")
            return [
                Answer(ClaimAnswer(e.hologram_id, ev.agent_id, ClaimResult.GRANTED, e.owner, "", e.version, e.token))
            ]
        if not e.owner or e.offer_to != ev.agent_id:
            self._count("accepts_refused")
            return self._refuse(claim, e.owner, "not_offered")
        out: list[Effect] = []
        self._grant(e, claim, now, out, from_agent=e.owner)
        self._count("transfers")
        out.append(
            Answer(ClaimAnswer(e.hologram_id, ev.agent_id, ClaimResult.GRANTED, ev.agent_id, "", e.version, ev.token))
        )
        return out

    def _refuse(self, ev: Claim, owner: str, reason: str) -> list[Effect]:
        self._count("refusals")
        return [Answer(ClaimAnswer(ev.hologram_id, ev.agent_id, ClaimResult.REFUSED, owner, reason))]

    def _release(self, ev: Release, now: float) -> list[Effect]:
        e = self._rows.get(ev.hologram_id)
        if e is None:
            return [Answer(Ack(False, "unknown_hologram"))]
        if e.owner != ev.agent_id:
            w = self._windows.get(ev.hologram_id)
            if w is not None and w.candidates.pop(ev.agent_id, None) is not None:
                if not w.candidates:
                    del self._windows[ev.hologram_id]
                return [Answer(Ack(True, "withdrawn", e.version))]
            self._count("releases_refused")
            return [
                Answer(Ack(False, f"not_holder (owner {e.owner!r})" if e.owner else "not_holder (free)", e.version))
            ]
        out: list[Effect] = []
        self._free(e, ev.pose, ev.reason or "released", out)
        out.append(Answer(Ack(True, "", e.version)))
        self._count("releases")
        return out

    def _spawn(self, ev: Spawn, now: float) -> list[Effect]:
        allowed = self.config.spawners
        if allowed is not None and ev.agent_id not in allowed:
            self._count("spawns_refused")
            return [Answer(Ack(False, f"agent {ev.agent_id!r} may not spawn"))]
        if ev.hologram_id in self._rows:
            self._count("spawns_refused")
            return [Answer(Ack(False, "exists", self._rows[ev.hologram_id].version))]
        if ev.model_hash not in self._models:
            self._count("spawns_refused")
            return [Answer(Ack(False, f"unknown_model {ev.model_hash!r} (upload it first)"))]
        out: list[Effect] = []
        e = _Entry(ev.hologram_id, ev.model_hash, ev.pose, 0)
        self._touch(e, out)
        self._rows[e.hologram_id] = e
        out.append(JournalRow(e.row()))
        out.append(Spawned(e.hologram_id, e.model_hash))
        out.append(StatesChanged((e.state(),)))
        out.append(Answer(Ack(True, "", e.version)))
        self._count("spawns")
        return out

    def _remove(self, ev: Remove, now: float) -> list[Effect]:
        allowed = self.config.spawners
        if allowed is not None and ev.agent_id not in allowed:
            self._count("removes_refused")
            return [Answer(Ack(False, f"agent {ev.agent_id!r} may not remove"))]
        e = self._rows.get(ev.hologram_id)
        if e is None:
            return [Answer(Ack(False, "unknown_hologram"))]
        if e.owner and e.owner != ev.agent_id:
            self._count("removes_refused")
            return [Answer(Ack(False, f"held by {e.owner!r}", e.version))]
        out: list[Effect] = []
        if e.owner:
            self._free(e, None, "removed", out)
        self._windows.pop(e.hologram_id, None)
        self._dirty.pop(e.hologram_id, None)
        del self._rows[e.hologram_id]
        v = self._next_version(out)
        out.append(JournalRemove(e.hologram_id, v))
        out.append(StatesChanged((HologramState(e.hologram_id, e.model_hash, e.pose, "", "", v, True),)))
        out.append(Answer(Ack(True, "", v)))
        self._count("removes")
        return out

    def _reset(self, ev: Reset, now: float) -> list[Effect]:
        if not ev.holograms:
            self._count("resets_refused")
            return [Answer(Ack(False, "nothing to reset (no holograms named)"))]
        for h in ev.holograms:
            if h.hologram_id not in self._rows and h.model_hash not in self._models:
                self._count("resets_refused")
                return [Answer(Ack(False, f"unknown_model {h.model_hash!r} of {h.hologram_id!r} (upload it first)"))]
        out: list[Effect] = []
        first = 0
        states: dict[str, HologramState] = {}
        for h in ev.holograms:
            e = self._rows.get(h.hologram_id)
            if e is None:
                e = self._rows[h.hologram_id] = _Entry(h.hologram_id, h.model_hash, h.pose, 0)
                self._touch(e, out)
                out.append(JournalRow(e.row()))
                out.append(Spawned(e.hologram_id, e.model_hash))
                self._count("reset_spawns")
            else:
                holder = e.owner
                if holder:
                    self._unindex_token(e)
                    e.owner, e.owner_kind, e.token, e.confirm_by = "", None, "", math.inf
                e.offer_to = ""
                e.pose = h.pose
                self._touch(e, out)
                self._dirty.pop(e.hologram_id, None)
                out.append(JournalRow(e.row()))
                if holder:
                    out.append(OwnershipChanged(e.hologram_id, holder, False, e.version, "", e.pose, ev.reason))
                    self._count("reset_releases")
            first = first or e.version
            states[e.hologram_id] = e.state()
        out.append(StatesChanged(tuple(states.values())))
        out.append(Answer(Ack(True, "", first)))
        self._count("resets")
        return out

    def _token_seen(self, ev: TokenSeen, now: float) -> list[Effect]:
        self._alive.add(ev.token)
        # back after a partition (its host was cut off, the process lived on):
        # its claims are taken again (the leases it had ended with the partition)
        self._gone.pop(ev.token, None)
        for hid in self._by_token.get(ev.token, ()):
            e = self._rows[hid]
            e.confirm_by = math.inf
        return []

    def _token_gone(self, ev: TokenGone, now: float) -> list[Effect]:
        self._alive.discard(ev.token)
        self._gone[ev.token] = None
        if len(self._gone) > self.config.gone_memory:
            del self._gone[next(iter(self._gone))]
        for w in self._windows.values():
            for agent, c in list(w.candidates.items()):
                if c.token == ev.token:
                    del w.candidates[agent]
        out: list[Effect] = []
        for hid in sorted(self._by_token.get(ev.token, ())):
            self._count("leases_ended")
            self._free(self._rows[hid], None, "lease_ended", out)
        return out

    def _model_added(self, ev: ModelAdded, now: float) -> list[Effect]:
        self._models.add(ev.model_hash)
        return []

    def _tick(self, ev: Tick, now: float) -> list[Effect]:
        out: list[Effect] = []
        # a clock stepped back must not hold back the flush or the keep-alive
        self._last_flush = min(self._last_flush, now)
        self._last_keepalive = min(self._last_keepalive, now)
        if self._dirty and now - self._last_flush >= self.config.flush_interval_s:
            out.extend(self.flush(now))
        elif not self._dirty:
            self._last_flush = now
        if now - self._last_keepalive >= self.config.keepalive_s:
            out.append(KeepAlive(tuple(self.states())))
            self._last_keepalive = now
        return out
