"""rosbridge services between gateways.

* A service a client here advertises is offered on zenoh: a queryable on
  ``sarw/<ws>/ros_srv/<service>`` while a client here provides it. A query
  (RosServiceCall) from another gateway is handed to the hub
  (:meth:`Hub.call_from_remote`), which calls the providing client with id
  ``service_request:<service>:<n>``; the query is held open (a deferred
  answer) until the hub reports the client's ``service_response``
  (:class:`RemoteServiceAnswered`), answered as RosServiceResponse. At most
  ``max_remote_calls`` such calls wait at once (more are refused).
* A call of a service no client here provides (:class:`RemoteServiceRequested`)
  becomes a query there, bounded by the call's ``timeout`` or
  ``service_timeout_s``. No answer (nobody provides it, the provider went
  away, timeout) -> ``result: false`` with the reason as ``values``. Where
  several gateways offer one name, each may get the call; the first
  successful answer wins.
"""

from __future__ import annotations

import contextlib
import itertools
import json
from collections.abc import Callable
from typing import Any

from sarw_edge.bus.base import Deferred, Handle, Replies
from sarw_edge.errors import KeyExprError
from sarw_edge.gateway.events import (
    RemoteServiceAnswered,
    RemoteServiceRequested,
    ServiceAdvertised,
    ServiceUnadvertised,
)
from sarw_edge.gateway.hub import HubCall
from sarw_edge.gateway.payload import dumps
from sarw_edge.node.base import Node
from sarw_edge.protocol.frames import Frame, RosServiceCall, RosServiceResponse

Submit = Callable[[HubCall], None]
#: the hub's events the relay takes
Relayed = RemoteServiceRequested | RemoteServiceAnswered | ServiceAdvertised | ServiceUnadvertised


class ServiceRelay:
    """The services of one gateway node's clients, to and from other gateways."""

    def __init__(self, node: Node[Any], submit: Submit, service_timeout_s: float, max_remote_calls: int) -> None:
        self.node = node
        self.submit = submit
        self.service_timeout_s = service_timeout_s
        self.max_remote_calls = max_remote_calls
        #: services offered on zenoh for clients here: name -> queryable
        self.offered: dict[str, Handle] = {}
        #: calls from other gateways waiting for a client here: number -> (key, service, answer)
        self.incoming: dict[int, tuple[str, str, Deferred]] = {}
        self._ids = itertools.count(1)
        #: calls of clients here sent to other gateways: hub call id -> deadline
        self.outgoing: dict[int, float] = {}

    def _key(self, service: str) -> str | None:
        try:
            return self.node.key("ros.service", topic=service.strip("/"))
        except KeyExprError:
            return None

    def _response(self, service: str, ok: bool, values: Any) -> RosServiceResponse:
        return RosServiceResponse(self.node.header(stream="ros_srv"), service, ok, dumps(values))

    def _fail(self, call: int, why: str) -> None:
        self.submit(lambda hub, now: hub.reply_service(call, False, why))

    # ------------------------------------------------------------------ offered here

    def on_event(self, ev: Relayed, now: float) -> None:
        match ev:
            case RemoteServiceRequested():
                self.call(ev, now)
            case RemoteServiceAnswered():
                self.answered(ev)
            case ServiceAdvertised():
                self.offer(ev.service)
            case ServiceUnadvertised():
                self.withdraw(ev.service)

    def offer(self, service: str) -> None:
        """A client here advertised ``service``."""
        if service in self.offered:
            return
        key = self._key(service)
        if key is None:
            self.node.count("ros_srv_unkeyable")
            return
        self.offered[service] = self.node.queryable(key, lambda _k, frame: self._on_query(key, service, frame))

    def withdraw(self, service: str) -> None:
        """No client here provides ``service`` any more."""
        h = self.offered.pop(service, None)
        if h is not None:
            self.node.undeclare(h)

    def answered(self, ev: RemoteServiceAnswered) -> None:
        """The hub's answer to a call from another gateway."""
        got = self.incoming.pop(ev.remote_id, None)
        if got is not None:
            key, service, d = got
            d.finish([(key, self._response(service, ev.ok, ev.values))])

    def _on_query(self, key: str, service: str, frame: Frame | None) -> Replies | Deferred:
        """Another gateway's client calls ``service``, which a client here
        advertised (``key``: its queryable's key, where the answer goes)."""
        if not isinstance(frame, RosServiceCall):
            got = type(frame).__name__ if frame is not None else "no payload"
            return [(key, self._response(service, False, f"payload: expected a ros_service_call, got {got}"))]
        args: Any = None
        with contextlib.suppress(ValueError):
            args = json.loads(frame.args_json) if frame.args_json else {}
        if not isinstance(args, (dict, list)):
            why = f"args_json: expected a JSON object or list, got {frame.args_json[:80]!r}"
            return [(key, self._response(service, False, why))]
        if len(self.incoming) >= self.max_remote_calls:
            self.node.count("ros_srv_refused")
            why = f"{service}: {len(self.incoming)} calls from other gateways pending here already"
            return [(key, self._response(service, False, why))]
        self.node.count("ros_srv_in")
        n = next(self._ids)
        d = Deferred()
        self.incoming[n] = (key, service, d)
        timeout = frame.timeout_s if frame.timeout_s > 0 else self.service_timeout_s
        self.submit(lambda hub, now: hub.call_from_remote(n, service, args, timeout, now))
        return d

    # ------------------------------------------------------------------ called from here

    def call(self, ev: RemoteServiceRequested, now: float) -> None:
        """A client here calls a service no client here provides: ask the
        gateway whose client does."""
        call = ev.call_id
        key = self._key(ev.service)
        if key is None:
            self._fail(call, f"Service {ev.service} does not exist")
            return
        timeout = ev.timeout if ev.timeout > 0 else self.service_timeout_s
        self.outgoing[call] = now + timeout
        self.node.count("ros_srv_out")
        req = RosServiceCall(
            self.node.header(stream="ros_srv"), ev.service, dumps(ev.args), f"{self.node.source}/c{ev.client}", timeout
        )

        def on_reply(replies: list[tuple[str, Frame]]) -> None:
            if self.outgoing.pop(call, None) is None:
                return  # timed out here already
            answers = [f for _, f in replies if isinstance(f, RosServiceResponse)]
            best = next((f for f in answers if f.result), answers[0] if answers else None)
            if best is None:
                if self.node.clock.now() >= now + timeout - 1e-6:
                    # a provider was there but did not answer in time (the query
                    # ran to its timeout), as a local call would time out
                    self._fail(call, "Timeout exceeded")
                else:
                    self._fail(call, f"Service {ev.service} does not exist (no gateway answered)")
                return
            try:
                values = json.loads(best.values_json)
            except ValueError:
                values = best.values_json
            self.submit(lambda hub, now: hub.reply_service(call, best.result, values))

        self.node.request(key, req, on_reply, timeout)

    # ------------------------------------------------------------------ time and end

    def tick(self, now: float) -> None:
        for call, deadline in list(self.outgoing.items()):
            if now >= deadline:  # a bus that did not time the query out
                del self.outgoing[call]
                self._fail(call, "Timeout exceeded")

    def close(self) -> None:
        for h in self.offered.values():
            h.undeclare()
        self.offered.clear()
        for key, service, d in self.incoming.values():
            d.finish([(key, self._response(service, False, "gateway stopped"))])
        self.incoming.clear()
