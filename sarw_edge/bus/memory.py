"""An in-process bus: the medium of the lockstep driver and of node unit tests.

Frames are encoded and decoded on the way, as over Zenoh, so a node under the
lockstep driver meets the same validation as in a process. Delivery is
deterministic: FIFO per endpoint, endpoints in the order they joined.

A network can be cut in two (:meth:`MemoryNetwork.partition`, as a host
whose link is lost) and made whole again (:meth:`MemoryNetwork.heal`).
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from sarw_edge.bus.base import (
    Bus,
    Deferred,
    Handler,
    LivelinessHandler,
    QueryHandler,
    RawHandler,
    Replies,
    ReplyHandler,
)
from sarw_edge.errors import BusError, ProtocolError
from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import encode, encoding_for
from sarw_edge.protocol.frames import Frame
from sarw_edge.protocol.sample import decode_sample


@dataclass
class _Decl:
    owner: MemoryBus
    keyexpr: str
    kind: str  # "sub" | "raw" | "queryable" | "token" | "watch"
    fn: Callable[..., object] | None = None
    expected: type[Frame] | None = None
    id: int = 0
    alive: bool = True
    #: with ``latest``: key -> newest bytes not yet delivered
    newest: dict[str, bytes] | None = None

    def undeclare(self) -> None:
        if self.alive:
            self.alive = False
            self.owner.network._remove(self)


@dataclass
class MemoryNetwork:
    """The shared medium. ``published`` counts frames sent (for tests), with
    their ``published_bytes`` and their ``deliveries`` (one per subscriber
    reached).

    With a ``now`` (the lockstep driver gives its simulated clock's), query
    timeouts run on that time: the driver fires :meth:`fire_due` timers as it
    advances. Without one, a query waits for every answer, however late.
    """

    decls: list[_Decl] = field(default_factory=list)
    endpoints: list[MemoryBus] = field(default_factory=list)
    published: int = 0
    published_bytes: int = 0
    deliveries: int = 0
    now: Callable[[], float] | None = None
    _ids: itertools.count[int] = field(default_factory=itertools.count)
    _timers: list[tuple[float, int, Callable[[], None]]] = field(default_factory=list)
    _cancelled: set[int] = field(default_factory=set)
    #: key -> the subscriptions matching it, until a declaration comes or goes
    #: (matching every declaration on every publish made a big lockstep run
    #: spend most of its time in key matching)
    _routes: dict[str, list[_Decl]] = field(default_factory=dict)
    #: the endpoints cut off from the rest (ids of their buses); empty: one network
    _island: set[int] = field(default_factory=set)

    def reaches(self, a: MemoryBus, b: MemoryBus) -> bool:
        """Whether what ``a`` sends can arrive at ``b`` now (both on the same side of a partition)."""
        return not self._island or ((id(a) in self._island) == (id(b) in self._island))

    def partition(self, names: Iterable[str]) -> None:
        """Cut the endpoints named (node ids under the lockstep driver) off from
        the rest, both ways, until :meth:`heal`: nothing published, asked or
        answered crosses, and each side sees the other's liveliness tokens go,
        as a zenoh session does when its link is lost. What already sits in an
        inbox still arrives (it was on the wire)."""
        wanted = set(names)
        if self._island:
            raise BusError("the network is partitioned already: heal it first")
        island = {id(e) for e in self.endpoints if e.name in wanted}
        missing = wanted - {e.name for e in self.endpoints}
        if missing or not island:
            raise BusError(f"partition: no endpoint named {sorted(missing) or sorted(wanted)}")
        self._island = island
        self._tell_across(alive=False)

    def heal(self) -> None:
        """Make the network whole again: each side sees the other's tokens come back."""
        if self._island:
            self._tell_across(alive=True)
            self._island = set()

    def _tell_across(self, alive: bool) -> None:
        """Tell every liveliness watcher of the tokens on the other side of the cut."""
        tokens = self._of("token")
        for w in self._of("watch"):
            for t in tokens:
                if not self.reaches(w.owner, t.owner) and keys.intersects(w.keyexpr, t.keyexpr):
                    w.owner.inbox.post(w.fn, t.keyexpr, alive)  # type: ignore[arg-type]

    def schedule(self, at: float, fn: Callable[[], None]) -> int:
        """Run ``fn`` when the driver reaches ``at``; returns an id for :meth:`cancel`."""
        tid = next(self._ids)
        heapq.heappush(self._timers, (at, tid, fn))
        return tid

    def cancel(self, tid: int) -> None:
        self._cancelled.add(tid)

    def _drop_cancelled(self) -> None:
        while self._timers and self._timers[0][1] in self._cancelled:
            self._cancelled.discard(heapq.heappop(self._timers)[1])

    def next_timer(self) -> float:
        self._drop_cancelled()
        return self._timers[0][0] if self._timers else float("inf")

    def fire_due(self, now: float) -> int:
        """Run the timers due at ``now``; returns how many ran."""
        n = 0
        self._drop_cancelled()
        while self._timers and self._timers[0][0] <= now:
            _, tid, fn = heapq.heappop(self._timers)
            if tid in self._cancelled:
                self._cancelled.discard(tid)
                continue
            fn()
            n += 1
        return n

    def endpoint(self, workspace: str, name: str) -> MemoryBus:
        bus = MemoryBus(self, workspace, name)
        self.endpoints.append(bus)
        return bus

    def _add(self, d: _Decl) -> _Decl:
        d.id = next(self._ids)
        self.decls.append(d)
        self._routes.clear()
        if d.kind == "token":
            for w in self._of("watch"):
                if self.reaches(d.owner, w.owner) and keys.intersects(w.keyexpr, d.keyexpr):
                    w.owner.inbox.post(w.fn, d.keyexpr, True)  # type: ignore[arg-type]
        return d

    def _remove(self, d: _Decl) -> None:
        if d in self.decls:
            self.decls.remove(d)
        self._routes.clear()
        if d.kind == "token":
            for w in self._of("watch"):  # those across a cut saw it go already
                if self.reaches(d.owner, w.owner) and keys.intersects(w.keyexpr, d.keyexpr):
                    w.owner.inbox.post(w.fn, d.keyexpr, False)  # type: ignore[arg-type]

    def _of(self, *kinds: str) -> list[_Decl]:
        return [d for d in self.decls if d.kind in kinds and d.alive]

    def subscribers(self, key: str) -> list[_Decl]:
        """The live subscriptions (decoded or raw) that ``key`` reaches."""
        subs = self._routes.get(key)
        if subs is None:
            if len(self._routes) >= 100_000:
                self._routes.clear()
            subs = self._routes[key] = [d for d in self._of("sub", "raw") if keys.intersects(d.keyexpr, key)]
        return subs

    def pending(self) -> bool:
        return any(not e.inbox.empty() for e in self.endpoints)

    def drop(self, bus: MemoryBus) -> None:
        """The endpoint's process died: its declarations vanish (tokens too)."""
        for d in [d for d in self.decls if d.owner is bus]:
            d.undeclare()
        if bus in self.endpoints:
            self.endpoints.remove(bus)


class MemoryBus(Bus):
    """One node's endpoint on a :class:`MemoryNetwork`."""

    def __init__(self, network: MemoryNetwork, workspace: str, name: str) -> None:
        super().__init__(workspace)
        self.network = network
        self.name = name
        self.closed = False

    def _check(self, keyexpr: str) -> None:
        """Closed buses and key expressions zenoh refuses (not canonical) fail
        here as they would on a zenoh session."""
        if self.closed:
            raise BusError(f"bus of {self.name!r} is closed")
        keys.check_keyexpr(keyexpr)

    def publish(self, key: str, frame: Frame) -> None:
        self.publish_bytes(key, encode(frame), encoding_for(frame))

    def publish_bytes(self, key: str, data: bytes, encoding: str | None = None) -> None:
        self._check(key)
        net = self.network
        net.published += 1
        net.published_bytes += len(data)
        subs = net.subscribers(key)
        if net._island:
            subs = [d for d in subs if net.reaches(self, d.owner)]
        net.deliveries += len(subs)
        for d in subs:
            if d.kind == "raw":
                d.owner.inbox.post(d.owner._deliver_raw, d, key, data, encoding)
            elif d.newest is None:
                d.owner.inbox.post(d.owner._deliver, d, key, data)
            else:
                if key not in d.newest:
                    d.owner.inbox.post(d.owner._deliver_newest, d, key)
                d.newest[key] = data

    def _deliver_newest(self, d: _Decl, key: str) -> None:
        assert d.newest is not None
        data = d.newest.pop(key, None)
        if data is not None:
            self._deliver(d, key, data)

    def _deliver_raw(self, d: _Decl, key: str, data: bytes, encoding: str | None) -> None:
        if d.alive:
            assert d.fn is not None
            d.fn(key, data, encoding)

    def _deliver(self, d: _Decl, key: str, data: bytes) -> None:
        if not d.alive:
            return
        try:
            frame = decode_sample(key, data, d.expected)
        except ProtocolError as err:
            self.reject(key, err)
            return
        assert d.fn is not None
        d.fn(key, frame)

    def subscribe(
        self, keyexpr: str, handler: Handler, expected: type[Frame] | None = None, latest: bool = False
    ) -> _Decl:
        self._check(keyexpr)
        return self.network._add(_Decl(self, keyexpr, "sub", handler, expected, newest={} if latest else None))

    def subscribe_raw(self, keyexpr: str, handler: RawHandler, queue: int = 0) -> _Decl:
        # ``queue``: delivery here never holds up a sender already
        self._check(keyexpr)
        return self.network._add(_Decl(self, keyexpr, "raw", handler))

    def declare_queryable(self, keyexpr: str, handler: QueryHandler) -> _Decl:
        self._check(keyexpr)
        return self.network._add(_Decl(self, keyexpr, "queryable", handler))

    def _targets(self, keyexpr: str) -> list[_Decl]:
        net = self.network
        return [d for d in net._of("queryable") if net.reaches(self, d.owner) and keys.intersects(d.keyexpr, keyexpr)]

    def _ask(self, d: _Decl, keyexpr: str, data: bytes | None, done: Callable[[Replies], None]) -> None:
        """Run one queryable's handler (on its owner's thread of control) and
        hand its replies, decoded as a querier would get them, to ``done``."""
        if not d.alive:
            done([])
            return
        try:
            frame = decode_sample(keyexpr, data) if data is not None else None
        except ProtocolError as err:
            d.owner.reject(keyexpr, err)
            done([])
            return
        assert d.fn is not None
        got = d.fn(keyexpr, frame)

        def deliver(replies: Replies) -> None:
            out: Replies = []
            for rk, rf in replies:
                try:
                    out.append((rk, decode_sample(rk, encode(rf))))
                except ProtocolError as err:
                    self.reject(rk, err)
            done(out)

        if isinstance(got, Deferred):
            got.bind(deliver)
        else:
            deliver(got)  # type: ignore[arg-type]

    def request(self, keyexpr: str, payload: Frame | None, on_reply: ReplyHandler, timeout: float = 2.0) -> None:
        """Each queryable's handler runs when its owner's inbox is drained (as
        on a network); ``on_reply`` runs on this endpoint once all answered,
        deferred answers included, or at ``timeout`` with the answers so far
        when the network has a clock (under the lockstep driver)."""
        self._check(keyexpr)
        data = encode(payload) if payload is not None else None
        targets = self._targets(keyexpr)
        if not targets:
            self.inbox.post(on_reply, [])
            return
        results: list[Replies | None] = [None] * len(targets)
        replied = [False]
        timer: list[int] = []

        def reply() -> None:
            if not replied[0]:
                replied[0] = True
                self.inbox.post(on_reply, [x for r in results if r is not None for x in r])

        def complete(i: int, replies: Replies) -> None:
            if results[i] is not None or replied[0]:
                return
            if not self.network.reaches(targets[i].owner, self):
                return  # cut off since it was asked: its answer is lost (the timeout answers)
            results[i] = replies
            if all(r is not None for r in results):
                if timer:
                    self.network.cancel(timer[0])
                reply()

        if self.network.now is not None:
            timer.append(self.network.schedule(self.network.now() + timeout, reply))
        for i, d in enumerate(targets):
            d.owner.inbox.post(self._ask, d, keyexpr, data, lambda rs, i=i: complete(i, rs))

    def query(self, keyexpr: str, payload: Frame | None = None, timeout: float = 2.0) -> list[tuple[str, Frame]]:
        """Answered at once, in the caller's thread of control; a handler that
        defers and has not finished contributes nothing."""
        self._check(keyexpr)
        data = encode(payload) if payload is not None else None
        out: Replies = []
        for d in self._targets(keyexpr):
            self._ask(d, keyexpr, data, out.extend)
        return out

    def declare_token(self, key: str) -> _Decl:
        self._check(key)
        return self.network._add(_Decl(self, key, "token"))

    def watch_liveliness(self, keyexpr: str, handler: LivelinessHandler, history: bool = True) -> _Decl:
        self._check(keyexpr)
        d = self.network._add(_Decl(self, keyexpr, "watch", handler))
        if history:
            for t in self.network._of("token"):
                if self.network.reaches(t.owner, self) and keys.intersects(keyexpr, t.keyexpr):
                    self.inbox.post(handler, t.keyexpr, True)
        return d

    def close(self) -> None:
        if not self.closed:
            self.network.drop(self)
            self.closed = True
