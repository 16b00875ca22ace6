"""What the gateway's routing (:mod:`sarw_edge.gateway.routing`) asks its node
to do, as values (sans I/O), and the keys and headers of what it sends.

The node carries each effect out in order: a frame to publish on zenoh
(:class:`Publish`), a query whose replies go back to the routing
(:class:`Request`), a message for the hub's subscribers, gathered with the
rest of the inbox's burst (:class:`Deliver`), a call on the hub's thread
(:class:`ToHub`), an unmapped publication to pass through zenoh
(:class:`PassOn`), a connection's liveliness token to declare or undeclare
(:class:`Live`, :class:`Gone`), an input refused (:class:`Rejected`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sarw_edge.errors import SarwError
from sarw_edge.gateway.events import ClientPublished
from sarw_edge.gateway.hub import HubCall
from sarw_edge.gateway.rosmsg import TimeStyle
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame, Header

Replies = list[tuple[str, Frame]]


@dataclass(frozen=True)
class Publish:
    key: str
    frame: Frame


@dataclass(frozen=True)
class Request:
    """A query; its replies, with the time they came, go to ``then``, whose
    effects the node carries out in turn."""

    key: str
    frame: Frame | None
    then: Callable[[Replies, float], list[Effect]]
    timeout: float = 2.0


@dataclass(frozen=True)
class Deliver:
    """A message to the hub's subscribers of ``topic`` (one hand-over per burst)."""

    topic: str
    msg_json: str
    msg: dict[str, Any] | None = None
    type_name: str = ""
    binding: TimeStyle = TimeStyle.ROS1


@dataclass(frozen=True)
class ToHub:
    """``call(hub, now)`` on the hub's thread, at once."""

    call: HubCall


@dataclass(frozen=True)
class PassOn:
    """A publication on an unmapped topic: to other gateways (pass-through)."""

    ev: ClientPublished


@dataclass(frozen=True)
class Live:
    """Declare connection ``client``'s liveliness token ``key`` (its claims' token)."""

    client: int
    key: str


@dataclass(frozen=True)
class Gone:
    """Connection ``client`` closed: undeclare its token."""

    client: int


@dataclass(frozen=True)
class Rejected:
    """An input refused, counted per cause under ``source``; told to ``client``
    (as ``status``, to a client that asked) unless ``None``."""

    source: str
    err: SarwError
    client: int | None = None


Effect = Publish | Request | Deliver | ToHub | PassOn | Live | Gone | Rejected


class Stamps:
    """Keys of the workspace (cached: building a key checks every id, and the
    hot paths repeat the same few) and headers with this node's source and a
    sequence number per stream."""

    def __init__(self, workspace: str, source: str) -> None:
        self.workspace = workspace
        self.source = source
        self._keys: dict[tuple[str, ...], str] = {}
        self._seq: dict[str, int] = {}

    def key(self, stream: str, **ids: str) -> str:
        ck = (stream, *ids.values())
        k = self._keys.get(ck)
        if k is None:
            if len(self._keys) >= 10_000:
                self._keys.clear()
            k = self._keys[ck] = keys.key(self.workspace, stream, **ids)
        return k

    def header(self, stamp: float, frame_id: str = "map", stream: str = "") -> Header:
        n = self._seq[stream] = self._seq.get(stream, 0) + 1
        return Header(stamp=stamp, frame_id=frame_id, source=self.source, seq=n)
