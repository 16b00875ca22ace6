"""The bus interface every node talks to, and the inbox that keeps handlers on
the node's own thread.

Two implementations: :mod:`sarw_edge.bus.zenoh_bus` (the one module that
imports zenoh) and :mod:`sarw_edge.bus.memory` (in-process, for the lockstep
driver and unit tests). Every handler a node registers runs on the node's
thread: the transport posts a thunk into the bus's :class:`Inbox` and the
driver drains it, so callbacks on transport threads stay short.
"""

from __future__ import annotations

import queue
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, Protocol, TypeVar

from sarw_edge.errors import ProtocolError
from sarw_edge.protocol.frames import Frame

F = TypeVar("F", bound=Frame)

Handler = Callable[[str, Any], None]  # (key, frame)
#: (key, payload bytes, encoding string or None)
RawHandler = Callable[[str, bytes, str | None], None]
Replies = list[tuple[str, Frame]]


class Deferred:
    """The answer to a query, given later.

    A query handler that cannot answer at once (the coordinator settling the
    claims of a window) returns a ``Deferred`` and calls :meth:`finish` with
    the replies when it knows them, on the node thread, before the querier's
    timeout. The bus that received the query binds it to the query; replies
    given before the bus binds are kept until then. ``finish`` is idempotent:
    the first call wins.
    """

    __slots__ = ("_replies", "_sink")

    def __init__(self) -> None:
        self._replies: Replies | None = None
        self._sink: Callable[[Replies], None] | None = None

    @property
    def done(self) -> bool:
        return self._replies is not None

    def finish(self, replies: Replies) -> None:
        if self._replies is not None:
            return
        self._replies = list(replies)
        if self._sink is not None:
            self._sink(self._replies)

    def bind(self, sink: Callable[[Replies], None]) -> None:
        """For buses: ``sink(replies)`` runs once, when the handler finishes."""
        self._sink = sink
        if self._replies is not None:
            sink(self._replies)


QueryHandler = Callable[[str, Frame | None], Replies | Deferred]
ReplyHandler = Callable[[list[tuple[str, Frame]]], None]
LivelinessHandler = Callable[[str, bool], None]  # (token key, alive)
RejectHandler = Callable[[str, ProtocolError], None]  # (key, error)


class Handle(Protocol):
    def undeclare(self) -> None: ...


class Inbox:
    """A thread-safe queue of thunks, drained by the node's driver."""

    def __init__(self) -> None:
        self._q: queue.SimpleQueue[tuple[Callable[..., None], tuple[Any, ...]]] = queue.SimpleQueue()

    def post(self, fn: Callable[..., None], *args: Any) -> None:
        self._q.put((fn, args))

    def empty(self) -> bool:
        return self._q.empty()

    def drain(self, timeout: float = 0.0, limit: int = 100_000) -> int:
        """Run pending thunks; wait up to ``timeout`` seconds for the first one.
        Returns how many ran."""
        n = 0
        try:
            fn, args = self._q.get(timeout=timeout) if timeout > 0 else self._q.get_nowait()
        except queue.Empty:
            return 0
        while True:
            fn(*args)
            n += 1
            if n >= limit:
                return n
            try:
                fn, args = self._q.get_nowait()
            except queue.Empty:
                return n


class Bus(ABC):
    """What a node may do on the network. Keys come from :mod:`sarw_edge.protocol.keys`.

    Decoding and validation happen in the bus: a handler only ever sees a valid
    frame; a bad sample goes to ``on_reject`` (by default the bus's own
    ``reject`` hook, which the node wires to its health counters).
    """

    def __init__(self, workspace: str) -> None:
        self.workspace = workspace
        self.inbox = Inbox()
        self.reject: RejectHandler = lambda key, err: None

    @abstractmethod
    def publish(self, key: str, frame: Frame) -> None:
        """Send ``frame`` on the concrete ``key``."""

    @abstractmethod
    def publish_bytes(self, key: str, data: bytes, encoding: str | None = None) -> None:
        """Send ``data`` on ``key`` as it is: a frame encoded once for several
        uses (the gateway knows its own echoes by their bytes), or, in tests,
        bytes that are not a frame."""

    @abstractmethod
    def subscribe_raw(self, keyexpr: str, handler: RawHandler) -> Handle:
        """Call ``handler(key, payload, encoding)`` on the node thread for every
        sample on ``keyexpr``, undecoded (the receiver decodes what it keeps)."""

    @abstractmethod
    def subscribe(
        self, keyexpr: str, handler: Handler, expected: type[Frame] | None = None, latest: bool = False
    ) -> Handle:
        """Call ``handler(key, frame)`` on the node thread for each valid frame
        on ``keyexpr`` (of type ``expected`` when given). With ``latest``, frames
        of one key that arrive while the node is busy replace each other: the
        handler gets the newest (poses to a node slower than their rate), and a
        slow node never queues more than one frame per key."""

    @abstractmethod
    def declare_queryable(self, keyexpr: str, handler: QueryHandler) -> Handle:
        """Answer queries on ``keyexpr``: ``handler(key, payload)`` runs on the
        node thread and returns ``[(reply_key, frame), ...]``, or a
        :class:`Deferred` it finishes later."""

    @abstractmethod
    def request(
        self,
        keyexpr: str,
        payload: Frame | None,
        on_reply: ReplyHandler,
        timeout: float = 2.0,
    ) -> None:
        """Query without blocking: ``on_reply(replies)`` runs on the node thread
        once every queryable answered or ``timeout`` passed (replies may be [])."""

    @abstractmethod
    def query(self, keyexpr: str, payload: Frame | None = None, timeout: float = 2.0) -> list[tuple[str, Frame]]:
        """Query and wait for the replies (never call it for a queryable of the
        same node from inside a handler)."""

    @abstractmethod
    def declare_token(self, key: str) -> Handle:
        """A liveliness token: present while this process lives and keeps it."""

    @abstractmethod
    def watch_liveliness(self, keyexpr: str, handler: LivelinessHandler, history: bool = True) -> Handle:
        """``handler(token_key, alive)`` for tokens appearing and going; with
        ``history`` the tokens already there are reported as appearing."""

    @abstractmethod
    def close(self) -> None:
        """Undeclare everything and close the transport."""

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
