"""Trace points for ``tools/bench/trace_move.py``, loaded by the node processes
it starts (this folder first on their PYTHONPATH) when ``SARW_TRACE`` names a
file prefix: each process appends ``<perf_counter_ns> <point> <key or -> <thread>``
lines to ``<prefix>.<pid>``. It wraps a few of sarw-edge's functions by name:
a point whose function was renamed is written as ``patch-failed`` and the
tool says which."""

from __future__ import annotations

import functools
import os
import threading
import time
from typing import Any

_PREFIX = os.environ.get("SARW_TRACE")


def _install(prefix: str) -> None:
    out = open(f"{prefix}.{os.getpid()}", "w", buffering=1)  # noqa: SIM115 - open for the process's life
    clock = time.perf_counter_ns

    def point(name: str, key: str = "-") -> None:
        out.write(f"{clock()} {name} {key or '-'} {threading.current_thread().name}\n")

    def wrap(owner: Any, attr: str, name: str, keyed: bool = False) -> None:
        fn = getattr(owner, attr, None)
        if fn is None:
            point("patch-failed", f"{getattr(owner, '__name__', owner)}.{attr}")
            return

        @functools.wraps(fn)
        def traced(*args: Any, **kwargs: Any) -> Any:
            point(name, str(args[1]) if keyed else "-")
            return fn(*args, **kwargs)

        setattr(owner, attr, traced)

    import websockets.asyncio.connection as ws_connection

    import sarw_edge.bus.zenoh_bus as zenoh_bus
    import sarw_edge.gateway.server as server
    import sarw_edge.gateway.session as session
    import sarw_edge.kinds.gateway as gateway

    decode_sample = zenoh_bus.decode_sample

    def traced_decode(key: str, *args: Any, **kwargs: Any) -> Any:
        point("received", key)
        return decode_sample(key, *args, **kwargs)

    zenoh_bus.decode_sample = traced_decode  # type: ignore[assignment]
    publish_bytes = zenoh_bus.ZenohBus.publish_bytes

    def traced_publish(self: Any, key: str, *args: Any, **kwargs: Any) -> None:
        point("put", key)
        try:
            publish_bytes(self, key, *args, **kwargs)
        finally:
            point("put-done", key)

    zenoh_bus.ZenohBus.publish_bytes = traced_publish  # type: ignore[method-assign]
    wrap(ws_connection.Connection, "data_received", "socket-read")
    wrap(session.ClientSession, "receive_text", "client-message")
    wrap(gateway.Gateway, "_drain_events", "node-handler")
    wrap(gateway.Gateway, "on_states", "states-handler")
    wrap(gateway.Gateway, "_flush_out", "to-hub")
    wrap(server.WebSocketServer, "_call", "hub-call")
    wrap(server.WebSocketServer, "_flush", "hub-flush")
    send = ws_connection.Connection.send

    async def traced_send(self: Any, *args: Any, **kwargs: Any) -> None:
        point("socket-send")
        await send(self, *args, **kwargs)

    ws_connection.Connection.send = traced_send  # type: ignore[method-assign]


if _PREFIX:
    _install(_PREFIX)
