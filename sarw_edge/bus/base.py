"""The bus interface every node talks to, and the inbox that keeps handlers on
the node's own thread.

Two implementations: :mod:`sarw_edge.bus.zenoh_bus` (the one module that
imports zenoh) and :mod:`sarw_edge.bus.memory` (in-process, for the lockstep
driver and unit tests). Every handler a node registers runs one at a time
and in order, as on one thread: the transport delivers a thunk to the bus's
:class:`Inbox`, which queues it for the node's driver to drain or, when the
node is idle and its driver allows it, runs it on the transport's thread at
once.
"""

from __future__ import annotations

import contextlib
import threading
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterator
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


Thunk = Callable[..., None]
#: runs one thunk, ``guard(fn, args)``: what it lets escape stops the node
Guard = Callable[[Thunk, tuple[Any, ...]], None]


def _call(fn: Thunk, args: tuple[Any, ...]) -> None:
    fn(*args)


class Inbox:
    """The thunks waiting for a node's thread of control, in arrival order.

    A transport hands a received sample over with :meth:`deliver`; the
    driver runs what waits with :meth:`drain`. Handlers never run two at a
    time: whoever runs them holds the inbox's *run lock* (the driver's
    ticks hold it too, :meth:`hold`), and thunks leave the queue only under
    it, so they run in the order they came.

    Every thunk runs through :attr:`guard`, wherever it runs: a node sets its
    own (:meth:`~sarw_edge.node.base.Node.guard_thunk`, the node kit's one
    guard), so a handler's error is counted and logged the same on either
    path, and only what the guard lets escape (a
    :class:`~sarw_edge.errors.FatalError`, or a bug re-raised under a strict
    driver) ends the node.

    With ``inline`` on (the process driver turns it on), a thread delivering
    while the node is idle -- nothing queued, the run lock free -- runs the
    handler itself, at once, and everything queued meanwhile after it,
    instead of waking the node's thread: a sample costs no hand-off between
    threads, which was most of a frame's latency over raw Zenoh (measured
    in ``tools/bench/codec.py``). A busy node's samples queue for its thread. What
    escapes the guard there never reaches the transport's thread: it is
    handed to the node's thread, which raises it from :meth:`drain` before
    anything else runs, as if it had run the handler itself; until then no
    thunk runs inline (a stopping node handles nothing more).
    """

    def __init__(self) -> None:
        self._q: deque[tuple[Thunk, tuple[Any, ...]]] = deque()
        self._cond = threading.Condition(threading.Lock())
        self._run = threading.Lock()
        #: someone holds the run lock and will look at the queue again before
        #: letting go of it: a post need not wake the node's thread
        self._running = False
        #: what escaped the guard on a delivering thread, for the node's thread
        self._fault: BaseException | None = None
        self.guard: Guard = _call
        self.inline = False
        #: at most this many queued thunks run after an inline one; the rest
        #: (a burst) is the node thread's, so a transport thread is never held
        #: long (zenoh's receiving thread, a gateway's WebSocket loop)
        self.inline_limit = 16
        #: thunks run on a delivering thread (``inline``)
        self.inline_runs = 0

    def post(self, fn: Thunk, *args: Any) -> None:
        """Queue ``fn(*args)`` for the node's thread."""
        with self._cond:
            self._q.append((fn, args))
            if not self._running:
                self._cond.notify()

    def deliver(self, fn: Thunk, *args: Any) -> None:
        """Run ``fn(*args)`` here and now when ``inline`` and the node is idle,
        else queue it (transports call this from their own threads)."""
        if not self.inline or self._fault is not None or not self._run.acquire(blocking=False):
            self.post(fn, *args)
            return
        try:
            with self._cond:
                if self._fault is not None:  # handed over since the check above
                    self._q.append((fn, args))
                    return
                self._running = True  # what fn posts runs here, after it
                waiting = bool(self._q)
                if waiting:  # what came first goes first
                    self._q.append((fn, args))
            n = 0
            if not waiting:
                self.guard(fn, args)
                n = 1
            n += self._run_queued(self.inline_limit)
            self.inline_runs += n
        except BaseException as err:  # handed to the node's thread, raised there
            with self._cond:
                self._running = False
                self._fault = err
                self._cond.notify()
        finally:
            self._run.release()

    def _run_queued(self, limit: int) -> int:
        """Run queued thunks until none is left or ``limit`` ran (holding the run
        lock); what is left wakes the node's thread."""
        n = 0
        while True:
            with self._cond:
                if not self._q or n >= limit or self._fault is not None:
                    self._running = False
                    if self._q:
                        self._cond.notify()
                    return n
                fn, args = self._q.popleft()
            try:
                self.guard(fn, args)
            except BaseException:
                with self._cond:
                    self._running = False
                raise
            n += 1

    def empty(self) -> bool:
        return not self._q and self._fault is None

    def wake(self) -> None:
        """Wake the node's thread waiting in :meth:`drain` (its driver looks at
        the time again: a node asked for an earlier tick)."""
        with self._cond:
            self._cond.notify()

    @contextlib.contextmanager
    def hold(self) -> Iterator[None]:
        """Keep delivering threads from running handlers (around a tick)."""
        with self._run:
            yield

    def drain(self, timeout: float = 0.0, limit: int = 100_000) -> int:
        """Run pending thunks; wait up to ``timeout`` seconds for the first one.
        Returns how many ran. Raises what escaped the guard, here or on a
        delivering thread."""
        if timeout > 0:
            with self._cond:
                if not self._q and self._fault is None:
                    self._cond.wait(timeout)
        if self.empty():
            return 0
        with self._run:
            with self._cond:
                err, self._fault = self._fault, None
                if err is None:
                    self._running = True
            if err is not None:
                raise err
            return self._run_queued(limit)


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
    def subscribe_raw(self, keyexpr: str, handler: RawHandler, queue: int = 0) -> Handle:
        """Call ``handler(key, payload, encoding)`` on the node thread for every
        sample on ``keyexpr``, undecoded (the receiver decodes what it keeps).

        ``queue`` > 0: the transport's receiving thread never waits for this
        process (its interpreter lock, a busy node): it hands samples to a
        queue of up to ``queue`` samples, which a thread of the bus delivers
        from. For a receiver that must not lose what the link carries while
        it works (the recorder): a link that is not read fills up, and the
        sender drops what does not fit (Zenoh's default congestion control)."""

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
