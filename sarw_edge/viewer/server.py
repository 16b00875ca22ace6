"""The live Foxglove WebSocket server: the derived channels of the scene view,
served with ``foxglove-sdk`` (the I/O adapter; :mod:`sarw_edge.viewer.render`
makes the messages).

Each derived topic becomes a channel (JSON encoding, the well-known schema's
JSON Schema) the first time it has a message. A client that subscribes to a
channel gets the topic's latest message at once (every derived message is
the topic's whole state, so a late viewer sees the scene, not a blank), then
every new one. The server keeps its own context, so two servers in one
process do not share channels.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

import foxglove
from foxglove import Channel, Schema
from foxglove.websocket import ServerListener

from sarw_edge.errors import ConfigError
from sarw_edge.sceneview import Output
from sarw_edge.viewer import schemas
from sarw_edge.viewer.render import encode, render

log = logging.getLogger("sarw_edge.viewer")


class _Listener(ServerListener):
    """foxglove-sdk's server listener: resend a topic's latest message to a new subscriber."""

    def __init__(self, server: FoxgloveServer) -> None:
        self.server = server

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.server.subscribed += 1
        self.server._resend(str(channel.topic))

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        return None


class FoxgloveServer:
    """A Foxglove WebSocket server on ``host:port`` (port 0: any free one)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, name: str = "sarw-edge") -> None:
        self.context = foxglove.Context()
        self.channels: dict[str, Channel] = {}
        self.latest: dict[str, tuple[bytes, int]] = {}
        self.subscribed = 0
        self.sent = 0
        self._lock = threading.Lock()
        try:
            self.server = foxglove.start_server(
                name=name, host=host, port=port, context=self.context, server_listener=_Listener(self)
            )
        except Exception as err:  # the sdk raises its own error for a busy port or a bad host
            raise ConfigError(f"view: cannot listen on {host}:{port}: {err}", field="port") from err
        self.host = host

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def _channel(self, topic: str, schema_name: str) -> Channel:
        ch = self.channels.get(topic)
        if ch is None:
            ch = Channel(
                topic,
                schema=Schema(
                    name=schema_name, encoding=schemas.SCHEMA_ENCODING, data=schemas.schema_bytes(schema_name)
                ),
                message_encoding=schemas.MESSAGE_ENCODING,
                context=self.context,
            )
            self.channels[topic] = ch
        return ch

    def publish(self, out: Output, log_ns: int) -> None:
        """Send one scene-view output to every subscriber of its topic."""
        schema_name, msg = render(out)
        data = encode(msg)
        with self._lock:
            ch = self._channel(out.topic, schema_name)
            if schema_name != "foxglove.Log":
                self.latest[out.topic] = (data, log_ns)
        ch.log(data, log_time=log_ns)
        self.sent += 1

    def _resend(self, topic: str) -> None:
        with self._lock:
            got = self.latest.get(topic)
            ch = self.channels.get(topic)
        if got is not None and ch is not None:
            ch.log(got[0], log_time=got[1])

    def stop(self) -> None:
        for ch in self.channels.values():
            ch.close()
        self.server.stop()
