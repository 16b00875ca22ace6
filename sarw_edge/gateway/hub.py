"""The sans-I/O rosbridge v2 server core: topics, subscriptions, services.

No sockets, no asyncio, no clock: an adapter (``server.py``, or a test) feeds
what clients send and the time, and collects

* per client, the frames to send (:meth:`ClientSession.data_to_send`; the
  ids of clients with something new are in :meth:`Hub.take_ready`);
* for the rest of the gateway, :class:`Event` values (:meth:`Hub.take_events`):
  a client published on a topic the workspace cares about, subscribed, called
  a workspace service, sent something wrong, went away.

The reference server's behaviour that clients rely on holds (rosbridge_suite
as roslibpy and ROS# meet it; tests/gateway/ checks it with roslibpy): a client subscribed to a topic it
publishes gets its own messages; outgoing ``publish`` carries only op, topic
and msg; a service a client advertised is called with id
``service_request:<service>:<n>`` and its ``service_response`` is routed to the
caller; a failed ``call_service`` is answered with ``result: false`` and the
error text as ``values``; errors are otherwise only reported as ``status`` to
a client that asked for them with ``set_level``.

Services between gateways (``relay_services``): a service advertised here is
reported as :class:`ServiceAdvertised` (and :class:`ServiceUnadvertised` when
its last provider here went away), so that the gateway offers it on zenoh; a
call of a service nobody here offers becomes :class:`RemoteServiceRequested`
(answer with :meth:`Hub.reply_service`); a call coming from another gateway
enters with :meth:`Hub.call_from_remote` and its answer leaves as
:class:`RemoteServiceAnswered`.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from typing import Any, assert_never

from sarw_edge.errors import SarwError
from sarw_edge.gateway import ops
from sarw_edge.gateway.events import (
    PASS_THROUGH,
    ClientClosed,
    ClientError,
    ClientPublished,
    ClientSubscribed,
    Event,
    RemoteServiceAnswered,
    RemoteServiceRequested,
    ServiceAdvertised,
    ServiceRequested,
    ServiceUnadvertised,
    TopicRule,
)
from sarw_edge.gateway.hub_services import Call, ServiceCalls
from sarw_edge.gateway.ops import Compression, Id, Level, canonical_type
from sarw_edge.gateway.payload import MAX_DEPTH, WireError, decode_binary, decode_text, dumps, fragments
from sarw_edge.gateway.rosmsg import TimeStyle
from sarw_edge.gateway.rostypes import Types
from sarw_edge.gateway.session import ClientSession, Delivery, QueueBudget, Subscription

#: work handed to the hub's thread: ``fn(hub, now)``
HubCall = Callable[["Hub", float], object]


class Hub(ServiceCalls):
    """All clients of one gateway.

    ``rule(topic)`` says how publications on a topic are routed (default: pass
    through); ``workspace_service(name)`` whether an unadvertised service is
    answered by the gateway itself; with ``relay_services`` a call of a
    service nobody here offers is handed to the gateway
    (:class:`RemoteServiceRequested`) instead of failing at once.
    """

    def __init__(
        self,
        *,
        queue_limit: int = 1000,
        max_message_bytes: int = 10_000_000,
        rule: Callable[[str], TopicRule] | None = None,
        workspace_service: Callable[[str], bool] | None = None,
        cbor: bool = True,
        rosapi: bool = True,
        max_per_client: int = 10_000,
        relay_services: bool = False,
        types: Types | None = None,
        client_queue_bytes: int = 16 * 1024 * 1024,
        total_queue_bytes: int = 128 * 1024 * 1024,
        max_depth: int = MAX_DEPTH,
    ) -> None:
        self.relay_services = relay_services
        #: the message types known (None: every message passes as it came)
        self.types = types
        #: bytes waiting in the clients' outboxes, and their bounds
        self.budget = QueueBudget(client_queue_bytes, total_queue_bytes)
        self.max_depth = max_depth
        #: bound on each client's subscriptions, advertisements and pending calls
        self.max_per_client = max_per_client
        self.rosapi = rosapi
        #: topics the workspace serves (mapped topics), reported by ``/rosapi/topics``
        self.known_topics: dict[str, str] = {}
        #: services the workspace answers, reported by ``/rosapi/services``
        self.known_services: list[str] = []
        self.queue_limit = queue_limit
        self.max_message_bytes = max_message_bytes
        self._rule_fn = rule or (lambda topic: PASS_THROUGH)
        self._rules: dict[str, TopicRule] = {}
        self._workspace_service = workspace_service or (lambda name: False)
        self.cbor = cbor
        self.clients: dict[int, ClientSession] = {}
        self.subscribers: dict[str, dict[int, Subscription]] = {}
        self.topic_types: dict[str, str] = {}
        self.latched: dict[str, tuple[int, Delivery]] = {}
        self.services: dict[str, tuple[int, str]] = {}
        self._calls: dict[str, Call] = {}
        self._ws_calls: dict[int, Call] = {}
        self._events: list[Event] = []
        self._ready: set[int] = set()
        #: clients that fell behind: id -> why, closed at the next take_dropped
        self._dropping: dict[int, str] = {}
        self._ids = itertools.count(1)
        self._call_ids = itertools.count(1)
        self._frag_ids = itertools.count(1)
        self.counters: dict[str, int] = {
            "received": 0,
            "published": 0,
            "delivered": 0,
            "throttled": 0,
            "errors": 0,
            "fell_behind": 0,
        }

    # ------------------------------------------------------------------ adapter side

    def open_client(self, peer: str = "") -> ClientSession:
        c = ClientSession(
            self,
            next(self._ids),
            self.queue_limit,
            self.max_message_bytes,
            self._mark_ready,
            self.budget,
            self._on_behind,
        )
        c.peer = peer
        self.clients[c.id] = c
        return c

    def _on_behind(self, c: ClientSession) -> None:
        """A session fell behind (``c.behind`` says why), or all outboxes
        together hold more than the total bound: then the client with the
        most bytes waiting is the one behind."""
        if c.behind:
            if c.id not in self._dropping:
                self._dropping[c.id] = c.behind
                self.counters["fell_behind"] += 1
            return
        worst = max(self.clients.values(), key=lambda x: x.queued_bytes)
        b = self.budget
        worst.fall_behind(f"fell behind: {worst.queued_bytes} bytes queued, all clients {b.queued} > {b.total_bytes}")

    def take_dropped(self, now: float) -> list[tuple[int, str]]:
        """Close the clients that fell behind; the adapter closes their
        connections with the reason (a WebSocket close reason)."""
        if not self._dropping:
            return []
        out, self._dropping = list(self._dropping.items()), {}
        for cid, _why in out:
            c = self.clients.get(cid)
            if c is not None:
                self.close_client(c, now)
        return out

    @property
    def queued_bytes(self) -> int:
        """Bytes waiting in every client's outbox."""
        return self.budget.queued

    def close_client(self, c: ClientSession, now: float) -> None:
        if c.closed:
            return
        c.closed = True
        for topic in list(c.subs):
            self._drop_sub(c, topic)
        for topic in list(c.advertised):
            self._unadvertise(c, topic)
        for name in list(c.services):
            self._unadvertise_service(c, name, "service provider disconnected")
        for rid, call in list(self._calls.items()):
            if call.caller == c.id:
                del self._calls[rid]
        for cid, call in list(self._ws_calls.items()):
            if call.caller == c.id:
                del self._ws_calls[cid]
        c.discard()  # what it had queued is never sent: its bytes are free
        self.clients.pop(c.id, None)
        self._ready.discard(c.id)
        self._events.append(ClientClosed(c.id))

    def take_events(self) -> list[Event]:
        ev, self._events = self._events, []
        return ev

    def _mark_ready(self, client_id: int) -> None:
        self._ready.add(client_id)  # (not a bound ``add``: take_ready swaps the set)

    def take_ready(self) -> set[int]:
        r, self._ready = self._ready, set()
        return r

    def dropped(self) -> int:
        # list() first: another thread (the node's, for health) may read while clients come and go
        return sum(c.dropped for c in list(self.clients.values()))

    def most_queued(self) -> int:
        """The most bytes waiting for one client."""
        return max((c.queued_bytes for c in list(self.clients.values())), default=0)

    # ------------------------------------------------------------------ input

    def receive(self, c: ClientSession, data: str | bytes, now: float) -> None:
        """A frame from ``c``: decode, then handle every op in it."""
        if c.closed:
            return
        c.received += 1
        self.counters["received"] += 1
        try:
            objs = decode_text(data, self.max_depth) if isinstance(data, str) else decode_binary(data, self.max_depth)
        except WireError as err:
            self._error(c, err, None)
            return
        for obj in objs:
            self._handle(c, obj, now)

    def _handle(self, c: ClientSession, obj: dict[str, Any], now: float) -> None:
        try:
            op = ops.parse_op(obj)
        except ops.OpError as err:
            oid = obj.get("id")
            self._error(c, err, oid if ops.valid_id(oid) else None)
            return
        try:
            self._dispatch(c, op, now)
        except SarwError as err:
            self._error(c, err, op.id)

    def _dispatch(self, c: ClientSession, op: ops.Op, now: float) -> None:
        match op:
            case ops.Publish():
                self._publish(c, op, now)
            case ops.Subscribe():
                self._subscribe(c, op, now)
            case ops.Unsubscribe():
                self._unsubscribe(c, op)
            case ops.Advertise():
                self._advertise(c, op)
            case ops.Unadvertise():
                self._unadvertise(c, op.topic)
            case ops.CallService():
                self._call_service(c, op, now)
            case ops.ServiceResponse():
                self._service_response(c, op)
            case ops.AdvertiseService():
                self._advertise_service(c, op)
            case ops.UnadvertiseService():
                if op.service in c.services:
                    self._unadvertise_service(c, op.service, f"service {op.service} unadvertised")
            case ops.Fragment():
                whole = c.reassembler.add(op.id, op.data, op.num, op.total)
                if whole is not None:
                    for obj in decode_text(whole, self.max_depth):
                        self._handle(c, obj, now)
            case ops.SetLevel():
                c.level = op.level
            case ops.Auth():
                pass  # authenticated at the handshake
            case _:
                assert_never(op)

    def _advertise(self, c: ClientSession, op: ops.Advertise) -> None:
        r = self.rule(op.topic)
        if r.types and canonical_type(op.type) not in r.types:
            raise self._wrong_type(op.topic, op.type, r)  # a mapped topic takes only its types
        if op.topic not in c.advertised and len(c.advertised) >= self.max_per_client:
            raise ops.OpError(f"field 'topic': at most {self.max_per_client} advertised per client", field="topic")
        c.advertised[op.topic] = op.type
        self.topic_types[op.topic] = op.type
        if op.latch:
            c.latching.add(op.topic)

    # ------------------------------------------------------------------ topics

    def rule(self, topic: str) -> TopicRule:
        r = self._rules.get(topic)
        if r is None:
            if len(self._rules) >= 100_000:  # clients may invent any number of topics
                self._rules.clear()
            r = self._rules[topic] = self._rule_fn(topic)
        return r

    def _publish(self, c: ClientSession, op: ops.Publish, now: float) -> None:
        self.counters["published"] += 1
        r = self.rule(op.topic)
        if r.human and c.humans is not None and r.human not in c.humans:
            raise ops.OpError(
                f"field 'topic': {op.topic} is {r.human}'s; this connection's token speaks for {sorted(c.humans)}",
                field="topic",
                cause="gateway:forbidden",
            )
        typ = c.advertised.get(op.topic) or r.type or self.topic_types.get(op.topic, "")
        if r.types and canonical_type(typ) not in r.types:
            raise self._wrong_type(op.topic, typ, r)
        msg = op.msg
        fill = self.types.filler(typ, c.binding) if self.types is not None and typ else None
        if fill is not None:
            msg = fill(msg)  # the reference's populate_instance: defaults filled, the rest checked
        msg_json = dumps(msg)
        d = Delivery(op.topic, msg_json, msg, c.binding, typ if fill is not None else "", self.types)
        if op.latch or op.topic in c.latching:
            self.latched[op.topic] = (c.id, d)
        if r.relay_local:
            self._deliver(d, now)
        if r.external:
            self._events.append(
                ClientPublished(c.id, op.topic, typ, msg, msg_json, c.binding, fill is not None, r.urgent)
            )

    @staticmethod
    def _wrong_type(topic: str, typ: str, r: TopicRule) -> ops.OpError:
        return ops.OpError(
            f"field 'type': {topic} takes {' or '.join(r.types)}, got {typ or 'no type'!r}",
            field="type",
            cause="gateway:wrong_type",
        )

    def publish(
        self,
        topic: str,
        msg_json: str,
        now: float,
        msg: dict[str, Any] | None = None,
        type_name: str = "",
        binding: TimeStyle = TimeStyle.ROS1,
    ) -> int:
        """A message from the workspace to every subscriber of ``topic``
        (``msg_json`` in ``binding``'s form; a known ``type_name`` is rendered
        for subscribers bound otherwise); returns how many clients took it
        (before throttling)."""
        subs = self.subscribers.get(topic)
        if not subs:
            return 0
        return self._deliver(Delivery(topic, msg_json, msg, binding, type_name, self.types), now)

    def send_to(self, client: int, topic: str, msg_json: str, now: float) -> bool:
        """A message to one subscriber only (the current state for a new one)."""
        c = self.clients.get(client)
        sub = c.subs.get(topic) if c is not None else None
        if c is None or sub is None:
            return False
        sub.last_sent = now
        c.push_delivery(sub, Delivery(topic, msg_json))
        self.counters["delivered"] += 1
        return True

    def has_subscribers(self, topic: str) -> bool:
        return bool(self.subscribers.get(topic))

    def _deliver(self, d: Delivery, now: float) -> int:
        subs = self.subscribers.get(d.topic)
        if not subs:
            return 0
        n = 0
        for cid, sub in subs.items():
            if sub.offer(d, now):
                self.clients[cid].push_delivery(sub, d)
                n += 1
            else:
                self.counters["throttled"] += 0 if sub.queue_length else 1
        self.counters["delivered"] += n
        return len(subs)

    def _subscribe(self, c: ClientSession, op: ops.Subscribe, now: float) -> None:
        if op.compression is Compression.CBOR and not self.cbor:
            self._status(c, Level.WARNING, "compression 'cbor' is turned off on this gateway; sending JSON", op.id)
        elif op.compression in (Compression.PNG, Compression.CBOR_RAW):
            self._status(c, Level.WARNING, f"compression {op.compression.value!r} not supported; sending JSON", op.id)
        sub = c.subs.get(op.topic)
        new = sub is None
        if sub is None:
            if len(c.subs) >= self.max_per_client:
                raise ops.OpError(
                    f"field 'topic': at most {self.max_per_client} subscriptions per client", field="topic"
                )
            sub = c.subs[op.topic] = Subscription(op.topic)
            self.subscribers.setdefault(op.topic, {})[c.id] = sub
        sub.options[op.id] = op
        sub.merge()
        if op.type:
            self.topic_types.setdefault(op.topic, op.type)
        if new:
            latched = self.latched.get(op.topic)
            if latched is not None:
                sub.last_sent = now
                c.push_delivery(sub, latched[1])
            self._events.append(ClientSubscribed(c.id, op.topic, op.type or self.topic_types.get(op.topic, "")))

    def _unsubscribe(self, c: ClientSession, op: ops.Unsubscribe) -> None:
        sub = c.subs.get(op.topic)
        if sub is None:
            return
        if op.id is not None and op.id in sub.options:
            del sub.options[op.id]
            if sub.options:
                sub.merge()
                return
        elif op.id is not None:
            return  # an id this client never subscribed with: nothing to do
        self._drop_sub(c, op.topic)

    def _drop_sub(self, c: ClientSession, topic: str) -> None:
        c.subs.pop(topic, None)
        subs = self.subscribers.get(topic)
        if subs is not None:
            subs.pop(c.id, None)
            if not subs:
                del self.subscribers[topic]

    def _unadvertise(self, c: ClientSession, topic: str) -> None:
        c.advertised.pop(topic, None)
        c.latching.discard(topic)
        latched = self.latched.get(topic)
        if latched is not None and latched[0] == c.id:
            del self.latched[topic]

    # ------------------------------------------------------------------ time

    def tick(self, now: float) -> None:
        """Send queued throttled messages that are due; time out service calls."""
        for sub_map in self.subscribers.values():
            for cid, sub in sub_map.items():
                if sub.pending and now - sub.last_sent >= sub.throttle_s:
                    sub.last_sent = now
                    self.clients[cid].push_delivery(sub, sub.pending.popleft())
                    self.counters["delivered"] += 1
        for table in (self._calls, self._ws_calls):
            for k, call in list(table.items()):
                if now >= call.deadline:
                    del table[k]  # type: ignore[arg-type]
                    self._respond(call, False, "Timeout exceeded")

    def next_deadline(self) -> float | None:
        """When :meth:`tick` next has something to do (``None``: nothing pending)."""
        t = min(
            itertools.chain(
                (d for s in self._all_subs() if (d := s.due()) is not None),
                (c.deadline for c in self._calls.values()),
                (c.deadline for c in self._ws_calls.values()),
            ),
            default=float("inf"),
        )
        return None if t == float("inf") else t

    def _all_subs(self) -> Iterator[Subscription]:
        for sub_map in self.subscribers.values():
            yield from sub_map.values()

    # ------------------------------------------------------------------ errors and status

    def fragment(self, text: str, size: int) -> list[str]:
        return fragments(text, size, f"fragment:{next(self._frag_ids)}")

    def report(self, client: int, err: SarwError) -> None:
        """What the gateway refused of a client's input after the hub took it
        (a pose it could not use), as ``status`` to a client that asked."""
        c = self.clients.get(client)
        if c is not None:
            self._status(c, Level.ERROR, str(err), None)

    def _error(self, c: ClientSession, err: SarwError, op_id: Id) -> None:
        self.counters["errors"] += 1
        self._events.append(ClientError(c.id, err))
        self._status(c, Level.ERROR, str(err), op_id)

    def _status(self, c: ClientSession, level: Level, text: str, op_id: Id) -> None:
        if c.level is Level.NONE or level > c.level:
            return
        st: dict[str, Any] = {"op": "status", "level": ops.LEVEL_NAMES[level], "msg": text}
        if op_id is not None:
            st["id"] = op_id
        c.push(dumps(st))


__all__ = [
    "PASS_THROUGH",
    "ClientClosed",
    "ClientError",
    "ClientPublished",
    "ClientSubscribed",
    "Event",
    "Hub",
    "HubCall",
    "RemoteServiceAnswered",
    "RemoteServiceRequested",
    "ServiceAdvertised",
    "ServiceRequested",
    "ServiceUnadvertised",
    "TopicRule",
]
