"""The services part of the rosbridge hub (a mixin of
:class:`~sarw_edge.gateway.hub.Hub`): a service a client advertises, called
by another client with id ``service_request:<service>:<n>``; the workspace's
own services and rosapi's; calls to and from other gateways.

A provider's ``service_response`` is handed to the caller as the reference
server does it: its ``values`` made into the service's response type (when
the type is known) and given as a success; values that are no object (an
error text) fail the call with them.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sarw_edge.gateway import ops
from sarw_edge.gateway.events import (
    Event,
    RemoteServiceAnswered,
    RemoteServiceRequested,
    ServiceAdvertised,
    ServiceRequested,
    ServiceUnadvertised,
)
from sarw_edge.gateway.ops import Compression, Id
from sarw_edge.gateway.payload import WireError, dumps
from sarw_edge.gateway.rostypes import FieldError, Types
from sarw_edge.gateway.session import ClientSession, Subscription

_ROSAPI = ("/rosapi/topics", "/rosapi/topic_type", "/rosapi/services", "/rosapi/get_time")

#: ``Call.caller`` of a call that came from another gateway
REMOTE = -1


@dataclass
class Call:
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


class ServiceCalls:
    """Service calls between clients, to the workspace and between gateways."""

    # the hub's state this part uses
    clients: dict[int, ClientSession]
    services: dict[str, tuple[int, str]]
    subscribers: dict[str, Any]
    topic_types: dict[str, str]
    known_topics: dict[str, str]
    known_services: list[str]
    max_per_client: int
    rosapi: bool
    relay_services: bool
    cbor: bool
    types: Types | None
    _calls: dict[str, Call]
    _ws_calls: dict[int, Call]
    _events: list[Event]
    _call_ids: itertools.count[int]
    _workspace_service: Callable[[str], bool]

    def fragment(self, text: str, size: int) -> list[str]:
        raise NotImplementedError

    def _advertise_service(self, c: ClientSession, op: ops.AdvertiseService) -> None:
        old = self.services.get(op.service)
        if old is not None and old[0] != c.id and old[0] in self.clients:
            self.clients[old[0]].services.discard(op.service)
        self.services[op.service] = (c.id, op.type)
        c.services.add(op.service)
        self._events.append(ServiceAdvertised(c.id, op.service, op.type))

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
            self._calls[rid] = Call(
                c.id, op.id, op.service, provider[0], deadline, op.fragment_size, op.compression, stored=True
            )
            c.pending_calls += 1
            req = {"op": "call_service", "id": rid, "service": op.service, "args": op.args}
            self.clients[provider[0]].push(dumps(req))
        elif self.rosapi and op.service in _ROSAPI:
            call = Call(c.id, op.id, op.service, -1, deadline, op.fragment_size, op.compression)
            self._respond(call, True, self._rosapi(op.service, op.args, now))
        elif self._workspace_service(op.service):
            n = next(self._call_ids)
            self._ws_calls[n] = Call(
                c.id, op.id, op.service, -1, deadline, op.fragment_size, op.compression, stored=True
            )
            c.pending_calls += 1
            self._events.append(ServiceRequested(n, c.id, op.service, op.args, c.humans))
        elif self.relay_services:
            n = next(self._call_ids)
            self._ws_calls[n] = Call(
                c.id, op.id, op.service, -1, deadline, op.fragment_size, op.compression, stored=True
            )
            c.pending_calls += 1
            self._events.append(RemoteServiceRequested(n, c.id, op.service, op.args, op.timeout))
        else:
            self._respond(
                Call(c.id, op.id, op.service, -1, deadline, op.fragment_size, op.compression),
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
            return {"type": topics.get(topic, "") if isinstance(topic, str) else ""}
        if name == "/rosapi/services":
            return {"services": sorted({*self.services, *self.known_services, *_ROSAPI})}
        secs = int(now)
        return {"time": {"secs": secs, "nsecs": int((now - secs) * 1e9)}}

    def _service_response(self, c: ClientSession, op: ops.ServiceResponse) -> None:
        rid = str(op.id) if op.id is not None else ""
        call = self._calls.get(rid)
        if call is None or call.provider != c.id:
            raise ops.OpError(f"field 'id': expected a pending service_request id, got {ops.shown(op.id)}", field="id")
        del self._calls[rid]
        values = op.values if op.values is not None else {}
        # as the reference: the response is built from ``values`` into the
        # service's response type and handed over as a success; the
        # provider's ``result`` is not passed on. Values that do not make a
        # response (an error string, a wrong field) fail the call with why.
        if not isinstance(values, dict):
            self._respond(call, False, values)
            return
        srv_type = self.services.get(call.service, (0, ""))[1]
        fill = self.types.response_filler(srv_type, c.binding) if self.types is not None and srv_type else None
        if fill is not None:
            try:
                values = fill(values)
            except FieldError as err:
                self._respond(call, False, str(err))
                raise
        self._respond(call, True, values)

    def call_from_remote(self, remote_id: int, service: str, args: Any, timeout: float, now: float) -> None:
        """A call from another gateway of ``service``, which a client here
        advertised: sent to that client; the answer comes back as
        :class:`RemoteServiceAnswered` (``timeout`` > 0 bounds the wait)."""
        deadline = now + timeout if timeout > 0 else float("inf")
        call = Call(REMOTE, None, service, -1, deadline, 0, Compression.NONE, remote_id=remote_id)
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

    def _respond(self, call: Call, ok: bool, values: Any) -> None:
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
        try:
            text = dumps(resp)
        except WireError as err:  # the provider's values were not JSON (NaN): the caller still gets an answer
            resp.update(values=f"service response: {err}", result=False)
            text = dumps(resp)
        if sub.fragment_size and len(text) > sub.fragment_size:
            for frag in self.fragment(text, sub.fragment_size):
                c.push(frag)
        else:
            c.push(text)
