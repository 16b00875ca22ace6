"""Runners of the rosbridge :class:`~sarw_edge.gateway.hub.Hub`.

* :class:`WebSocketServer`: the real thing, a thin asyncio adapter around the
  hub (``websockets.asyncio.server.serve``) on an event loop in a background
  thread of the node's process. Every hub call runs on the loop's thread;
  the node thread hands work over with :meth:`submit`
  (``loop.call_soon_threadsafe``) and gets the hub's events through the
  ``on_events`` callback (the node posts them to its bus inbox).
* :class:`InlineRunner`: no sockets; the hub runs on the caller's thread.
  Used under the lockstep driver and in unit tests, which attach clients
  with :meth:`InlineRunner.connect`.
* :func:`gateway_server`: the server of a gateway node's params.

Robustness: each client's outbox is bounded in messages and bytes (see
:class:`~sarw_edge.gateway.session.ClientSession`); the writer takes at most
``write_batch_bytes`` at a time, so what waits is counted there and not
hidden in the transport's buffer; a client that fell behind is closed with
code 1008 and the reason. A connection whose writer has waited
``write_timeout_s`` for one send to drain is dead and dropped
(a write-progress timeout: a ping cannot pass a full buffer, so the ping
timeout alone never fires); the WebSocket pings every ``ping_interval_s``
and closes a connection whose pong does not come within ``ping_timeout_s``
(half-open links after a Wi-Fi drop), and a frame over
``max_message_bytes`` closes the connection with code 1009 and a reason
naming the sizes. A connection is bound as ROS 1 unless its URL asks for ROS 2
(``ws://host:9090/?time=ros2``) or its headset's token does (``time: ros2``).

HTTP on the same port: a request without ``Upgrade: websocket`` is
answered by the :class:`~sarw_edge.gateway.web.Site` (the headset app,
``config.json``, models as GLB). A model comes from the bus: the server
asks ``fetch_model(hash, done)`` (on the loop thread; the node queries and
calls ``done`` with the :class:`~sarw_edge.protocol.frames.ModelBlob`, or
``None``, from its own thread), awaits it for ``model_timeout_s`` (then 504;
one query per hash however many requests wait for it), turns it into GLB
off the loop (:mod:`~sarw_edge.gateway.glb`) and keeps it in a
:class:`~sarw_edge.gateway.web.GlbCache` of ``model_cache_bytes``.

Security: an optional set of tokens, taken from
the URL query (``?token=...``) or an ``Authorization: Bearer`` header
(anything else gets HTTP 401; an address that keeps failing gets 429 for a
while, see :mod:`~sarw_edge.gateway.throttle`; tokens never reach a log
line), and TLS when a certificate and key are given. The WebSocket needs a
token, HTTP's ``config.json`` and models too (the same throttle), the app's
page and static files do not.
"""

from __future__ import annotations

import asyncio
import contextlib
import email.utils
import logging
import ssl
import threading
import time
import urllib.parse
from collections.abc import Callable
from dataclasses import dataclass
from http import HTTPStatus
from pathlib import Path
from typing import Any

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from sarw_edge.errors import ConfigError, GatewayError, ModelError
from sarw_edge.gateway.glb import as_glb
from sarw_edge.gateway.hub import Event, Hub, HubCall
from sarw_edge.gateway.params import GatewayParams, check_files, headset_tokens
from sarw_edge.gateway.room import room_view
from sarw_edge.gateway.rosmsg import TimeStyle
from sarw_edge.gateway.session import ClientSession
from sarw_edge.gateway.throttle import AuthThrottle, install_redaction
from sarw_edge.gateway.web import (
    Answer,
    Auth,
    GlbCache,
    HttpRequest,
    NeedModel,
    Site,
    folder_reader,
    matching_token,
    package_reader,
)
from sarw_edge.protocol.frames import ModelBlob

EventSink = Callable[[list[Event]], None]
#: ``fetch_model(hash, done)``: ask the bus for a model; ``done(blob or None)`` from any thread
ModelFetcher = Callable[[str, Callable[[ModelBlob | None], None]], None]

log = logging.getLogger("sarw_edge.gateway")


class _DemoteInfo(logging.Filter):
    """The websockets library logs each connection and HTTP answer at INFO,
    which a page's dozen file requests turn into noise: those become DEBUG
    (shown where debug logging is on); its warnings and errors stay."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno == logging.INFO:
            record.levelno, record.levelname = logging.DEBUG, "DEBUG"
            return ws_log.isEnabledFor(logging.DEBUG)
        return True


#: the logger the websockets server writes to
ws_log = logging.getLogger("sarw_edge.gateway.websockets")
ws_log.addFilter(_DemoteInfo())


@dataclass(frozen=True)
class ServerConfig:
    host: str = "127.0.0.1"
    port: int = 9090
    ping_interval_s: float = 5.0
    ping_timeout_s: float = 5.0
    max_message_bytes: int = 10_000_000
    tokens: tuple[str, ...] = ()
    #: token -> the human ids a connection holding it may speak for (none: any)
    token_humans: tuple[tuple[str, frozenset[str]], ...] = ()
    #: token -> the binding (ROS 1 or ROS 2) of a connection holding it
    token_bindings: tuple[tuple[str, TimeStyle], ...] = ()
    tls_cert: str = ""
    tls_key: str = ""
    #: permessage-deflate (costs CPU per message; off by default)
    compression: bool = False
    tick_s: float = 0.005
    #: how long a closing handshake may take before the TCP link is dropped
    close_timeout_s: float = 2.0
    #: a connection whose send buffer has not drained for this long is dropped (0: never)
    write_timeout_s: float = 10.0
    #: the writer takes about this many bytes from a client's outbox at a time
    write_batch_bytes: int = 1024 * 1024
    #: a client's message that comes within this long of the last flush waits
    #: for the end of the loop's turn and goes with the others (0: never waits)
    coalesce_s: float = 0.0005
    #: how long ``GET /models/<hash>.glb`` waits for the bus (then 504)
    model_timeout_s: float = 5.0
    #: GLB bytes of models kept in memory, all together
    model_cache_bytes: int = 64 * 1024 * 1024


def binding_of(path: str) -> TimeStyle:
    """A connection's binding from its URL: ``?time=ros2`` binds it as ROS 2
    (``sec``/``nanosec`` stamps, no ``Header.seq``); ROS 1 otherwise."""
    given = urllib.parse.parse_qs(urllib.parse.urlsplit(path).query).get("time", [])
    return TimeStyle.ROS2 if "ros2" in given else TimeStyle.ROS1


def token_ok(path: str, authorization: str | None, tokens: tuple[str, ...]) -> bool:
    return matching_token(path, authorization, tokens) is not None


def tls_context(cert: str, key: str) -> ssl.SSLContext:
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    try:
        ctx.load_cert_chain(cert, key)
    except (OSError, ssl.SSLError) as err:
        raise ConfigError(f"tls_cert/tls_key: cannot load {cert!r} / {key!r}: {err}", field="tls_cert") from err
    return ctx


class InlineRunner:
    """The hub on the caller's thread (no sockets). ``connect`` gives sessions
    that tests drive by hand."""

    def __init__(self, hub: Hub, clock: Callable[[], float], on_events: EventSink) -> None:
        self.hub = hub
        self.clock = clock
        self.on_events = on_events

    def submit(self, fn: HubCall) -> None:
        fn(self.hub, self.clock())
        self.flush()

    def flush(self) -> None:
        self.hub.take_ready()
        self.hub.take_dropped(self.clock())
        ev = self.hub.take_events()
        if ev:
            self.on_events(ev)

    def connect(self, peer: str = "inline", binding: TimeStyle = TimeStyle.ROS1) -> ClientSession:
        c = self.hub.open_client(peer)
        c.binding = binding
        return c

    def feed(self, client: ClientSession, data: str | bytes) -> None:
        """What a client sent, then the resulting events to the node."""
        if isinstance(data, str):
            client.receive_text(data, self.clock())
        else:
            client.receive_binary(data, self.clock())
        self.flush()

    def disconnect(self, client: ClientSession) -> None:
        client.close(self.clock())
        self.flush()

    def stop(self) -> None:
        for c in list(self.hub.clients.values()):
            c.close(self.clock())
        self.flush()


class _Conn:
    __slots__ = ("client", "sending_since", "wake", "ws")

    def __init__(self, ws: ServerConnection, client: ClientSession) -> None:
        self.ws = ws
        self.client = client
        self.wake = asyncio.Event()
        #: when the writer's current send began (None: not in a send)
        self.sending_since: float | None = None


def _is_upgrade(request: Request) -> bool:
    return any(t.strip().lower() == "websocket" for v in request.headers.get_all("Upgrade") for t in v.split(","))


@dataclass(frozen=True)
class _Fetched:
    """What became of a model's fetch: its GLB bytes, none (unknown), or why not."""

    glb: bytes | None
    error: str = ""


class WebSocketServer:
    """The hub behind a WebSocket server on its own thread and event loop;
    plain HTTP requests answered by ``site`` (models through ``fetch_model``;
    none given: every model is unknown)."""

    def __init__(
        self,
        hub: Hub,
        config: ServerConfig,
        clock: Callable[[], float],
        on_events: EventSink,
        site: Site | None = None,
        fetch_model: ModelFetcher | None = None,
    ) -> None:
        self.hub = hub
        self.config = config
        self.clock = clock
        self.on_events = on_events
        self.site = site or Site("", tokens=config.tokens, token_humans=config.token_humans)
        self.fetch_model = fetch_model
        self.models = GlbCache(config.model_cache_bytes)
        self._fetching: dict[str, asyncio.Future[_Fetched]] = {}
        self.http_requests = 0
        self.model_fetches = 0
        self.model_timeouts = 0
        self.loop: asyncio.AbstractEventLoop | None = None
        self.port = config.port
        self._thread: threading.Thread | None = None
        self._started = threading.Event()
        self._stop: asyncio.Event | None = None
        self._error: BaseException | None = None
        self._conns: dict[int, _Conn] = {}
        self._flush_scheduled = False
        self._last_flush = 0.0
        #: websockets' send_context (>= 14) lets the writer frame a burst at once
        self._batched = hasattr(ServerConnection, "send_context")
        self.refused = 0
        self.throttle = AuthThrottle()
        install_redaction()
        #: connections dropped: their send buffer did not drain in write_timeout_s
        self.write_timeouts = 0
        #: connections closed because their client fell behind
        self.behind_closed = 0
        self._closing: set[asyncio.Future[None]] = set()
        self._converting: set[asyncio.Future[None]] = set()

    # ------------------------------------------------------------------ node thread

    def start(self, timeout: float = 10.0) -> None:
        """Start the loop thread and bind; raises :class:`GatewayError` when the
        server cannot listen (port in use, bad certificate)."""
        ctx = tls_context(self.config.tls_cert, self.config.tls_key) if self.config.tls_cert else None
        self._thread = threading.Thread(target=self._run, args=(ctx,), name="gateway-ws", daemon=True)
        self._thread.start()
        if not self._started.wait(timeout):
            raise GatewayError(f"websocket server on {self.config.host}:{self.config.port}: did not start")
        if isinstance(self._error, OSError):  # port in use, host not local: the device file's to fix
            raise ConfigError(
                f"params.port: cannot listen on {self.config.host}:{self.config.port}: {self._error}",
                field="params.port",
            ) from self._error
        if self._error is not None:
            raise GatewayError(
                f"websocket server on {self.config.host}:{self.config.port}: {self._error}", field="port"
            ) from self._error

    def submit(self, fn: HubCall) -> None:
        """Run ``fn(hub, now)`` on the loop thread (thread-safe)."""
        loop = self.loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
                loop.call_soon_threadsafe(self._call, fn)

    def stop(self, timeout: float = 5.0) -> None:
        loop, stop = self.loop, self._stop
        if loop is not None and stop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(stop.set)
        if self._thread is not None:
            self._thread.join(timeout)

    # ------------------------------------------------------------------ loop thread

    def _run(self, ctx: ssl.SSLContext | None) -> None:
        loop = asyncio.new_event_loop()
        self.loop = loop
        try:
            loop.run_until_complete(self._main(ctx))
        except BaseException as err:  # reported to start()
            self._error = err
        finally:
            self._started.set()
            loop.close()

    async def _main(self, ctx: ssl.SSLContext | None) -> None:
        self._stop = asyncio.Event()
        cfg = self.config
        server: Server = await serve(
            self._handler,
            cfg.host,
            cfg.port,
            ssl=ctx,
            process_request=self._process_request,
            compression="deflate" if cfg.compression else None,
            ping_interval=cfg.ping_interval_s or None,
            ping_timeout=cfg.ping_timeout_s or None,
            close_timeout=cfg.close_timeout_s,
            max_size=cfg.max_message_bytes,
            max_queue=64,
            server_header="sarw-edge-gateway",
            logger=ws_log,
        )
        self.port = int(next(iter(server.sockets)).getsockname()[1])
        self._started.set()
        ticker = asyncio.create_task(self._ticker())
        try:
            await self._stop.wait()
        finally:
            ticker.cancel()
            server.close()
            await server.wait_closed()
            now = self.clock()
            for conn in list(self._conns.values()):
                conn.client.close(now)
            self._flush()

    def _peer(self, connection: ServerConnection) -> str:
        peer = connection.remote_address
        return str(peer[0]) if isinstance(peer, tuple) and peer else str(peer)

    async def _process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        if not _is_upgrade(request):
            return await self._http(connection, request)
        if not self.config.tokens:
            return None
        # throttled per source address, logged once per address and window,
        # the token never logged (throttle.py)
        addr = self._peer(connection)
        now = self.clock()
        if self.throttle.blocked(addr, now):
            return connection.respond(HTTPStatus.TOO_MANY_REQUESTS, "too many failed attempts: try again later\n")
        if token_ok(request.path, request.headers.get("Authorization"), self.config.tokens):
            self.throttle.succeeded(addr)
            return None
        self._refused(addr, now)
        return connection.respond(HTTPStatus.UNAUTHORIZED, "missing or wrong token\n")

    def _refused(self, addr: str, now: float) -> None:
        self.refused += 1
        line = self.throttle.failed(addr, now)
        if line:
            log.warning("refused connections: %s: missing or wrong token", line)

    # ------------------------------------------------------------------ HTTP

    async def _http(self, connection: ServerConnection, request: Request) -> Response:
        """A plain HTTP request: the site's answer (the token check under the
        WebSocket's throttle), a model fetched from the bus first if needed."""
        self.http_requests += 1
        req = HttpRequest(
            getattr(request, "method", "GET"),  # a Request without one parsed a GET
            request.path,
            request.headers.get("Authorization"),
            request.headers.get("If-None-Match"),
        )
        out = self.site.route(req)
        if out.auth is not Auth.OPEN:
            addr = self._peer(connection)
            now = self.clock()
            if self.throttle.blocked(addr, now):
                return connection.respond(HTTPStatus.TOO_MANY_REQUESTS, "too many failed attempts: try again later\n")
            if out.auth is Auth.FAILED:
                self._refused(addr, now)
            else:
                self.throttle.succeeded(addr)
        if isinstance(out, NeedModel):
            out = await self._model_answer(out)
        return self._response(out)

    @staticmethod
    def _response(a: Answer) -> Response:
        status = HTTPStatus(a.status)
        headers = Headers([("Date", email.utils.formatdate(usegmt=True)), ("Connection", "close"), *a.headers])
        return Response(status.value, status.phrase, headers, a.body)

    async def _model_answer(self, need: NeedModel) -> Answer:
        h = need.model_hash
        glb = self.models.get(h)
        if glb is not None:
            return self.site.model(need, glb)
        fut = self._fetching.get(h)
        if fut is None:
            fut = self._fetch(h)
        try:
            got = await asyncio.wait_for(asyncio.shield(fut), self.config.model_timeout_s)
        except TimeoutError:
            self.model_timeouts += 1
            return self.site.model_timeout(need)
        if got.error:
            return self.site.model_unusable(need, got.error)
        return self.site.model(need, got.glb)

    def _fetch(self, model_hash: str) -> asyncio.Future[_Fetched]:
        """Ask the node for a model (once per hash while it is under way); the
        future completes, on the loop, with the GLB bytes (cached) or why not."""
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[_Fetched] = loop.create_future()
        self._fetching[model_hash] = fut
        self.model_fetches += 1

        def came(blob: ModelBlob | None) -> None:  # any thread
            with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
                loop.call_soon_threadsafe(self._came, model_hash, fut, blob)

        if self.fetch_model is None:
            came(None)
        else:
            self.fetch_model(model_hash, came)
        return fut

    def _came(self, model_hash: str, fut: asyncio.Future[_Fetched], blob: ModelBlob | None) -> None:
        if blob is None:
            self._settle(model_hash, fut, _Fetched(None))
            return
        task = asyncio.ensure_future(self._convert(model_hash, fut, blob))
        self._converting.add(task)  # kept until done (the loop holds tasks weakly)
        task.add_done_callback(self._converting.discard)

    async def _convert(self, model_hash: str, fut: asyncio.Future[_Fetched], blob: ModelBlob) -> None:
        """Check and convert off the loop (hashing and meshes take milliseconds)."""
        loop = asyncio.get_running_loop()
        try:
            glb = await loop.run_in_executor(None, as_glb, model_hash, blob.format, blob.data)
        except ModelError as err:
            log.warning("model %s: not served: %s", model_hash[:12], err)
            self._settle(model_hash, fut, _Fetched(None, str(err)))
            return
        self.models.put(model_hash, glb)
        self._settle(model_hash, fut, _Fetched(glb))

    def _settle(self, model_hash: str, fut: asyncio.Future[_Fetched], got: _Fetched) -> None:
        if self._fetching.get(model_hash) is fut:
            del self._fetching[model_hash]
        if not fut.done():
            fut.set_result(got)

    def _call(self, fn: HubCall) -> None:
        try:
            fn(self.hub, self.clock())
        finally:
            self._flush()

    def _flush_received(self) -> None:
        """After a client's message: flush at once when the gateway was quiet
        (a headset's move goes on to zenoh in this turn of the loop, not the
        next), else at the end of this turn, with whatever else arrives in it
        (under load the node takes a burst of events at a time, not each on
        its own: that hand-over costs about 12 us)."""
        if self._flush_scheduled:
            return
        if time.perf_counter() - self._last_flush >= self.config.coalesce_s or self.loop is None:
            self._flush()
        else:
            self._flush_scheduled = True
            self.loop.call_soon(self._flush)

    def _flush(self) -> None:
        """Hand the hub's events to the node and wake the writers with
        something to send. After a hub call (what the node sent, a tick) it
        runs at once: what came from zenoh is on its way to the client in
        this turn of the loop."""
        self._flush_scheduled = False
        self._last_flush = time.perf_counter()
        for cid, why in self.hub.take_dropped(self.clock()):
            conn = self._conns.get(cid)
            if conn is not None:
                self.behind_closed += 1
                log.warning("closing the connection of %s: %s", conn.client.peer, why)
                task = asyncio.ensure_future(conn.ws.close(1008, why[:120]))
                self._closing.add(task)  # kept until done (the loop holds tasks weakly)
                task.add_done_callback(self._closing.discard)
        ev = self.hub.take_events()
        if ev:
            self.on_events(ev)
        for cid in self.hub.take_ready():
            conn = self._conns.get(cid)
            if conn is not None:
                conn.wake.set()

    async def _ticker(self) -> None:
        next_watch = 0.0
        while True:
            await asyncio.sleep(self.config.tick_s)
            if self.hub.next_deadline() is not None:
                self._call(lambda hub, now: hub.tick(now))
            now = self.clock()
            if self.config.write_timeout_s > 0 and now >= next_watch:
                next_watch = now + min(0.25, self.config.write_timeout_s / 4)
                self._watch_writes(now)

    def _watch_writes(self, now: float) -> None:
        """The write-progress timeout: drop a connection whose writer has
        waited ``write_timeout_s`` for one send to drain (a send returns once
        the transport's buffer is below its low-water mark: that is progress)."""
        for conn in list(self._conns.values()):
            since = conn.sending_since
            if since is None or now - since < self.config.write_timeout_s:
                continue
            transport = conn.ws.transport
            stuck = transport.get_write_buffer_size() if transport is not None else 0
            self.write_timeouts += 1
            log.warning(
                "dropping the connection of %s: nothing written for %.1f s (%d bytes stuck in its send buffer)",
                conn.client.peer,
                now - since,
                stuck,
            )
            conn.sending_since = None
            if transport is not None:
                transport.abort()  # no closing handshake: it could not pass the full buffer either

    async def _handler(self, ws: ServerConnection) -> None:
        peer = str(ws.remote_address)
        client = self.hub.open_client(peer)
        if ws.request is not None:
            client.binding = binding_of(ws.request.path)
            if self.config.tokens:
                tok = matching_token(ws.request.path, ws.request.headers.get("Authorization"), self.config.tokens)
                client.humans = dict(self.config.token_humans).get(tok or "")
                client.binding = dict(self.config.token_bindings).get(tok or "", client.binding)
        conn = _Conn(ws, client)
        self._conns[client.id] = conn
        writer = asyncio.create_task(self._writer(conn))
        try:
            async for message in ws:
                now = self.clock()
                if isinstance(message, str):
                    client.receive_text(message, now)
                else:
                    client.receive_binary(bytes(message), now)
                self._flush_received()
        except ConnectionClosed:
            pass
        finally:
            writer.cancel()
            self._conns.pop(client.id, None)
            client.close(self.clock())
            self._flush()

    async def _writer(self, conn: _Conn) -> None:
        ws, client = conn.ws, conn.client
        batch = self.config.write_batch_bytes
        try:
            while True:
                await conn.wake.wait()
                conn.wake.clear()
                items = client.data_to_send(batch)
                try:
                    if self._batched and len(items) > 1:
                        conn.sending_since = self.clock()
                        await self._send_batch(ws, items)
                    else:
                        for item in items:
                            conn.sending_since = self.clock()
                            await ws.send(item)
                finally:
                    conn.sending_since = None
                if client.has_data():  # a batch at a time: the rest waits, counted, in the outbox
                    conn.wake.set()
        except ConnectionClosed:
            pass

    async def _send_batch(self, ws: ServerConnection, items: list[str | bytes]) -> None:
        """Many frames under one send context (one flow-control wait), as
        websockets' own ``send`` does for one; the frames are the same."""
        async with ws.send_context():
            for item in items:
                if isinstance(item, str):
                    ws.protocol.send_text(item.encode())
                else:
                    ws.protocol.send_binary(item)

    def stats(self) -> dict[str, Any]:
        return {
            "connections": len(self._conns),
            "refused": self.refused,
            "auth_throttled": self.throttle.throttled,
            "write_timeouts": self.write_timeouts,
            "behind_closed": self.behind_closed,
            "http_requests": self.http_requests,
            "model_fetches": self.model_fetches,
            "model_timeouts": self.model_timeouts,
            "models_cached": len(self.models),
            "models_cached_bytes": self.models.bytes,
        }


def gateway_server(
    p: GatewayParams,
    workspace: str,
    hub: Hub,
    clock: Callable[[], float],
    on_events: EventSink,
    fetch_model: ModelFetcher,
) -> WebSocketServer:
    """The server of a gateway node's ``params`` (its files checked first):
    the shared ``tokens`` and each headset's own, which speaks for its human
    only, in that headset's time binding; the app, its ``config.json`` and
    the room over HTTP."""
    check_files(p)
    own = headset_tokens(p)
    times = {h.human_id: h.time for h in p.headsets}
    cfg = ServerConfig(
        host=p.host,
        port=p.port,
        ping_interval_s=p.ping_interval_s,
        ping_timeout_s=p.ping_timeout_s,
        max_message_bytes=p.max_message_bytes,
        write_timeout_s=p.write_timeout_s,
        tokens=(*p.tokens, *own),
        token_humans=tuple((tok, frozenset([hid])) for tok, hid in own.items()),
        # each token's time binding, tokens from tokens_file too
        token_bindings=tuple((tok, times[hid]) for tok, hid in own.items()),
        tls_cert=p.tls_cert,
        tls_key=p.tls_key,
        compression=p.compression,
        model_timeout_s=p.model_timeout_s,
        model_cache_bytes=p.model_cache_bytes,
    )
    site = Site(
        workspace,
        headsets=tuple(h.human_id for h in p.headsets),
        tokens=cfg.tokens,
        token_humans=cfg.token_humans,
        reach_m=p.reach_m,
        colours=dict(p.colours),
        files=folder_reader(Path(p.app_dir)) if p.app_dir else package_reader(),
        room=room_view(p),
    )
    return WebSocketServer(hub, cfg, clock, on_events, site, fetch_model)
