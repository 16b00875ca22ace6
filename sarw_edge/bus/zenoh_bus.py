"""The Zenoh bus: the one module of sarw-edge that imports zenoh.

A :class:`ZenohBus` is one Zenoh session behind the :class:`~sarw_edge.bus.base.Bus`
interface. Zenoh calls our callbacks on its own threads; they stay short:

* a subscriber decodes and validates the sample there (the node thread never
  sees bytes) and delivers ``handler(key, frame)`` -- or ``reject(key, error)``
  -- to the bus's :class:`~sarw_edge.bus.base.Inbox` (which runs it there and
  then when the node is idle and its driver allows, else queues it);
* a queryable posts the query itself; the node thread computes the replies
  (at once, or later through a :class:`~sarw_edge.bus.base.Deferred`) and
  finishes the query by dropping it right after them (zenoh-python #459: a
  query still referenced after ``reply`` makes the querier wait for its
  timeout);
* :meth:`ZenohBus.request` collects replies on a Zenoh thread and posts
  ``on_reply(replies)`` once, when the query is done or timed out.

Sessions come from :class:`ZenohSettings`, layered like the zenoh-python
examples: a config file, then the explicit settings (mode, listen, connect,
multicast scouting), then ``--cfg KEY:VALUE`` overrides, which win. A process
that exits with a Python-callback declaration alive hangs (zenoh-python #434),
so :meth:`ZenohBus.close` undeclares everything, and an ``atexit`` hook closes
any bus a program forgot. Never fork after opening a session: start node
processes with ``subprocess`` or the ``spawn`` start method.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import re
import threading
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import zenoh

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
from sarw_edge.errors import BusError, ConfigError, ProtocolError, SarwError
from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import DEFAULT_LIMITS, Limits, encode, encoding_for
from sarw_edge.protocol.frames import Frame
from sarw_edge.protocol.sample import decode_sample

MODES = ("peer", "client", "router")
LOOPBACK_PEER = "tcp/127.0.0.1:0"
LOOPBACK_ROUTER = "tcp/127.0.0.1:7447"


_RUST_AT = re.compile(r"\s+at\s+\S+\.rs:\d+\.?\s*$")
_JSON5_AT = re.compile(r"-->\s*(\d+):(\d+).*?=\s*(.+)$", re.S)
_JSON5_MSG = re.compile(r'^Json5Err\(Message \{ msg: "(.*)", location\b.*$', re.S)


def zenoh_error(err: BaseException) -> str:
    """A zenoh error as one line for a user: without the Rust source file and
    line it ends with, a JSON5 parse error's caret drawing as ``(line L,
    column C)``."""
    text = _RUST_AT.sub("", str(err).strip())
    inner = _JSON5_MSG.match(text)  # Json5Err(Message { msg: "...", location: ... })
    if inner:
        text = inner.group(1)
    m = _JSON5_AT.search(text)
    if m:
        text = f"{text[: m.start()]}{m.group(3).strip()} (line {m.group(1)}, column {m.group(2)})"
    return " ".join(text.split()) or type(err).__name__


@dataclass(frozen=True)
class ZenohSettings:
    """How to open a session. ``None`` leaves a value to the config file (or,
    without one, to sarw-edge's defaults: peer mode, multicast scouting off).

    ``cfg`` holds ``KEY:VALUE`` strings applied last with ``insert_json5``
    (VALUE is JSON5 text, e.g. ``transport/link/tx/lease:2000`` or
    ``mode:"client"``).

    ``express`` (the default) sends the frames of shared manipulation
    (:data:`~sarw_edge.protocol.keys.EXPRESS_STREAMS`: hologram moves and
    states, ownership events) and every query reply at once, never held back
    to be batched with others (zenoh's ``express`` QoS). Measured here, a
    ping-pong of a 270-byte frame between two processes every half
    millisecond: p99 243-318 us one way express, 373-627 us batched, medians
    within 10%. Every other stream stays batched: express on every key cut
    the gateway's saturation throughput from 16-18k to 12-14k msgs/s
    (``tools/bench/gateway.py``), its pass-through messages each costing a
    write of their own."""

    mode: str | None = None
    listen: tuple[str, ...] | None = None
    connect: tuple[str, ...] | None = None
    multicast_scouting: bool | None = None
    config_file: str | None = None
    cfg: tuple[str, ...] = ()
    timestamping: bool = True
    lease_ms: int | None = 1000
    express: bool = True

    def __post_init__(self) -> None:
        if self.mode is not None and self.mode not in MODES:
            raise ConfigError(f"zenoh mode: expected one of {list(MODES)}, got {self.mode!r}", field="zenoh.mode")
        for c in self.cfg:
            if ":" not in c:
                raise ConfigError(f"--cfg {c!r}: expected KEY:VALUE", field="zenoh.cfg")

    def override(self, other: ZenohSettings) -> ZenohSettings:
        """``self`` with every value ``other`` sets on top (cfg lists are joined)."""
        return replace(
            self,
            mode=other.mode if other.mode is not None else self.mode,
            listen=other.listen if other.listen is not None else self.listen,
            connect=other.connect if other.connect is not None else self.connect,
            multicast_scouting=(
                other.multicast_scouting if other.multicast_scouting is not None else self.multicast_scouting
            ),
            config_file=other.config_file if other.config_file is not None else self.config_file,
            cfg=self.cfg + other.cfg,
        )

    def to_config(self) -> zenoh.Config:
        """The zenoh Config these settings describe."""
        try:
            if self.config_file is not None:
                if not Path(self.config_file).is_file():
                    raise ConfigError(f"zenoh config file {self.config_file!r}: not found", field="zenoh.config")
                conf = zenoh.Config.from_file(self.config_file)
            else:
                conf = zenoh.Config()
            defaults = self.config_file is None
            mode = self.mode if self.mode is not None else ("peer" if defaults else None)
            if mode is not None:
                conf.insert_json5("mode", json.dumps(mode))
            listen = self.listen
            if listen is None and defaults and mode in ("peer", "router"):
                # zenoh's own default listens on every interface (tcp/[::]:0 for a
                # peer), which would let other hosts past a router's TLS and access
                # rules: sarw-edge sessions listen on loopback unless told otherwise
                listen = (LOOPBACK_PEER if mode == "peer" else LOOPBACK_ROUTER,)
            if listen is not None:
                conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
            if self.connect is not None:
                conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
            mc = self.multicast_scouting if self.multicast_scouting is not None else (False if defaults else None)
            if mc is not None:
                conf.insert_json5("scouting/multicast/enabled", json.dumps(mc))
            if self.timestamping:
                conf.insert_json5("timestamping/enabled", json.dumps({"router": True, "peer": True, "client": True}))
            if self.lease_ms is not None and defaults:
                conf.insert_json5("transport/link/tx/lease", json.dumps(self.lease_ms))
                conf.insert_json5("transport/link/tx/keep_alive", json.dumps(4))
                # a router that lost its link (a partition) tries again every
                # second, not every 4 s: the robot rejoins that much sooner
                retry = {"period_init_ms": 500, "period_max_ms": 1000, "period_increase_factor": 2}
                conf.insert_json5("connect/retry", json.dumps(retry))
            for c in self.cfg:
                k, _, v = c.partition(":")
                try:
                    conf.insert_json5(k, v)
                except Exception as err:
                    raise ConfigError(f"--cfg {c!r}: {zenoh_error(err)}", field="zenoh.cfg") from err
        except ConfigError:
            raise
        except Exception as err:  # zenoh raises ZError on a bad file or value
            raise ConfigError(f"zenoh config: {zenoh_error(err)}", field="zenoh") from err
        return conf


@dataclass(eq=False)
class _Decl:
    """One declaration; ``undeclare`` is idempotent and stops late deliveries."""

    bus: ZenohBus
    obj: Any
    alive: bool = True

    def undeclare(self) -> None:
        if not self.alive:
            return
        self.alive = False
        self.bus._forget(self)
        # the session may be closed already: nothing left to undeclare then
        with contextlib.suppress(Exception):
            self.obj.undeclare()


@dataclass
class _Pending:
    """Replies of one non-blocking request, gathered on Zenoh threads."""

    on_reply: ReplyHandler
    replies: list[tuple[str, Frame]] = field(default_factory=list)
    done: bool = False


_OPEN: weakref.WeakSet[ZenohBus] = weakref.WeakSet()


def _direct(fn: Callable[[Any], None], drop: Callable[[], None] | None = None) -> Any:
    """A callback run on the Zenoh thread itself (``indirect=False``): our
    callbacks only decode and post to an inbox, and skipping zenoh-python's
    extra hand-off thread shortens a round trip between two processes through
    a router (measured here on a busy 2-core machine: ~250 us median instead
    of ~370-630 us). Falls back if the option goes away."""
    try:
        return zenoh.handlers.Callback(fn, drop, indirect=False)
    except TypeError:  # pragma: no cover - an older or newer zenoh-python
        return zenoh.handlers.Callback(fn, drop)


def _pull(channel: Any, on_sample: Callable[[zenoh.Sample], None]) -> None:
    """Deliver what a FIFO subscriber received until it is undeclared (its
    channel closes). ``recv`` waits without the GIL."""
    while True:
        try:
            sample = channel.recv()
        except Exception:  # closed: undeclared, or the session closed
            return
        on_sample(sample)


def _finish(query: zenoh.Query) -> None:
    """Finish a query: no more replies from us."""
    query.drop()  # type: ignore[no-untyped-call]


@atexit.register
def _close_all() -> None:
    for bus in list(_OPEN):
        bus.close()


class ZenohBus(Bus):
    """A :class:`Bus` on one Zenoh session. Drain :attr:`inbox` to run handlers."""

    def __init__(
        self, workspace: str, session: zenoh.Session, limits: Limits = DEFAULT_LIMITS, express: bool = True
    ) -> None:
        super().__init__(workspace)
        self.session = session
        self.limits = limits
        #: express streams and replies send each frame at once (:class:`ZenohSettings`)
        self.express = express
        self._decls: list[_Decl] = []
        self._publishers: dict[str, Any] = {}
        self._lock = threading.Lock()
        self.closed = False
        _OPEN.add(self)

    # ------------------------------------------------------------------ plumbing

    def _check(self) -> None:
        if self.closed:
            raise BusError("the zenoh bus is closed")

    def _keep(self, obj: Any) -> _Decl:
        d = _Decl(self, obj)
        with self._lock:
            self._decls.append(d)
        return d

    def _forget(self, d: _Decl) -> None:
        with self._lock:
            if d in self._decls:
                self._decls.remove(d)

    def _reject(self, key: str, err: ProtocolError) -> None:
        # looked up when run, so a node may set ``bus.reject`` at any time
        self.reject(key, err)

    def _decode(self, key: str, payload: bytes, expected: type[Frame] | None = None) -> Frame | ProtocolError:
        try:
            return decode_sample(key, payload, expected, self.limits)
        except ProtocolError as err:
            return err

    # ------------------------------------------------------------------ publish

    def publish(self, key: str, frame: Frame) -> None:
        self.publish_bytes(key, encode(frame), encoding_for(frame))

    def publish_bytes(self, key: str, data: bytes, encoding: str | None = None) -> None:
        self._check()
        pub = self._publishers.get(key)
        try:
            if pub is None and len(self._publishers) < 4096:
                with self._lock:  # one publisher per key, even with two publishing threads
                    pub = self._publishers.get(key)
                    if pub is None:
                        express = self.express and keys.is_express(key)
                        pub = self._publishers[key] = self.session.declare_publisher(key, express=express)
            if pub is not None:
                pub.put(data, encoding=encoding)
            else:
                self.session.put(key, data, encoding=encoding, express=self.express and keys.is_express(key))
        except Exception as err:
            raise BusError(f"publish on {key!r} failed: {zenoh_error(err)}", field="key") from err

    # ------------------------------------------------------------------ subscribe

    def subscribe(
        self, keyexpr: str, handler: Handler, expected: type[Frame] | None = None, latest: bool = False
    ) -> _Decl:
        self._check()
        holder: list[_Decl] = []
        newest: dict[str, Frame] = {}  # with ``latest``: key -> frame not yet delivered
        newest_lock = threading.Lock()

        def deliver(key: str, frame: Frame) -> None:
            if holder and holder[0].alive:
                handler(key, frame)

        def deliver_newest(key: str) -> None:
            with newest_lock:
                frame = newest.pop(key, None)
            if frame is not None:
                deliver(key, frame)

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            key = str(sample.key_expr)
            got = self._decode(key, sample.payload.to_bytes(), expected)
            if isinstance(got, ProtocolError):
                self.inbox.deliver(self._reject, key, got)
            elif not latest:
                self.inbox.deliver(deliver, key, got)
            else:
                with newest_lock:
                    waiting = key in newest
                    newest[key] = got
                if not waiting:
                    self.inbox.deliver(deliver_newest, key)

        d = self._declare(lambda: self.session.declare_subscriber(keyexpr, _direct(on_sample)), keyexpr)
        holder.append(d)
        return d

    def subscribe_raw(self, keyexpr: str, handler: RawHandler, queue: int = 0) -> _Decl:
        self._check()
        holder: list[_Decl] = []

        def deliver(key: str, data: bytes, enc: str | None) -> None:
            if holder and holder[0].alive:
                handler(key, data, enc)

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            enc = str(sample.encoding) if sample.encoding is not None else None
            self.inbox.deliver(deliver, str(sample.key_expr), sample.payload.to_bytes(), enc)

        if queue <= 0:
            d = self._declare(lambda: self.session.declare_subscriber(keyexpr, _direct(on_sample)), keyexpr)
            holder.append(d)
            return d
        # Zenoh's thread only pushes into a FIFO of its own (no Python, no GIL);
        # a thread of ours takes the samples out and delivers them
        fifo: Any = zenoh.handlers.FifoChannel(queue)
        d = self._declare(lambda: self.session.declare_subscriber(keyexpr, fifo), keyexpr)
        holder.append(d)
        threading.Thread(target=_pull, args=(d.obj.handler, on_sample), name=f"fifo {keyexpr}", daemon=True).start()
        return d

    def _declare(self, make: Callable[[], Any], keyexpr: str) -> _Decl:
        try:
            return self._keep(make())
        except Exception as err:
            raise BusError(f"declaring on {keyexpr!r} failed: {zenoh_error(err)}", field="keyexpr") from err

    # ------------------------------------------------------------------ queries

    def declare_queryable(self, keyexpr: str, handler: QueryHandler) -> _Decl:
        self._check()
        holder: list[_Decl] = []

        def answer(query: zenoh.Query) -> None:
            if not (holder and holder[0].alive) or self.closed:
                _finish(query)
                return
            key = str(query.key_expr)
            frame: Frame | None = None
            if query.payload is not None:
                got = self._decode(key, query.payload.to_bytes())
                if isinstance(got, ProtocolError):
                    _finish(query)
                    self._reject(key, got)
                    return
                frame = got
            try:
                replies = handler(key, frame)
            except SarwError as err:
                # bad input found by the handler: counted like a bad frame,
                # and the querier gets no reply from us
                _finish(query)
                self.reject(key, err)  # type: ignore[arg-type]
                return
            if isinstance(replies, Deferred):
                # keep the query open until the handler finishes it
                replies.bind(lambda rs: send(query, rs))
            else:
                send(query, replies)

        def send(query: zenoh.Query, replies: Replies) -> None:
            # the query is finished (dropped) right after its replies: one still
            # referenced makes the querier wait for its timeout (zenoh-python #459)
            try:
                if not self.closed:
                    for rk, rf in replies:
                        query.reply(rk, encode(rf), encoding=encoding_for(rf), express=self.express)
            finally:
                _finish(query)

        def on_query(query: zenoh.Query) -> None:
            self.inbox.deliver(answer, query)

        d = self._declare(lambda: self.session.declare_queryable(keyexpr, _direct(on_query)), keyexpr)
        holder.append(d)
        return d

    def _get_args(self, payload: Frame | None, timeout: float) -> dict[str, Any]:
        args: dict[str, Any] = {"consolidation": zenoh.ConsolidationMode.NONE, "timeout": timeout}
        if payload is not None:
            args["payload"] = encode(payload)
            args["encoding"] = encoding_for(payload)
        return args

    def _reply_frame(self, reply: zenoh.Reply) -> tuple[str, Frame] | ProtocolError | None:
        sample = reply.ok
        if sample is None:
            return None
        key = str(sample.key_expr)
        got = self._decode(key, sample.payload.to_bytes())
        return got if isinstance(got, ProtocolError) else (key, got)

    def request(self, keyexpr: str, payload: Frame | None, on_reply: ReplyHandler, timeout: float = 2.0) -> None:
        self._check()
        pending = _Pending(on_reply)

        def on_one(reply: zenoh.Reply) -> None:
            got = self._reply_frame(reply)
            if isinstance(got, ProtocolError):
                self.inbox.deliver(self._reject, keyexpr, got)
            elif got is not None:
                pending.replies.append(got)

        def on_done() -> None:
            if not pending.done:
                pending.done = True
                self.inbox.deliver(pending.on_reply, list(pending.replies))

        try:
            self.session.get(keyexpr, _direct(on_one, on_done), **self._get_args(payload, timeout))
        except Exception as err:
            raise BusError(f"query on {keyexpr!r} failed: {zenoh_error(err)}", field="keyexpr") from err

    def query(self, keyexpr: str, payload: Frame | None = None, timeout: float = 2.0) -> list[tuple[str, Frame]]:
        self._check()
        try:
            replies = self.session.get(keyexpr, **self._get_args(payload, timeout))
            out: list[tuple[str, Frame]] = []
            for reply in replies:
                got = self._reply_frame(reply)
                if isinstance(got, ProtocolError):
                    self.inbox.post(self._reject, keyexpr, got)
                elif got is not None:
                    out.append(got)
            return out
        except Exception as err:
            raise BusError(f"query on {keyexpr!r} failed: {zenoh_error(err)}", field="keyexpr") from err

    # ------------------------------------------------------------------ liveliness

    def declare_token(self, key: str) -> _Decl:
        self._check()
        return self._declare(lambda: self.session.liveliness().declare_token(key), key)

    def watch_liveliness(self, keyexpr: str, handler: LivelinessHandler, history: bool = True) -> _Decl:
        self._check()
        holder: list[_Decl] = []

        def deliver(key: str, alive: bool) -> None:
            if holder and holder[0].alive:
                handler(key, alive)

        def on_sample(sample: zenoh.Sample) -> None:
            self.inbox.deliver(deliver, str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

        d = self._declare(
            lambda: self.session.liveliness().declare_subscriber(keyexpr, _direct(on_sample), history=history), keyexpr
        )
        holder.append(d)
        return d

    def live_tokens(self, keyexpr: str, timeout: float = 2.0) -> list[str]:
        """The liveliness tokens on ``keyexpr`` now (a blocking liveliness get)."""
        self._check()
        try:
            return [str(r.ok.key_expr) for r in self.session.liveliness().get(keyexpr, timeout=timeout) if r.ok]
        except Exception as err:
            raise BusError(f"liveliness query on {keyexpr!r} failed: {zenoh_error(err)}", field="keyexpr") from err

    # ------------------------------------------------------------------ lifecycle

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        with self._lock:
            decls = list(self._decls)
        for d in reversed(decls):
            d.undeclare()
        for pub in self._publishers.values():
            with contextlib.suppress(Exception):
                pub.undeclare()
        self._publishers.clear()
        with contextlib.suppress(Exception):
            self.session.close()  # type: ignore[no-untyped-call]
        _OPEN.discard(self)


def open_bus(workspace: str, settings: ZenohSettings | None = None, limits: Limits = DEFAULT_LIMITS) -> ZenohBus:
    """Open a session from ``settings`` and wrap it in a :class:`ZenohBus`."""
    settings = settings or ZenohSettings()
    conf = settings.to_config()
    try:
        session = zenoh.open(conf)
    except Exception as err:
        raise BusError(f"cannot open a zenoh session: {zenoh_error(err)}") from err
    return ZenohBus(workspace, session, limits, settings.express)


def settings_from_flags(
    mode: str | None = None,
    connect: Sequence[str] | None = None,
    listen: Sequence[str] | None = None,
    config: str | None = None,
    cfg: Sequence[str] = (),
    no_multicast_scouting: bool = False,
) -> ZenohSettings:
    """Settings from the zenoh examples' command-line flags (unset flags stay ``None``)."""
    return ZenohSettings(
        mode=mode,
        connect=tuple(connect) if connect else None,
        listen=tuple(listen) if listen else None,
        multicast_scouting=False if no_multicast_scouting else None,
        config_file=config,
        cfg=tuple(cfg),
    )
