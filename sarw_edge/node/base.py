"""The node base class: typed handlers, a tick at its own rate, an injected
clock and bus, health and presence for free.

A node never knows which driver runs it (:mod:`sarw_edge.node.process` over
Zenoh with a wall clock, or :mod:`sarw_edge.node.lockstep` on an in-memory bus
with a simulated clock). Write a node like this::

    @dataclass(frozen=True)
    class EchoParams:
        rate_hz: float = 10.0

    class Echo(Node[EchoParams]):
        KIND = "echo"
        Params = EchoParams

        def start(self) -> None:
            self.tick_hz = self.params.rate_hz
            self.subscribe(self.pattern("human.head"), HeadPose, self.on_head)

        def on_head(self, key: str, frame: HeadPose) -> None: ...

        def tick(self, now: float) -> None: ...

Its file is its registration: a node kind ``foo-bar`` is the module
``sarw_edge/kinds/foo_bar.py`` (the kind with ``-`` for ``_``), which sets
``NODE = Echo`` and whose class has ``KIND = "foo-bar"``;
:func:`sarw_edge.kinds.node_class` finds it by that name
(``tests/test_layers.py`` checks every kind keeps the rule).
"""

from __future__ import annotations

import logging
import math
import os
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from sarw_edge.bus.base import Bus, Deferred, Handle, LivelinessHandler, QueryHandler, Replies, ReplyHandler
from sarw_edge.errors import FatalError, ProtocolError, SarwError
from sarw_edge.node.clock import Clock
from sarw_edge.node.health import Failures, Rejections
from sarw_edge.node.params import NoParams
from sarw_edge.node.uses import Uses
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame, Header, NodeHealth, NodePresence

P = TypeVar("P")
F = TypeVar("F", bound=Frame)
T = TypeVar("T")


def _name(fn: Callable[..., Any]) -> str:
    """A handler's name for counting its failures (``on_mesh``, ``_on_claim``)."""
    return str(getattr(fn, "__name__", None) or type(fn).__name__)


def new_incarnation() -> str:
    """A fresh incarnation id: a restarted node is a new incarnation."""
    return uuid.uuid4().hex[:12]


@dataclass
class NodeContext:
    """Everything a node gets from its driver."""

    workspace: str
    device_id: str
    node_id: str
    kind: str
    bus: Bus
    clock: Clock
    incarnation: str = field(default_factory=new_incarnation)
    seed: int = 0
    log: logging.Logger = field(default_factory=lambda: logging.getLogger("sarw_edge.node"))
    health_hz: float = 1.0
    #: ``True`` under the lockstep driver; nodes must not branch on it for
    #: decisions, only for things like not spawning threads.
    simulated: bool = False
    #: re-raise a node's own failures (bugs) once counted and logged, instead
    #: of going on: the lockstep driver's default, so that a test sees a bug
    raise_errors: bool = False


class Node(Generic[P]):
    """Base of every node. Subclasses set ``KIND`` and ``Params`` and override
    ``start``, ``tick`` and ``stop`` as needed."""

    KIND: ClassVar[str] = ""
    Params: ClassVar[type[Any]] = NoParams
    #: what the kind publishes, subscribes, queries and answers (beyond what
    #: every node does); the access rules are computed from it (node/uses.py)
    USES: ClassVar[Uses] = Uses()

    def __init__(self, ctx: NodeContext, params: P) -> None:
        self.ctx = ctx
        self.params = params
        self.bus = ctx.bus
        self.clock = ctx.clock
        self.log = ctx.log.getChild(ctx.node_id) if ctx.log.name == "sarw_edge.node" else ctx.log
        self.rng = np.random.default_rng(ctx.seed)
        #: ticks per second; 0 means no tick
        self.tick_hz: float = 0.0
        #: an extra tick at this time, before the next regular one (set it with
        #: :meth:`tick_soon`; the driver clears it once run)
        self.tick_at: float = math.inf
        self.rejections = Rejections(self.log)
        #: the node's own failures survived (bugs), per cause ``<where>:<exception type>``
        self.errors = Failures(self.log)
        self.counters: dict[str, float] = {}
        self._seq: dict[str, int] = {}
        self._handles: list[Handle] = []
        self._started_at = 0.0
        self._token: Handle | None = None
        self.state = "starting"
        self.bus.reject = self._on_reject
        self.bus.inbox.guard = self.guard_thunk

    # ------------------------------------------------------------------ identity

    @property
    def node_id(self) -> str:
        return self.ctx.node_id

    @property
    def workspace(self) -> str:
        return self.ctx.workspace

    @property
    def source(self) -> str:
        """The ``header.source`` of frames this node sends."""
        return f"{self.ctx.device_id}/{self.ctx.node_id}"

    @property
    def token_key(self) -> str:
        return keys.key(
            self.workspace, "live", device_id=self.ctx.device_id, node_id=self.node_id, incarnation=self.ctx.incarnation
        )

    # ------------------------------------------------------------------ helpers

    def key(self, stream: str, **ids: str) -> str:
        return keys.key(self.workspace, stream, **ids)

    def pattern(self, stream: str, **ids: str) -> str:
        return keys.pattern(self.workspace, stream, **ids)

    def header(self, frame_id: str = "map", stamp: float | None = None, stream: str = "") -> Header:
        """A header stamped now, with this node's source and the next sequence
        number of ``stream`` (any name the node uses to count a stream)."""
        n = self._seq.get(stream, 0) + 1
        self._seq[stream] = n
        return Header(stamp=self.clock.now() if stamp is None else stamp, frame_id=frame_id, source=self.source, seq=n)

    def publish(self, key: str, frame: Frame) -> None:
        self.bus.publish(key, frame)

    def subscribe(
        self, keyexpr: str, expected: type[F] | None, handler: Callable[[str, F], None], latest: bool = False
    ) -> Handle:
        """Handle frames on ``keyexpr``; ``latest``: only the newest per key when
        they come faster than the node handles them (see :meth:`Bus.subscribe`)."""
        h = self.bus.subscribe(keyexpr, self._guard(handler), expected, latest)
        self._handles.append(h)
        return h

    def queryable(self, keyexpr: str, handler: QueryHandler) -> Handle:
        h = self.bus.declare_queryable(keyexpr, self._guard_query(handler))
        self._handles.append(h)
        return h

    def request(self, keyexpr: str, payload: Frame | None, on_reply: ReplyHandler, timeout: float = 2.0) -> None:
        self.bus.request(keyexpr, payload, self._guard_reply(on_reply), timeout)

    def watch(self, keyexpr: str, handler: LivelinessHandler, history: bool = True) -> Handle:
        where = _name(handler)

        def run(key: str, alive: bool) -> None:
            self.guarded(where, key, handler, key, alive)

        h = self.bus.watch_liveliness(keyexpr, run, history)
        self._handles.append(h)
        return h

    def hold_token(self, key: str) -> Handle:
        """Declare a liveliness token besides the node's own, held until the node
        closes (or :meth:`undeclare`)."""
        h = self.bus.declare_token(key)
        self._handles.append(h)
        return h

    def undeclare(self, handle: Handle) -> None:
        """Withdraw one subscription, queryable or watch before the node closes."""
        if handle in self._handles:
            self._handles.remove(handle)
        handle.undeclare()

    def tick_soon(self, t: float) -> None:
        """Tick at ``t`` too, before the next regular tick (a node that holds
        work until a moment): the driver's wait is cut short to keep it."""
        if t < self.tick_at:
            self.tick_at = t
            self.bus.inbox.wake()

    def count(self, name: str, n: float = 1.0) -> None:
        self.counters[name] = self.counters.get(name, 0.0) + n

    def _on_reject(self, key: str, err: ProtocolError) -> None:
        self.rejections.record(key, err, self.clock.now())

    # ------------------------------------------------------------------ the guard

    def guarded(self, where: str, key: str, fn: Callable[..., T], *args: Any) -> T | None:
        """Run ``fn(*args)`` under the node kit's one guard: every handler, reply,
        liveliness event, tick and health report of every node runs in it.

        * a :class:`~sarw_edge.errors.SarwError` is the input's fault: a
          rejection, counted per cause and logged once per cause and interval
          (``key`` names the input);
        * a :class:`~sarw_edge.errors.FatalError` (or ``MemoryError``) means the
          node's own state can no longer be trusted: it propagates and the
          node's process ends, saying why;
        * any other exception is a bug: logged with its traceback, counted per
          ``<where>:<type>`` (``where`` names the handler or step), and the node
          goes on (re-raised after counting when ``ctx.raise_errors``). A bug an
          inner guard already counted (re-raised through this one) is not
          counted again.

        Returns ``fn``'s result, or ``None`` when it raised."""
        try:
            return fn(*args)
        except (FatalError, MemoryError):
            raise
        except SarwError as err:
            self.rejections.record(key, err, self.clock.now())
        except Exception as err:
            if not getattr(err, "sarw_counted", False):
                self.errors.record(where, err, self.clock.now())
                err.sarw_counted = True  # type: ignore[attr-defined]
            if self.ctx.raise_errors:
                raise
        return None

    def _guard(self, handler: Callable[[str, F], None]) -> Callable[[str, F], None]:
        where = _name(handler)

        def run(key: str, frame: F) -> None:
            self.guarded(where, key, handler, key, frame)

        return run

    def _guard_query(self, handler: QueryHandler) -> QueryHandler:
        """A query that its handler refuses or fails on gets no reply (the
        querier's request finishes at once, empty)."""
        where = _name(handler)

        def run(key: str, payload: Frame | None) -> Replies | Deferred:
            got = self.guarded(where, key, handler, key, payload)
            return [] if got is None else got

        return run

    def _guard_reply(self, handler: ReplyHandler) -> ReplyHandler:
        where = _name(handler)

        def run(replies: list[tuple[str, Frame]]) -> None:
            self.guarded(where, "reply", handler, replies)

        return run

    def step(self, now: float) -> None:
        """One tick, guarded (drivers call this, never ``tick`` itself)."""
        self.guarded("tick", "tick", self.tick, now)

    def report_health(self) -> None:
        """Publish the health frame, guarded (drivers call this)."""
        self.guarded("health", "health", self.publish_health)

    def guard_thunk(self, fn: Callable[..., None], args: tuple[Any, ...]) -> None:
        """The inbox's guard (:attr:`Inbox.guard <sarw_edge.bus.base.Inbox.guard>`):
        every thunk, drained on the node's thread or run inline on a
        transport's, runs in it. A thunk posted straight to the inbox (not
        through a guarded handler) that raises is counted as ``inbox`` like a
        handler's failure, and the thunks after it still run; a failure a
        guarded handler already counted is not counted twice. Only a
        :class:`~sarw_edge.errors.FatalError` (and, under ``raise_errors``, the
        counted bug) escapes: the driver's drain raises it and the node ends."""
        self.guarded("inbox", "inbox", fn, *args)

    def serve_inbox(self, timeout: float = 0.0, limit: int = 100_000) -> int:
        """Drain the bus's inbox (each thunk under :meth:`guard_thunk`); raises
        only what must end the node. Returns how many ran."""
        return self.bus.inbox.drain(timeout, limit)

    # ------------------------------------------------------------------ lifecycle (drivers call these)

    def open(self) -> None:
        """Declare presence, then let the subclass start."""
        self._started_at = self.clock.now()
        self._token = self.bus.declare_token(self.token_key)
        presence_key = self.key("presence", device_id=self.ctx.device_id, node_id=self.node_id)
        # late joiners ask `keys.pattern(ws, "presence")` who is there and of which kind
        self.queryable(presence_key, lambda key, payload: [(presence_key, self.presence())])
        self.start()
        self.state = "running"
        self.publish_presence()

    def presence(self) -> NodePresence:
        """This node's presence frame: who it is, of which kind, which incarnation."""
        return NodePresence(
            self.header(stream="presence"),
            device_id=self.ctx.device_id,
            node_id=self.node_id,
            kind=self.KIND,
            incarnation=self.ctx.incarnation,
            pid=0 if self.ctx.simulated else os.getpid(),
            host="" if self.ctx.simulated else os.uname().nodename,
        )

    def publish_presence(self) -> None:
        self.publish(self.key("presence", device_id=self.ctx.device_id, node_id=self.node_id), self.presence())

    def close(self) -> None:
        self.state = "stopping"
        try:
            self.stop()
        finally:
            for h in self._handles:
                h.undeclare()
            self._handles.clear()
            if self._token is not None:
                self._token.undeclare()
                self._token = None

    def publish_health(self) -> None:
        now = self.clock.now()
        self.publish(
            self.key("health", device_id=self.ctx.device_id, node_id=self.node_id),
            NodeHealth(
                self.header(stream="health"),
                device_id=self.ctx.device_id,
                node_id=self.node_id,
                kind=self.KIND,
                incarnation=self.ctx.incarnation,
                uptime_s=max(0.0, now - self._started_at),
                state=self.state,
                rejected=dict(self.rejections.counts),
                counters={k: float(v) for k, v in {**self.counters, **self.health_counters()}.items()},
                errors=dict(self.errors.counts),
                last_error=self.errors.last,
            ),
        )

    # ------------------------------------------------------------------ to override

    def start(self) -> None:
        """Subscribe, declare queryables, set ``tick_hz``."""

    def tick(self, now: float) -> None:
        """Called at ``tick_hz``, and once at ``tick_at`` when a node sets it."""

    def stop(self) -> None:
        """Called once before the node's declarations go."""

    def health_counters(self) -> dict[str, float]:
        """Figures to add to the health frame."""
        return {}
