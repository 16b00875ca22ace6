"""An in-process bus: the medium of the lockstep driver and of node unit tests.

Frames are encoded and decoded on the way, as over Zenoh, so a node under the
lockstep driver meets the same validation as in a process. Delivery is
deterministic: FIFO per endpoint, endpoints in the order they joined.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

from sarw_edge.bus.base import Bus, Handler, LivelinessHandler, QueryHandler, ReplyHandler
from sarw_edge.errors import BusError, ProtocolError
from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import encode
from sarw_edge.protocol.frames import Frame
from sarw_edge.protocol.wire import decode_sample


@dataclass
class _Decl:
    owner: MemoryBus
    keyexpr: str
    kind: str  # "sub" | "queryable" | "token" | "watch"
    fn: Callable[..., object] | None = None
    expected: type[Frame] | None = None
    id: int = 0
    alive: bool = True

    def undeclare(self) -> None:
        if self.alive:
            self.alive = False
            self.owner.network._remove(self)


@dataclass
class MemoryNetwork:
    """The shared medium. ``published`` counts frames sent, for tests."""

    decls: list[_Decl] = field(default_factory=list)
    endpoints: list[MemoryBus] = field(default_factory=list)
    published: int = 0
    _ids: itertools.count[int] = field(default_factory=itertools.count)

    def endpoint(self, workspace: str, name: str) -> MemoryBus:
        bus = MemoryBus(self, workspace, name)
        self.endpoints.append(bus)
        return bus

    def _add(self, d: _Decl) -> _Decl:
        d.id = next(self._ids)
        self.decls.append(d)
        if d.kind == "token":
            for w in self._of("watch"):
                if keys.matches(w.keyexpr, d.keyexpr):
                    w.owner.inbox.post(w.fn, d.keyexpr, True)  # type: ignore[arg-type]
        return d

    def _remove(self, d: _Decl) -> None:
        if d in self.decls:
            self.decls.remove(d)
        if d.kind == "token":
            for w in self._of("watch"):
                if keys.matches(w.keyexpr, d.keyexpr):
                    w.owner.inbox.post(w.fn, d.keyexpr, False)  # type: ignore[arg-type]

    def _of(self, kind: str) -> list[_Decl]:
        return [d for d in self.decls if d.kind == kind and d.alive]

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

    def _check(self) -> None:
        if self.closed:
            raise BusError(f"bus of {self.name!r} is closed")

    def publish(self, key: str, frame: Frame) -> None:
        self._check()
        data = encode(frame)
        self.publish_bytes(key, data)

    def publish_bytes(self, key: str, data: bytes) -> None:
        """Send raw bytes (tests use it to send malformed frames)."""
        self.network.published += 1
        for d in self.network._of("sub"):
            if keys.matches(d.keyexpr, key):
                d.owner.inbox.post(d.owner._deliver, d, key, data)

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

    def subscribe(self, keyexpr: str, handler: Handler, expected: type[Frame] | None = None) -> _Decl:
        self._check()
        return self.network._add(_Decl(self, keyexpr, "sub", handler, expected))

    def declare_queryable(self, keyexpr: str, handler: QueryHandler) -> _Decl:
        self._check()
        return self.network._add(_Decl(self, keyexpr, "queryable", handler))

    def _answer(self, keyexpr: str, payload: Frame | None) -> list[tuple[str, Frame]]:
        replies: list[tuple[str, Frame]] = []
        data = encode(payload) if payload is not None else None
        for d in self.network._of("queryable"):
            if not (keys.matches(d.keyexpr, keyexpr) or keys.matches(keyexpr, d.keyexpr)):
                continue
            try:
                frame = decode_sample(keyexpr, data) if data is not None else None
            except ProtocolError as err:
                d.owner.reject(keyexpr, err)
                continue
            assert d.fn is not None
            for rk, rf in d.fn(keyexpr, frame):  # type: ignore[attr-defined]
                try:
                    replies.append((rk, decode_sample(rk, encode(rf))))
                except ProtocolError as err:
                    self.reject(rk, err)
        return replies

    def request(self, keyexpr: str, payload: Frame | None, on_reply: ReplyHandler, timeout: float = 2.0) -> None:
        self._check()

        def run() -> None:
            on_reply(self._answer(keyexpr, payload))

        # the answer is computed when the requester's inbox is drained: same
        # instant under lockstep, as a zero-latency network would give
        self.inbox.post(run)

    def query(self, keyexpr: str, payload: Frame | None = None, timeout: float = 2.0) -> list[tuple[str, Frame]]:
        self._check()
        return self._answer(keyexpr, payload)

    def declare_token(self, key: str) -> _Decl:
        self._check()
        return self.network._add(_Decl(self, key, "token"))

    def watch_liveliness(self, keyexpr: str, handler: LivelinessHandler, history: bool = True) -> _Decl:
        self._check()
        d = self.network._add(_Decl(self, keyexpr, "watch", handler))
        if history:
            for t in self.network._of("token"):
                if keys.matches(keyexpr, t.keyexpr):
                    self.inbox.post(handler, t.keyexpr, True)
        return d

    def close(self) -> None:
        if not self.closed:
            self.network.drop(self)
            self.closed = True
