"""``coordinator``: the authoritative hologram table on the bus, journaled to SQLite.

Wires :class:`sarw_edge.coordinator.Coordinator` (the rules) to the bus and
:class:`sarw_edge.store.Store` (durability). Keys (``<ws>`` the workspace)::

    coord/claim/<id>/<agent>    queryable  OwnershipClaim   -> OwnershipGrant | OwnershipRefusal
    coord/release/<id>/<agent>  queryable  OwnershipRelease -> Reply
    coord/offer/<id>/<agent>    queryable  OwnershipOffer   -> Reply   (the holder offers it to a named agent)
    coord/accept/<id>/<agent>   queryable  OwnershipAccept  -> OwnershipGrant | OwnershipRefusal
    coord/spawn/<id>/<agent>    queryable  HologramSpawn    -> Reply
    coord/remove/<id>/<agent>   queryable  HologramRemove   -> Reply
    coord/snapshot        queryable  (none)           -> HologramStates(snapshot=True)
    coord/reset           queryable  TableReset       -> Reply   (the preload back at its start poses)
    coord/upload/<hash>   queryable  ModelBlob        -> Reply   (store a model's bytes)
    model/<hash>          queryable  (none)           -> ModelBlob
    hologram/<id>/move/<agent>  subscribed HologramMove (applied from the holder only)
    holograms/move/<agent>      subscribed HologramMoves (many moves of one agent, same rule)
    live/**               watched    liveliness tokens (leases)
    holograms/state       published  HologramStates: every change, batched per burst
                                     (at most one frame per batch_ms);
                                     the whole table (snapshot=True) at keepalive_hz
    hologram/<id>/state   published  the same, one per hologram (per_hologram_state)
    hologram/<id>/model   published  ModelRef (at spawn and at start)
    coord/ownership/<id>  published  OwnershipGrant, OwnershipRelease (lease ends too), OwnershipOffer

**Claims** are request and reply. A claim for a held hologram is refused at
once, naming the owner; a claim for a free one joins its claim window and is
answered when the window settles (a deferred reply, after the grant is
journaled): the winner gets its ``OwnershipGrant``, every other candidate an
``OwnershipRefusal`` naming the winner. The decision is also published on
``coord/ownership/<id>``. A held claim the window does not settle within
``hold_claims_ms`` after its close is answered ``OwnershipRefusal`` with
``reason="pending"`` and no owner; a claim sent again then gets the decision
(:class:`sarw_edge.manipulation.ClaimClient` handles every case).

**Hand-over**: the holder offers on ``coord/offer/<id>/<holder>`` (published on
``coord/ownership/<id>``); the named agent accepts on ``coord/accept/<id>/<taker>`` and
ownership passes at once; until then no third agent can claim it.

**Models**: list files or game model names in ``models`` (stored at start),
or send a ``ModelBlob`` to ``coord/upload/<hash>`` (the hash is checked and
the mesh parsed before it is stored). A spawn must name a stored hash.

**Reset** (a referee between two games): a ``TableReset`` on ``coord/reset``
puts every hologram of the preload (``holograms``, then ``game``'s, as a
fresh journal takes them) back at its start pose, free: each holder's lease
ends (``OwnershipRelease`` on ``coord/ownership/<id>`` with the request's
``reason``), a removed one is spawned again; holograms spawned later are
left as they are. It is journaled before the reply, and the table's change
goes out as one batched ``holograms/state`` frame. The Reply's ``(epoch,
version)`` is reached by every hologram put back, so the asker knows when
its mirror shows the reset. Who may ask is the access rules' matter: only
the coordinator's own device (the role ``coordinator``).

**Who may do what**: any agent spawns and removes unless ``spawners`` lists
the allowed agent ids; only the holder moves, releases or removes a held
hologram. The acting agent is the one in the key (the bus refuses a frame
naming another), so the access rules decide who may act as whom.

**Durability**: every coordinator journals (``db``: a file, or empty for a
temporary journal that lives as long as the device's run, restarts of the
node included). Ownership changes, offers, spawns and removals are committed
before their reply; poses are flushed every ``flush_interval_ms`` (<= 100). A fresh
journal takes the ``holograms`` preload and the holograms of ``game`` (a
game file or a scenario: the holograms at their start poses, so a referee of
the same game finds them all); an existing journal wins over both. On
start the journal is restored; restored ownerships are kept while their
holder's token is seen within ``restart_grace_s`` (the leases still alive
decide the owners), with their open offers, and the table and the offers are
republished.

**Epochs**: each start raises the journal's epoch by one (committed first).
Every version this incarnation hands out is ``(epoch, version)``: the
``epoch`` field of HologramStates, OwnershipGrant and Reply. While it runs the
coordinator holds the liveliness token ``coord/epoch/<epoch>``, so mirrors and
claimants know which incarnation is current and when it is gone
(protocols/SPEC.md, Versions).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field

from sarw_edge.bus.base import Deferred, Replies
from sarw_edge.coordinator import (
    Accept,
    Ack,
    Answer,
    Claim,
    ClaimAnswer,
    ClaimResult,
    Coordinator,
    CoordinatorConfig,
    Effect,
    KeepAlive,
    ModelAdded,
    Offer,
    Offered,
    OwnershipChanged,
    Release,
    Remove,
    Reset,
    ResetHologram,
    Spawn,
    Spawned,
    StatesChanged,
    Tick,
    TokenGone,
    TokenSeen,
)
from sarw_edge.coordinator.events import JOURNAL_EFFECTS
from sarw_edge.data.models import game_model_bytes, read_model_file
from sarw_edge.errors import ConfigError, CoordinatorError, FatalError, ModelError, SarwError, ValidationError
from sarw_edge.geometry.quaternions import quat_from_yaw
from sarw_edge.holograms.cache import ModelCache
from sarw_edge.holograms.game import GAME_MESHES
from sarw_edge.holograms.model import HologramModel, content_hash, load_model
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.params import file_param
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    Frame,
    HologramMove,
    HologramMoves,
    HologramRemove,
    HologramSpawn,
    HologramState,
    HologramStates,
    ModelBlob,
    ModelRef,
    OwnershipAccept,
    OwnershipClaim,
    OwnershipGrant,
    OwnershipOffer,
    OwnershipRefusal,
    OwnershipRelease,
    Pose,
    Reply,
    TableReset,
)
from sarw_edge.store import Store, check_db_path, journal_path
from sarw_edge.workspace.files import load_game
from sarw_edge.workspace.game import Game

_HASH = re.compile(r"^[0-9a-f]{64}$")


@dataclass(frozen=True)
class PreloadHologram:
    """A hologram to spawn at start (kept as restored when the journal has it)."""

    id: str
    #: a game model name (``tomato``, ...), a model file path, or a stored hash
    model: str
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


def _check_db(value: str, p: CoordinatorParams) -> None:
    if os.path.basename(value) == ":memory:":
        journal_path(":memory:", "coordinator")  # refused: a node process keeps no journal in memory
    check_db_path(value, p.create_db_dir)


def game_preload(game: Game) -> list[PreloadHologram]:
    """The holograms of a game at their start poses."""
    out = []
    for h in game.holograms:
        x, y, z, w = (float(q) for q in quat_from_yaw(math.radians(h.yaw_deg)))
        out.append(PreloadHologram(h.id, h.model, h.position, (x, y, z, w)))
    return out


def preload(p: CoordinatorParams) -> list[PreloadHologram]:
    """Every hologram a fresh journal starts with: ``holograms``, then ``game``'s."""
    out = list(p.holograms)
    if p.game:
        out += game_preload(load_game(p.game))
    seen: set[str] = set()
    for h in out:
        if h.id in seen:
            raise ConfigError(f"holograms: {h.id!r} twice (in holograms and in the game {p.game!r})", field="game")
        seen.add(h.id)
    return out


def _check_game(value: str, p: CoordinatorParams) -> None:
    if value:
        preload(p)


@dataclass(frozen=True)
class CoordinatorParams:
    #: SQLite file (in a device file, relative to the device file); "": a
    #: temporary journal for the device's run (see the docstring). Its
    #: directory must exist unless ``create_db_dir``.
    db: str = file_param("", _check_db)
    create_db_dir: bool = False
    #: "normal" survives a killed process; "full" also a power loss
    synchronous: str = "normal"
    keepalive_hz: float = 1.0
    claim_window_ms: float = 20.0
    token_grace_s: float = 3.0
    restart_grace_s: float = 3.0
    flush_interval_ms: float = 50.0
    #: settles claim windows and flushes; its period bounds how late a window closes
    tick_hz: float = 100.0
    #: model files or game model names to store at start
    models: list[str] = field(default_factory=list)
    holograms: list[PreloadHologram] = field(default_factory=list)
    #: a game file or scenario whose holograms a fresh journal also takes (at their start poses)
    game: str = file_param("", _check_game, names=True)
    #: agent ids allowed to spawn and remove (None: every agent)
    spawners: list[str] | None = None
    #: at most one batched state frame per this many ms (changes meanwhile wait
    #: for the next burst's end or tick); 0: one frame at the end of every burst
    batch_ms: float = 2.0
    #: also publish each change on hologram/<id>/state
    per_hologram_state: bool = False
    #: a claim held for its window's decision is answered "pending" this long
    #: after the window should have settled (the client then asks again)
    hold_claims_ms: float = 500.0


@dataclass
class _HeldClaim:
    """A claim waiting for its window's decision (answered through ``reply``)."""

    agent_id: str
    key: str
    reply: Deferred
    give_up_at: float


class JournalFailed(FatalError):
    """The journal cannot be written: the table in memory is ahead of it, so the
    node stops (the node kit lets a FatalError end the process) and its
    supervisor restarts it from the journal."""


def _reply(ans: ClaimAnswer | Ack | None) -> Ack:
    if not isinstance(ans, Ack):
        raise SarwError(f"coordinator: expected an Ack, got {ans!r}")
    return ans


class CoordinatorNode(Node[CoordinatorParams]):
    KIND = "coordinator"
    Params = CoordinatorParams
    USES = Uses(
        publishes=("holograms.state", "hologram.state", "coord.ownership", "hologram.model"),
        subscribes=("hologram.move", "holograms.move"),
        answers=(
            "coord.claim",
            "coord.release",
            "coord.offer",
            "coord.accept",
            "coord.spawn",
            "coord.remove",
            "coord.snapshot",
            "coord.reset",
            "coord.upload",
            "model",
        ),
        watches=("live",),
        tokens=("coord.epoch",),
    )

    def start(self) -> None:
        p = self.params
        if p.keepalive_hz <= 0:
            raise ConfigError(f"keepalive_hz: expected > 0, got {p.keepalive_hz}", field="keepalive_hz")
        if p.tick_hz <= 0:
            raise ConfigError(f"tick_hz: expected > 0, got {p.tick_hz}", field="tick_hz")
        if not 0 < p.flush_interval_ms <= 100:
            raise ConfigError(
                f"flush_interval_ms: expected in (0, 100] (poses at most 100 ms stale), got {p.flush_interval_ms}",
                field="flush_interval_ms",
            )
        try:
            config = CoordinatorConfig(
                claim_window_s=p.claim_window_ms / 1000.0,
                token_grace_s=p.token_grace_s,
                restart_grace_s=p.restart_grace_s,
                flush_interval_s=p.flush_interval_ms / 1000.0,
                keepalive_s=1.0 / p.keepalive_hz,
                spawners=frozenset(p.spawners) if p.spawners is not None else None,
            )
        except CoordinatorError as err:
            raise ConfigError(f"coordinator params: {err}", field=err.field) from err
        self.failed = False
        path, self._remove_journal = journal_path(p.db, self.node_id, self.ctx.simulated)
        self.store = Store(path, p.synchronous, create_dir=p.create_db_dir)
        journal = self.store.load()
        # committed before anything is answered: every version of this
        # incarnation is (epoch, n), above every earlier incarnation's
        self.epoch = self.store.begin_epoch()
        now = self.clock.now()
        self.core = Coordinator.restore(journal.rows, journal.reserved, journal.models, now, config)
        self.models = ModelCache()
        #: holograms changed since the last flush (their state is read at the flush)
        self._pending_states: dict[str, None] = {}
        self._removed: dict[str, HologramState] = {}
        self._flush_posted = False
        self._last_flush = -1e18
        self._batch_s = p.batch_ms / 1000.0
        self._held: dict[str, list[_HeldClaim]] = {}
        #: what a reset puts back (the preload, its models stored): made at the first reset
        self._reset_to: tuple[ResetHologram, ...] | None = None
        self.restored = len(journal.rows)
        for name in p.models:
            self._preload_model(name)
        if journal.epoch == 0:  # a fresh journal takes the preload; an existing one wins
            for h in preload(p):
                self._preload_hologram(h)
        self.log.info("epoch %d: journal %s, %d hologram(s) restored", self.epoch, path, self.restored)

        self.queryable(self.pattern("coord.claim"), self._on_claim)
        self.queryable(self.pattern("coord.release"), self._on_release)
        self.queryable(self.pattern("coord.offer"), self._on_offer)
        self.queryable(self.pattern("coord.accept"), self._on_accept)
        self.queryable(self.pattern("coord.spawn"), self._on_spawn)
        self.queryable(self.pattern("coord.remove"), self._on_remove)
        self.queryable(self.pattern("coord.snapshot"), self._on_snapshot)
        self.queryable(self.key("coord.reset"), self._on_reset)
        self.queryable(self.pattern("coord.upload"), self._on_upload)
        self.queryable(self.pattern("model"), self._on_model)
        self.subscribe(self.pattern("hologram.move"), HologramMove, self._on_move)
        self.subscribe(self.pattern("holograms.move"), HologramMoves, self._on_moves)
        self.watch(self.pattern("live"), self._on_token, history=True)
        self.tick_hz = p.tick_hz
        # the holders' grace starts now that the tokens are watched (history
        # comes through the inbox, after this start)
        self.core.restart_grace_from(self.clock.now())
        # republish the table and the models (late joiners, and after a restart)
        self._publish_table()
        for s in self.core.states():
            self._publish_model_ref(s.hologram_id, s.model_hash)
        for hid, holder, to_agent, _version in self.core.offers():
            self.publish(
                self.key("coord.ownership", hologram_id=hid),
                OwnershipOffer(self.header(stream="ownership"), hid, holder, to_agent),
            )
        # last: claimants and mirrors take the token for "this incarnation is up"
        self.hold_token(self.key("coord.epoch", epoch=str(self.epoch)))

    def stop(self) -> None:
        try:
            if not self.failed:
                self.store.write(self.core.flush(self.clock.now()))
        finally:
            self.store.close(remove=self._remove_journal)

    def tick(self, now: float) -> None:
        self._run(self.core.handle(Tick(), now))
        if self._pending_states and not self._flush_posted:
            self._flush_states()
        if self._held:
            self._give_up_held(now)

    def health_counters(self) -> dict[str, float]:
        c = {k: float(v) for k, v in self.core.counters.items()}
        c["epoch"] = float(self.epoch)
        c["holograms"] = float(len(self.core))
        c["journal_commits"] = float(self.store.commits)
        return c

    # ------------------------------------------------------------------ effects

    def _run(self, effects: list[Effect]) -> ClaimAnswer | Ack | None:
        """Run effects in order: the journal first (committed), then the rest."""
        for e in effects:
            if isinstance(e, JOURNAL_EFFECTS):
                self._journal(effects)
                break
        reply: ClaimAnswer | Ack | None = None
        for e in effects:
            if isinstance(e, StatesChanged):
                self._queue_states(e.states)
            elif isinstance(e, Answer):
                reply = e.reply
            elif isinstance(e, OwnershipChanged):
                self._publish_ownership(e)
                if e.granted:
                    self._answer_held(e)
            elif isinstance(e, Offered):
                self.publish(
                    self.key("coord.ownership", hologram_id=e.hologram_id),
                    OwnershipOffer(self.header(stream="ownership"), e.hologram_id, e.agent_id, e.to_agent, e.reason),
                )
            elif isinstance(e, Spawned):
                self._publish_model_ref(e.hologram_id, e.model_hash)
            elif isinstance(e, KeepAlive):
                self.publish(
                    self.key("holograms.state"),
                    HologramStates(self.header(stream="states"), list(e.states), snapshot=True, epoch=self.epoch),
                )
        return reply

    def _post_flush(self) -> None:
        if not self._flush_posted:
            # runs after every message already queued: one frame per burst
            self._flush_posted = True
            self.bus.inbox.post(self._flush_states)

    def _journal(self, effects: list[Effect]) -> None:
        """Commit, or stop: the table in memory is ahead of the journal, so going
        on could acknowledge what a restart would not restore (fail-stop; the
        supervisor restarts the node from the journal)."""
        try:
            self.store.write(effects)
        except CoordinatorError as err:
            self.failed = True
            self.log.critical("journal write failed, stopping: %s", err)
            raise JournalFailed(str(err)) from err

    def _queue_states(self, states: tuple[HologramState, ...]) -> None:
        self._post_flush()
        for s in states:
            if s.removed:
                self._removed[s.hologram_id] = s
            self._pending_states[s.hologram_id] = None

    def _flush_states(self, force: bool = False) -> None:
        """Publish the latest state of every hologram changed since the last
        flush: at the end of a burst, but at most once per ``batch_ms`` (held
        changes go out with the next burst's end or the next tick)."""
        self._flush_posted = False
        if not self._pending_states:
            return
        now = self.clock.now()
        if not force and now - self._last_flush < self._batch_s - 1e-9:
            # held: out when the batch's time is up, not at the next regular tick
            self.tick_soon(self._last_flush + self._batch_s)
            return
        self._last_flush = now
        pending, self._pending_states = self._pending_states, {}
        removed, self._removed = self._removed, {}
        states = []
        for hid in pending:
            s = self.core.state(hid)
            if s is None:
                s = removed.get(hid)
            if s is not None:
                states.append(s)
        if not states:
            return
        header = self.header(stream="states")
        self.publish(self.key("holograms.state"), HologramStates(header, states, epoch=self.epoch))
        if self.params.per_hologram_state:
            for s in states:
                self.publish(
                    self.key("hologram.state", hologram_id=s.hologram_id),
                    HologramStates(header, [s], epoch=self.epoch),
                )
        self.count("states_published", len(states))

    def _publish_table(self) -> None:
        self.publish(
            self.key("holograms.state"),
            HologramStates(self.header(stream="states"), self.core.states(), snapshot=True, epoch=self.epoch),
        )

    def _publish_ownership(self, e: OwnershipChanged) -> None:
        key = self.key("coord.ownership", hologram_id=e.hologram_id)
        header = self.header(stream="ownership")
        frame: Frame
        if e.granted:
            frame = OwnershipGrant(header, e.hologram_id, e.agent_id, e.version, e.token, self.epoch)
        else:
            frame = OwnershipRelease(header, e.hologram_id, e.agent_id, e.pose, e.reason)
        self.publish(key, frame)

    def _publish_model_ref(self, hologram_id: str, model_hash: str) -> None:
        model = self._model(model_hash)
        if model is None:
            return
        self.publish(
            self.key("hologram.model", hologram_id=hologram_id),
            ModelRef(
                self.header(stream="model_ref"),
                hologram_id,
                model_hash,
                model.name,
                model.format,
                model.size_bytes,
                model.sphere.center,
                model.sphere.radius,
            ),
        )

    # ------------------------------------------------------------------ models

    def _model(self, model_hash: str) -> HologramModel | None:
        m = self.models.get(model_hash)
        if m is not None or model_hash in self.models.failed:
            return m
        stored = self.store.model(model_hash)
        if stored is None:
            return None
        try:
            return self.models.load(stored.data, stored.format, model_hash, stored.name)
        except ModelError as err:
            self.log.warning("stored model %s does not load: %s", model_hash[:12], err)
            return None

    def _add_model(self, model: HologramModel) -> str:
        self.models.put(model)
        self.store.put_model(model.model_hash, model.format, model.data, model.name)
        self._run(self.core.handle(ModelAdded(model.model_hash), self.clock.now()))
        return model.model_hash

    def _preload_model(self, name: str) -> str:
        """Store a game model by name, a model file, or check a stored hash."""
        if _HASH.match(name) and self.core.knows_model(name):
            return name
        if name in GAME_MESHES:
            data = game_model_bytes(name)
            m = self.models.load(data, "glb", name=name)
        else:
            try:
                m = read_model_file(name)
            except ModelError as err:
                raise ConfigError(
                    f"models: {name!r} is not a game model ({', '.join(GAME_MESHES)}), "
                    f"a stored hash or a readable model file: {err}",
                    field="models",
                ) from err
        return self._add_model(m)

    def _preload_hologram(self, h: PreloadHologram) -> None:
        if self.core.state(h.id) is not None:
            return  # restored from the journal: keep its pose and owner
        model_hash = self._preload_model(h.model)
        ack = _reply(
            self._run(
                self.core.handle(
                    Spawn(h.id, self.node_id, model_hash, Pose(h.position, h.orientation)), self.clock.now()
                )
            )
        )
        if not ack.ok:
            raise ConfigError(f"holograms: {h.id!r} cannot be spawned: {ack.reason}", field="holograms")

    # ------------------------------------------------------------------ handlers

    @staticmethod
    def _expect(frame: Frame | None, cls: type[Frame], key: str) -> None:
        if not isinstance(frame, cls):
            got = type(frame).__name__ if frame is not None else "no payload"
            raise ValidationError("payload", f"a {cls.SCHEMA} frame on {key}", got, cause=f"payload:{cls.SCHEMA}")

    def _on_claim(self, key: str, frame: Frame | None) -> Replies | Deferred:
        self._expect(frame, OwnershipClaim, key)
        assert isinstance(frame, OwnershipClaim)
        ev = Claim(frame.hologram_id, frame.agent_id, frame.agent_kind, frame.token, frame.header.stamp, frame.priority)
        return self._claim_reply(
            self.core.handle(ev, self.clock.now()), "coord.claim", frame.hologram_id, frame.agent_id
        )

    def _on_accept(self, key: str, frame: Frame | None) -> Replies | Deferred:
        self._expect(frame, OwnershipAccept, key)
        assert isinstance(frame, OwnershipAccept)
        ev = Accept(frame.hologram_id, frame.agent_id, frame.agent_kind, frame.token, frame.header.stamp)
        return self._claim_reply(
            self.core.handle(ev, self.clock.now()), "coord.accept", frame.hologram_id, frame.agent_id
        )

    def _on_offer(self, key: str, frame: Frame | None) -> list[tuple[str, Frame]]:
        self._expect(frame, OwnershipOffer, key)
        assert isinstance(frame, OwnershipOffer)
        ev = Offer(frame.hologram_id, frame.agent_id, frame.to_agent)
        return self._ack(key, _reply(self._run(self.core.handle(ev, self.clock.now()))))

    def _claim_reply(self, effects: list[Effect], stream: str, hologram_id: str, agent_id: str) -> Replies | Deferred:
        """Run a claim's (or an accept's) effects; its reply (deferred while its window is open)."""
        ans = self._run(effects)
        if not isinstance(ans, ClaimAnswer):
            raise SarwError(f"coordinator: expected a claim answer, got {ans!r}")
        rkey = self.key(stream, hologram_id=hologram_id, agent_id=agent_id)
        header = self.header(stream="claims")
        out: Frame
        if ans.result is ClaimResult.GRANTED:
            out = OwnershipGrant(header, ans.hologram_id, ans.agent_id, ans.version, ans.token, self.epoch)
        elif ans.result is ClaimResult.PENDING:
            held = _HeldClaim(ans.agent_id, rkey, Deferred(), ans.settle_at + self.params.hold_claims_ms / 1000.0)
            self._held.setdefault(ans.hologram_id, []).append(held)
            self.count("claims_held")
            return held.reply
        else:
            out = OwnershipRefusal(header, ans.hologram_id, ans.agent_id, ans.owner, ans.reason)
        return [(rkey, out)]

    def _answer_held(self, e: OwnershipChanged) -> None:
        """The window of ``e.hologram_id`` settled: answer its held claims (the
        grant is journaled already: ``_run`` commits before it runs effects)."""
        for held in self._held.pop(e.hologram_id, []):
            header = self.header(stream="claims")
            out: Frame
            if held.agent_id == e.agent_id:
                out = OwnershipGrant(header, e.hologram_id, e.agent_id, e.version, e.token, self.epoch)
            else:
                out = OwnershipRefusal(header, e.hologram_id, held.agent_id, e.agent_id, "held")
            held.reply.finish([(held.key, out)])

    def _give_up_held(self, now: float) -> None:
        for hid in list(self._held):
            waiting = []
            for held in self._held[hid]:
                if now >= held.give_up_at:
                    self.count("claims_held_expired")
                    refusal = OwnershipRefusal(self.header(stream="claims"), hid, held.agent_id, "", "pending")
                    held.reply.finish([(held.key, refusal)])
                else:
                    waiting.append(held)
            if waiting:
                self._held[hid] = waiting
            else:
                del self._held[hid]

    def _ack(self, key: str, ack: Ack) -> list[tuple[str, Frame]]:
        return [(key, Reply(self.header(stream="replies"), ack.ok, ack.reason, ack.version, self.epoch))]

    def _on_release(self, key: str, frame: Frame | None) -> list[tuple[str, Frame]]:
        self._expect(frame, OwnershipRelease, key)
        assert isinstance(frame, OwnershipRelease)
        ev = Release(frame.hologram_id, frame.agent_id, frame.pose, frame.reason)
        return self._ack(key, _reply(self._run(self.core.handle(ev, self.clock.now()))))

    def _on_spawn(self, key: str, frame: Frame | None) -> list[tuple[str, Frame]]:
        self._expect(frame, HologramSpawn, key)
        assert isinstance(frame, HologramSpawn)
        ev = Spawn(frame.hologram_id, frame.agent_id, frame.model_hash, frame.pose)
        return self._ack(key, _reply(self._run(self.core.handle(ev, self.clock.now()))))

    def _on_remove(self, key: str, frame: Frame | None) -> list[tuple[str, Frame]]:
        self._expect(frame, HologramRemove, key)
        assert isinstance(frame, HologramRemove)
        ev = Remove(frame.hologram_id, frame.agent_id)
        return self._ack(key, _reply(self._run(self.core.handle(ev, self.clock.now()))))

    def _on_snapshot(self, key: str, frame: Frame | None) -> list[tuple[str, Frame]]:
        snap = HologramStates(self.header(stream="snapshot"), self.core.states(), snapshot=True, epoch=self.epoch)
        return [(self.key("coord.snapshot"), snap)]

    def reset_holograms(self) -> tuple[ResetHologram, ...]:
        """The preload as a reset puts it back (its models stored once)."""
        if self._reset_to is None:
            self._reset_to = tuple(
                ResetHologram(h.id, self._preload_model(h.model), Pose(h.position, h.orientation))
                for h in preload(self.params)
            )
        return self._reset_to

    def _on_reset(self, key: str, frame: Frame | None) -> list[tuple[str, Frame]]:
        self._expect(frame, TableReset, key)
        assert isinstance(frame, TableReset)
        targets = self.reset_holograms()
        if not targets:
            self.count("resets_refused")
            return self._ack(key, Ack(False, "no preload: the coordinator's holograms and game name none"))
        held = sum(1 for h in targets if self.core.owner(h.hologram_id))
        ack = _reply(self._run(self.core.handle(Reset(targets, frame.agent_id, frame.reason), self.clock.now())))
        if ack.ok:
            self.log.info(
                "table reset by %s: %d hologram(s) back at their start, %d lease(s) ended",
                frame.agent_id,
                len(targets),
                held,
            )
        return self._ack(key, ack)

    def _on_upload(self, key: str, frame: Frame | None) -> list[tuple[str, Frame]]:
        self._expect(frame, ModelBlob, key)
        assert isinstance(frame, ModelBlob)
        h = content_hash(frame.data)
        if h != frame.model_hash:
            self.count("uploads_refused")
            return self._ack(key, Ack(False, f"model_hash: the bytes hash to {h}"))
        try:
            model = load_model(frame.data, frame.format, name=frame.model_hash[:12])
        except ModelError as err:
            self.count("uploads_refused")
            return self._ack(key, Ack(False, str(err)))
        self._add_model(model)
        self.count("uploads")
        return self._ack(key, Ack(True))

    def _on_model(self, key: str, frame: Frame | None) -> list[tuple[str, Frame]]:
        parsed = keys.parse(key)
        model_hash = parsed.ids.get("model_hash", "")
        stored = self.store.model(model_hash) if _HASH.match(model_hash) else None
        if stored is None:
            self.count("model_queries_unknown")
            return []
        self.count("model_queries")
        blob = ModelBlob(self.header(stream="models"), model_hash, stored.format, stored.data)
        return [(self.key("model", model_hash=model_hash), blob)]

    def _on_move(self, key: str, frame: HologramMove) -> None:
        # the hot path (every carried hologram at its carrier's rate): no effect
        # objects, the state is built once per burst when the batch is flushed
        out: list[Effect] = []
        if self.core.move(frame.hologram_id, frame.agent_id, frame.pose, out):
            if out:
                self._journal(out)
            self._pending_states[frame.hologram_id] = None
            if not self._flush_posted:
                self._flush_posted = True
                self.bus.inbox.post(self._flush_states)

    def _on_moves(self, key: str, frame: HologramMoves) -> None:
        out: list[Effect] = []
        move = self.core.move
        pending = self._pending_states
        for m in frame.moves:
            if move(m.hologram_id, m.agent_id, m.pose, out):
                pending[m.hologram_id] = None
        if out:
            self._journal(out)
        if pending and not self._flush_posted:
            self._flush_posted = True
            self.bus.inbox.post(self._flush_states)

    def _on_token(self, token: str, alive: bool) -> None:
        ev = TokenSeen(token) if alive else TokenGone(token)
        self._run(self.core.handle(ev, self.clock.now()))


NODE = CoordinatorNode
