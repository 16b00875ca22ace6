"""Per-connection state of the rosbridge core: the bounded outbox, the
client's subscriptions (with throttling) and what it advertised.

A :class:`ClientSession` is what an adapter holds for one WebSocket: it feeds
``receive_text`` / ``receive_binary`` with what arrived and sends what
``data_to_send`` returns (``str`` as text frames, ``bytes`` as binary
frames). All routing happens in the :class:`~sarw_edge.gateway.hub.Hub`.

Memory is bounded in bytes (every frame is ASCII JSON or CBOR, so its length
is its size): a :class:`QueueBudget`, shared by every session of a hub,
counts the bytes waiting in all outboxes. An outbox keeps at most
``queue_limit`` messages (the oldest dropped, counted in ``dropped``); a
client whose outbox grows past ``client_bytes`` has fallen behind, and so
has the client with the most bytes waiting when all outboxes together pass
``total_bytes``: the session is marked ``behind`` (with the reason), its
outbox emptied at once, and the hub closes it (:meth:`Hub.take_dropped`).
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from sarw_edge.gateway.ops import Compression, Id, Level, Subscribe
from sarw_edge.gateway.payload import Reassembler, cbor_dumps, dumps, publish_text
from sarw_edge.gateway.rosmsg import TimeStyle
from sarw_edge.gateway.rostypes import Fill, Types

if TYPE_CHECKING:
    from sarw_edge.gateway.hub import Hub

Outgoing = str | bytes


class _Entry:
    """One message waiting in an outbox: its frames (several when fragmented),
    their size in bytes, and the subscription it is for; ``frames`` is
    emptied when it is dropped."""

    __slots__ = ("frames", "size", "sub")

    def __init__(self, frames: list[Outgoing], sub: Subscription | None) -> None:
        self.frames = frames
        self.size = len(frames[0]) if len(frames) == 1 else sum(map(len, frames))
        self.sub = sub


@dataclass
class QueueBudget:
    """The bytes waiting in every outbox of one hub, and their bounds."""

    client_bytes: int = 16 * 1024 * 1024
    total_bytes: int = 128 * 1024 * 1024
    queued: int = 0


class Delivery:
    """One message on a topic, encoded lazily and at most once per form, so
    that a message to many subscribers costs one encoding.

    ``msg_json`` is in the form of ``binding`` (the publisher's); a message
    of a known type (``type_name``, in ``types``) is rendered once for the
    subscribers bound the other way (ROS 1 or ROS 2 stamps and headers).
    A plain class with slots: one is made per message on the hot path."""

    __slots__ = ("_forms", "_text", "binding", "msg", "msg_json", "topic", "type_name", "types")

    def __init__(
        self,
        topic: str,
        msg_json: str,
        msg: dict[str, Any] | None = None,
        binding: TimeStyle = TimeStyle.ROS1,
        type_name: str = "",
        types: Types | None = None,
    ) -> None:
        self.topic = topic
        self.msg_json = msg_json
        self.msg = msg
        self.binding = binding
        self.type_name = type_name
        self.types = types
        self._text: str | None = None
        #: every other form made: (binding or None, "text" / "cbor") -> frame
        self._forms: dict[tuple[TimeStyle | None, str], str | bytes] | None = None

    def _render(self, binding: TimeStyle) -> Fill | None:
        if binding is self.binding or self.types is None or not self.type_name:
            return None
        return self.types.renderer(self.type_name, binding)

    def text(self, binding: TimeStyle = TimeStyle.ROS1) -> str:
        render = self._render(binding)
        if render is None:
            if self._text is None:
                self._text = publish_text(self.topic, self.msg_json)
            return self._text
        forms = self._forms if self._forms is not None else {}
        self._forms = forms
        t = forms.get((binding, "text"))
        if t is None:
            t = forms[(binding, "text")] = publish_text(self.topic, dumps(render(self.as_dict())))
        assert isinstance(t, str)
        return t

    def as_dict(self) -> dict[str, Any]:
        if self.msg is None:
            self.msg = json.loads(self.msg_json)
        return self.msg

    def cbor(self, binding: TimeStyle = TimeStyle.ROS1) -> bytes:
        render = self._render(binding)
        forms = self._forms if self._forms is not None else {}
        self._forms = forms
        key = (binding if render is not None else None, "cbor")
        b = forms.get(key)
        if b is None:
            msg = self.as_dict() if render is None else render(self.as_dict())
            b = forms[key] = cbor_dumps({"op": "publish", "topic": self.topic, "msg": msg})
        assert isinstance(b, bytes)
        return b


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
        self,
        hub: Hub,
        client_id: int,
        queue_limit: int,
        max_message_bytes: int,
        on_ready: Callable[[int], None],
        budget: QueueBudget | None = None,
        on_behind: Callable[[ClientSession], None] | None = None,
    ) -> None:
        self.hub = hub
        self.id = client_id
        self._on_ready = on_ready
        self.budget = budget or QueueBudget()
        self._on_behind = on_behind or (lambda c: None)
        self.outbox: deque[_Entry] = deque(maxlen=max(1, queue_limit))
        #: bytes of the frames waiting in ``outbox``
        self.queued_bytes = 0
        #: why this client is being dropped ("" while it keeps up)
        self.behind = ""
        #: how this client's messages are checked and rendered: ROS 1 (stamps
        #: {secs, nsecs}, Header.seq) or ROS 2; the adapter sets it
        self.binding = TimeStyle.ROS1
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

    def data_to_send(self, max_bytes: int = 0) -> list[Outgoing]:
        """The frames queued for this client, oldest first, taken off the
        queue: every one, or (``max_bytes`` > 0) whole messages up to about
        that many bytes, at least one; :meth:`has_data` says whether more wait.
        An adapter that takes a bounded batch at a time keeps what it has not
        written counted here, not hidden in its transport's buffer."""
        out: list[Outgoing] = []
        n = 0
        box = self.outbox
        while box:
            e = box[0]
            if max_bytes and out and n + e.size > max_bytes:
                break
            box.popleft()
            if e.frames:
                out.extend(e.frames)
                n += e.size
                if e.sub is not None:
                    e.sub.queued.popleft()
        self._unqueue(n)
        self.sent += len(out)
        return out

    def has_data(self) -> bool:
        return any(e.frames for e in self.outbox)

    def _unqueue(self, n: int) -> None:
        self.queued_bytes -= n
        self.budget.queued -= n

    def close(self, now: float) -> None:
        self.hub.close_client(self, now)

    # ------------------------------------------------------------------ hub side

    def push(self, item: Outgoing) -> None:
        self._push(_Entry([item], None))

    def _push(self, e: _Entry) -> None:
        if self.behind or self.closed:
            return  # being dropped: nothing more is queued
        if len(self.outbox) == self.outbox.maxlen:
            old = self.outbox[0]  # about to fall off the left
            if old.frames:
                self._drop_entry(old)
                if old.sub is not None:
                    old.sub.queued.popleft()
        self.outbox.append(e)
        self.queued_bytes += e.size
        b = self.budget
        b.queued += e.size
        if self.queued_bytes > b.client_bytes:
            self.fall_behind(f"fell behind: {self.queued_bytes} bytes queued, over the limit of {b.client_bytes}")
        elif b.queued > b.total_bytes:
            self._on_behind(self)  # the hub picks whom to drop
        self._on_ready(self.id)

    def _drop_entry(self, e: _Entry) -> None:
        self.dropped += 1
        self._unqueue(e.size)
        e.frames = []

    def fall_behind(self, reason: str) -> None:
        """Give up on this client: its outbox is emptied now and the hub
        closes it with ``reason`` (see :meth:`Hub.take_dropped`)."""
        if self.behind:
            return
        self.behind = reason
        self.discard()
        self._on_behind(self)

    def discard(self) -> None:
        """Empty the outbox unsent (a client that is going away)."""
        for e in self.outbox:
            if e.frames:
                self._unqueue(e.size)
                e.frames = []
        self.outbox.clear()
        for sub in self.subs.values():
            sub.queued.clear()

    def push_delivery(self, sub: Subscription, d: Delivery) -> None:
        if sub.compression is Compression.CBOR and self.hub.cbor:
            frames: list[Outgoing] = [d.cbor(self.binding)]
        else:
            text = d.text(self.binding)
            if sub.fragment_size and len(text) > sub.fragment_size:
                frames = list(self.hub.fragment(text, sub.fragment_size))
            else:
                frames = [text]
        e = _Entry(frames, sub)
        if sub.queue_length > 0 and len(sub.queued) >= sub.queue_length:
            self._drop_entry(sub.queued.popleft())  # the oldest of this topic gives way
        sub.queued.append(e)
        self._push(e)
