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
from dataclasses import dataclass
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
from sarw_edge.gateway.ops import Compression, Id, Level
from sarw_edge.gateway.payload import WireError, decode_binary, decode_text, dumps, fragments
from sarw_edge.gateway.session import ClientSession, Delivery, Subscription

_ROSAPI = ("/rosapi/topics", "/rosapi/topic_type", "/rosapi/services", "/rosapi/get_time")

#: ``_Call.caller`` of a call that came from another gateway
REMOTE = -1

#: work handed to the hub's thread: ``fn(hub, now)``
HubCall = Callable[["Hub", float], object]


@dataclass
class _Call:
    caller: int
    caller_id: Id
    service: str
    provider: int  # -1: the workspace
    deadline: float
    fragment_size: int
    compression: Compression
    #: held in a pending table (counted in the caller's ``pending_calls``)
    stored: bool = False
    #: for a call from another gateway (``caller`` is :data:`REMOTE`): its number
    remote_id: int = 0


class Hub:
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
    ) -> None:
        self.relay_services = relay_services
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
        self._calls: dict[str, _Call] = {}
        self._ws_calls: dict[int, _Call] = {}
        self._events: list[Event] = []
        self._ready: set[int] = set()
        self._ids = itertools.count(1)
        self._call_ids = itertools.count(1)
        self._frag_ids = itertools.count(1)
        self.counters: dict[str, int] = {
            "received": 0,
            "published": 0,
            "delivered": 0,
            "throttled": 0,
            "errors": 0,
        }

    # ------------------------------------------------------------------ adapter side

    def open_client(self, peer: str = "") -> ClientSession:
        c = ClientSession(self, next(self._ids), self.queue_limit, self.max_message_bytes, self._mark_ready)
        c.peer = peer
        self.clients[c.id] = c
        return c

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
        return sum(c.dropped for c in self.clients.values())

    # ------------------------------------------------------------------ input

    def receive(self, c: ClientSession, data: str | bytes, now: float) -> None:
        """A frame from ``c``: decode, then handle every op in it."""
        if c.closed:
            return
        c.received += 1
        self.counters["received"] += 1
        try:
            objs = decode_text(data) if isinstance(data, str) else decode_binary(data)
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
            self._error(c, err, oid if isinstance(oid, (str, int)) else None)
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
                    for obj in decode_text(whole):
                        self._handle(c, obj, now)
            case ops.SetLevel():
                c.level = op.level
            case ops.Auth():
                pass  # authenticated at the handshake
            case _:
                assert_never(op)

    def _advertise(self, c: ClientSession, op: ops.Advertise) -> None:
        if op.topic not in c.advertised and len(c.advertised) >= self.max_per_client:
            raise ops.OpError(f"field 'topic': at most {self.max_per_client} advertised per client", field="topic")
        c.advertised[op.topic] = op.type
        self.topic_types[op.topic] = op.type
        if op.latch:
            c.latching.add(op.topic)

    def _advertise_service(self, c: ClientSession, op: ops.AdvertiseService) -> None:
        old = self.services.get(op.service)
        if old is not None and old[0] != c.id and old[0] in self.clients:
            self.clients[old[0]].services.discard(op.service)
        self.services[op.service] = (c.id, op.type)
        c.services.add(op.service)
        self._events.append(ServiceAdvertised(c.id, op.service, op.type))

    # ------------------------------------------------------------------ topics

    def rule(self, topic: str) -> TopicRule:
        r = self._rules.get(topic)
        if r is None:
            if len(self._rules) >= 100_000:  # clients may invent any number of topics
                self._rules.clear()
            r = self._rules[topic] = self._rule_fn(topic)
        return r

    def _publish(self, c: ClientSession, op: ops.Publish, now: float) -> None:
        msg_json = dumps(op.msg)
        self.counters["published"] += 1
        r = self.rule(op.topic)
        if r.human and c.humans is not None and r.human not in c.humans:
            raise ops.OpError(
                f"field 'topic': {op.topic} is {r.human}'s; this connection's token speaks for {sorted(c.humans)}",
                field="topic",
                cause="gateway:forbidden",
            )
        d = Delivery(op.topic, msg_json, op.msg)
        if op.latch or op.topic in c.latching:
            self.latched[op.topic] = (c.id, d)
        if r.relay_local:
            self._deliver(d, now)
        if r.external:
            typ = c.advertised.get(op.topic) or self.topic_types.get(op.topic, "")
            self._events.append(ClientPublished(c.id, op.topic, typ, op.msg, msg_json))

    def publish(self, topic: str, msg_json: str, now: float, msg: dict[str, Any] | None = None) -> int:
        """A message from the workspace to every subscriber of ``topic``;
        returns how many clients took it (before throttling)."""
        subs = self.subscribers.get(topic)
        if not subs:
            return 0
        return self._deliver(Delivery(topic, msg_json, msg), now)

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

    # ------------------------------------------------------------------ services

    def _call_service(self, c: ClientSession, op: ops.CallService, now: float) -> None:
        deadline = now + op.timeout if op.timeout > 0 else float("inf")
        if c.pending_calls >= self.max_per_client:
            raise ops.OpError(
                f"field 'service': at most {self.max_per_client} calls pending per client", field="service"
            )
        provider = self.services.get(op.service)
        if provider is not None and provider[0] in self.clients:
            rid = f"service_request:{op.service}:{next(self._call_ids)}"
            self._calls[rid] = _Call(
                c.id, op.id, op.service, provider[0], deadline, op.fragment_size, op.compression, stored=True
            )
            c.pending_calls += 1
            req = {"op": "call_service", "id": rid, "service": op.service, "args": op.args}
            self.clients[provider[0]].push(dumps(req))
        elif self.rosapi and op.service in _ROSAPI:
            call = _Call(c.id, op.id, op.service, -1, deadline, op.fragment_size, op.compression)
            self._respond(call, True, self._rosapi(op.service, op.args, now))
        elif self._workspace_service(op.service):
            n = next(self._call_ids)
            self._ws_calls[n] = _Call(
                c.id, op.id, op.service, -1, deadline, op.fragment_size, op.compression, stored=True
            )
            c.pending_calls += 1
            self._events.append(ServiceRequested(n, c.id, op.service, op.args))
        elif self.relay_services:
            n = next(self._call_ids)
            self._ws_calls[n] = _Call(
                c.id, op.id, op.service, -1, deadline, op.fragment_size, op.compression, stored=True
            )
            c.pending_calls += 1
            self._events.append(RemoteServiceRequested(n, c.id, op.service, op.args, op.timeout))
        else:
            self._respond(
                _Call(c.id, op.id, op.service, -1, deadline, op.fragment_size, op.compression),
                False,
                f"Service {op.service} does not exist",
            )

    def _rosapi(self, name: str, args: Any, now: float) -> dict[str, Any]:
        """The few ``rosapi`` services clients call on connect (roslibpy's and
        roslibjs' ``getTopics``, ``getServices``, ``getTopicType``, ``getTime``)."""
        topics = {**self.known_topics, **{t: "" for t in self.subscribers}, **self.topic_types}
        if name == "/rosapi/topics":
            names = sorted(topics)
            return {"topics": names, "types": [topics[t] for t in names]}
        if name == "/rosapi/topic_type":
            topic = args.get("topic", "") if isinstance(args, dict) else ""
            return {"type": topics.get(topic, "")}
        if name == "/rosapi/services":
            return {"services": sorted({*self.services, *self.known_services, *_ROSAPI})}
        secs = int(now)
        return {"time": {"secs": secs, "nsecs": int((now - secs) * 1e9)}}

    def _service_response(self, c: ClientSession, op: ops.ServiceResponse) -> None:
        rid = str(op.id) if op.id is not None else ""
        call = self._calls.get(rid)
        if call is None or call.provider != c.id:
            raise ops.OpError(f"field 'id': expected a pending service_request id, got {op.id!r}", field="id")
        del self._calls[rid]
        self._respond(call, op.result, op.values if op.values is not None else {})

    def call_from_remote(self, remote_id: int, service: str, args: Any, timeout: float, now: float) -> None:
        """A call from another gateway of ``service``, which a client here
        advertised: sent to that client; the answer comes back as
        :class:`RemoteServiceAnswered` (``timeout`` > 0 bounds the wait)."""
        deadline = now + timeout if timeout > 0 else float("inf")
        call = _Call(REMOTE, None, service, -1, deadline, 0, Compression.NONE, remote_id=remote_id)
        provider = self.services.get(service)
        if provider is None or provider[0] not in self.clients:
            self._respond(call, False, f"Service {service} does not exist")
            return
        call.provider = provider[0]
        rid = f"service_request:{service}:{next(self._call_ids)}"
        self._calls[rid] = call
        req = {"op": "call_service", "id": rid, "service": service, "args": args}
        self.clients[provider[0]].push(dumps(req))

    def reply_service(self, call_id: int, ok: bool, values: Any) -> bool:
        """The workspace's answer to a :class:`ServiceRequested`."""
        call = self._ws_calls.pop(call_id, None)
        if call is None:
            return False
        self._respond(call, ok, values)
        return True

    def _unadvertise_service(self, c: ClientSession, name: str, why: str) -> None:
        c.services.discard(name)
        if self.services.get(name, (-1, ""))[0] == c.id:
            del self.services[name]
            self._events.append(ServiceUnadvertised(name))
        for rid, call in list(self._calls.items()):
            if call.provider == c.id and call.service == name:
                del self._calls[rid]
                self._respond(call, False, why)

    def _respond(self, call: _Call, ok: bool, values: Any) -> None:
        if call.caller == REMOTE:
            self._events.append(RemoteServiceAnswered(call.remote_id, call.service, ok, values))
            return
        c = self.clients.get(call.caller)
        if c is None:
            return
        if call.stored:
            call.stored = False
            c.pending_calls -= 1
        resp: dict[str, Any] = {"op": "service_response", "service": call.service, "values": values, "result": ok}
        if call.caller_id is not None:
            resp["id"] = call.caller_id
        sub = Subscription(call.service, fragment_size=call.fragment_size, compression=call.compression)
        if call.compression is Compression.CBOR and self.cbor:
            from sarw_edge.gateway.payload import cbor_dumps

            c.push(cbor_dumps(resp))
            return
        text = dumps(resp)
        if sub.fragment_size and len(text) > sub.fragment_size:
            for frag in self.fragment(text, sub.fragment_size):
                c.push(frag)
        else:
            c.push(text)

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
