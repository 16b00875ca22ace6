"""Per-connection state of the rosbridge core: the bounded outbox, the
client's subscriptions (with throttling) and what it advertised.

A :class:`ClientSession` is what an adapter holds for one WebSocket: it feeds
``receive_text`` / ``receive_binary`` with what arrived and sends what
``data_to_send`` returns (``str`` as text frames, ``bytes`` as binary
frames). All routing happens in the :class:`~sarw_edge.gateway.hub.Hub`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from sarw_edge.gateway.ops import Compression, Id, Level, Subscribe
from sarw_edge.gateway.payload import Reassembler

if TYPE_CHECKING:
    from sarw_edge.gateway.hub import Hub

Outgoing = str | bytes


class _Entry:
    """One message waiting in an outbox: its frames (several when fragmented)
    and the subscription it is for; ``frames`` is emptied when it is dropped."""

    __slots__ = ("frames", "sub")

    def __init__(self, frames: list[Outgoing], sub: Subscription | None) -> None:
        self.frames = frames
        self.sub = sub


@dataclass
class Delivery:
    """One message on a topic, encoded lazily and at most once per form, so
    that a message to many subscribers costs one encoding."""

    topic: str
    msg_json: str
    msg: dict[str, Any] | None = None
    _text: str | None = None
    _cbor: bytes | None = None

    def text(self) -> str:
        if self._text is None:
            from sarw_edge.gateway.payload import publish_text

            self._text = publish_text(self.topic, self.msg_json)
        return self._text

    def as_dict(self) -> dict[str, Any]:
        if self.msg is None:
            import json

            self.msg = json.loads(self.msg_json)
        return self.msg

    def cbor(self) -> bytes:
        if self._cbor is None:
            from sarw_edge.gateway.payload import cbor_dumps

            self._cbor = cbor_dumps({"op": "publish", "topic": self.topic, "msg": self.as_dict()})
        return self._cbor


@dataclass
class Subscription:
    """A client's subscription to one topic: every ``subscribe`` id it sent,
    merged as the reference server does (smallest throttle, largest queue)."""

    topic: str
    options: dict[Id, Subscribe] = field(default_factory=dict)
    throttle_s: float = 0.0
    queue_length: int = 0
    fragment_size: int = 0
    compression: Compression = Compression.NONE
    type: str = ""
    last_sent: float = -math.inf
    pending: deque[Delivery] = field(default_factory=deque)
    #: this subscription's messages waiting in the client's outbox, oldest first
    queued: deque[_Entry] = field(default_factory=deque)

    def merge(self) -> None:
        opts = list(self.options.values())
        self.throttle_s = min(o.throttle_rate for o in opts) / 1000.0
        self.queue_length = max(o.queue_length for o in opts)
        frags = [o.fragment_size for o in opts if o.fragment_size > 0]
        self.fragment_size = min(frags) if frags else 0
        self.compression = opts[-1].compression
        self.type = next((o.type for o in reversed(opts) if o.type), "")
        if self.queue_length > 0:
            self.pending = deque(self.pending, maxlen=self.queue_length)
        else:
            self.pending = deque()

    def offer(self, d: Delivery, now: float) -> bool:
        """Whether ``d`` goes out now; otherwise it is queued (newest kept)
        or dropped by the throttle."""
        if self.throttle_s <= 0.0 or now - self.last_sent >= self.throttle_s:
            self.last_sent = now
            return True
        if self.queue_length > 0:
            self.pending.append(d)
        return False

    def due(self) -> float | None:
        return self.last_sent + self.throttle_s if self.pending else None


class ClientSession:
    """One rosbridge client. Create it with :meth:`Hub.open_client`, which
    passes ``on_ready(client_id)``: called whenever something is queued, so the
    hub knows whose outbox to flush without looking into sessions."""

    def __init__(
        self, hub: Hub, client_id: int, queue_limit: int, max_message_bytes: int, on_ready: Callable[[int], None]
    ) -> None:
        self.hub = hub
        self.id = client_id
        self._on_ready = on_ready
        self.outbox: deque[_Entry] = deque(maxlen=max(1, queue_limit))
        #: messages dropped because the outbox was full (oldest first), or
        #: because a subscription's ``queue_length`` was (the reference
        #: server's per-subscription queue: ROS# asks for 1, the newest only)
        self.dropped = 0
        self.sent = 0
        self.received = 0
        self.level = Level.NONE
        self.subs: dict[str, Subscription] = {}
        self.advertised: dict[str, str] = {}
        self.latching: set[str] = set()
        self.services: set[str] = set()
        #: service calls of this client waiting for an answer
        self.pending_calls = 0
        self.reassembler = Reassembler(max_message_bytes)
        self.closed = False
        #: a label the adapter may set (peer address), for logs
        self.peer = ""
        #: the human ids whose mapped topics this client may publish on (None: any),
        #: set by the adapter from the token the client authenticated with
        self.humans: frozenset[str] | None = None

    # ------------------------------------------------------------------ adapter side

    def receive_text(self, text: str, now: float) -> None:
        self.hub.receive(self, text, now)

    def receive_binary(self, data: bytes, now: float) -> None:
        self.hub.receive(self, data, now)

    def data_to_send(self) -> list[Outgoing]:
        """Every frame queued for this client, oldest first (and the queue emptied)."""
        out: list[Outgoing] = []
        for e in self.outbox:
            if e.frames:
                out.extend(e.frames)
                if e.sub is not None:
                    e.sub.queued.popleft()
        self.outbox.clear()
        self.sent += len(out)
        return out

    def close(self, now: float) -> None:
        self.hub.close_client(self, now)

    # ------------------------------------------------------------------ hub side

    def push(self, item: Outgoing) -> None:
        self._push(_Entry([item], None))

    def _push(self, e: _Entry) -> None:
        if len(self.outbox) == self.outbox.maxlen:
            old = self.outbox[0]  # about to fall off the left
            if old.frames:
                self.dropped += 1
                if old.sub is not None:
                    old.sub.queued.popleft()
        self.outbox.append(e)
        self._on_ready(self.id)

    def push_delivery(self, sub: Subscription, d: Delivery) -> None:
        if sub.compression is Compression.CBOR and self.hub.cbor:
            frames: list[Outgoing] = [d.cbor()]
        else:
            text = d.text()
            if sub.fragment_size and len(text) > sub.fragment_size:
                frames = list(self.hub.fragment(text, sub.fragment_size))
            else:
                frames = [text]
        e = _Entry(frames, sub)
        if sub.queue_length > 0 and len(sub.queued) >= sub.queue_length:
            sub.queued.popleft().frames = []  # the oldest of this topic gives way
            self.dropped += 1
        sub.queued.append(e)
        self._push(e)
