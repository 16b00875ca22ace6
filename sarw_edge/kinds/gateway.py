"""``gateway``: the HoloLens gateway node, a rosbridge v2 server joining headset apps
(ROS#), roslibpy and roslibjs clients to the workspace.

Threads: the WebSocket server and the rosbridge :class:`Hub` run on an
asyncio loop in a background thread (:class:`WebSocketServer`); every
handler of this node runs on the node thread. The hub's events come to the
node thread through the bus inbox; the node hands deliveries back with
``runner.submit`` (``loop.call_soon_threadsafe``). Under the lockstep driver
(``ctx.simulated``) or with ``serve: false`` the hub runs inline
(:class:`InlineRunner`) and no socket is opened.

What flows is the routing's (:mod:`sarw_edge.gateway.routing`, sans I/O:
head poses, meshes and camera images to the workspace, a headset's hologram
moves claimed for its human and sent in ``map``, the coordinator's states to
each headset in its own world, offers, refusals, the ``/sarw/...`` services;
:mod:`sarw_edge.gateway.mapping` for the device file): this node hands it the
hub's events and the bus's frames and carries out the effects it returns.
Besides it, on the bus:

* unmapped topics -> other clients, and over zenoh as RosMessage under
  ``sarw/<ws>/ros/<topic>`` (a gateway ignores its own echo;
  :mod:`sarw_edge.gateway.passthrough`);
* services clients advertise (``advertise_service``) -> a queryable on
  ``sarw/<ws>/ros_srv/<service>``, and calls of services no client here
  provides -> a query there (:mod:`sarw_edge.gateway.remote_services`);
  rosapi's ``topics``, ``topic_type``, ``services``, ``get_time`` are the hub's;
* HTTP on the same port (:mod:`sarw_edge.gateway.web`): the headset app
  (``app_dir``, else the package's), ``/app/config.json``, and
  ``/models/<hash>.glb`` from the coordinator's store (a ``model`` query,
  asked on the node thread, awaited on the server's loop).

Security: ``tokens`` (any human) and each headset's own ``token`` (its
connection may publish on that human's topics only) from the URL query or a
Bearer header; TLS with ``tls_cert`` / ``tls_key``. Limits (``docs/gateway.md``'s
table): ``max_message_bytes`` for a message from the WebSocket to zenoh and
back, ``max_depth`` of nesting, ``queue_limit`` messages and
``client_queue_bytes`` per client (past them the oldest drop / the client
has fallen behind and is closed), ``total_queue_bytes`` for all,
``write_timeout_s`` for a send buffer that does not drain, ``event_limit``
and ``event_bytes`` of publications waiting for the node thread; pings every
``ping_interval_s``.

Run one: ``sarw-edge node gateway --id gw --workspace lab --params
'{"headsets": [{"human_id": "alice"}]}'`` or ``sarw-edge up deploy/gateway.yaml``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, assert_never

from sarw_edge.bus.base import Handle
from sarw_edge.errors import SarwError
from sarw_edge.gateway import rosmsg, rostypes
from sarw_edge.gateway.effects import Deliver, Effect, Gone, Live, PassOn, Publish, Rejected, Request, ToHub
from sarw_edge.gateway.events import (
    ClientClosed,
    ClientError,
    ClientPublished,
    ClientSubscribed,
    Event,
    ServiceRequested,
    client_of,
)
from sarw_edge.gateway.handover import EventQueue
from sarw_edge.gateway.mapping import Role
from sarw_edge.gateway.params import GatewayParams
from sarw_edge.gateway.passthrough import PassThrough
from sarw_edge.gateway.remote_services import ServiceRelay
from sarw_edge.gateway.routing import Router
from sarw_edge.gateway.server import InlineRunner, WebSocketServer, gateway_server
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.protocol.frames import Alignment, Frame, GameEvent, HologramStates, ModelBlob

#: a delivery to the hub: topic, msg_json, msg, type name, binding
_Out = tuple[str, str, dict[str, Any] | None, str, rosmsg.TimeStyle]


class Gateway(Node[GatewayParams]):
    KIND = "gateway"
    Params = GatewayParams
    USES = Uses(
        publishes=(
            "human.head(human_id={headsets.human_id})",
            "human.head_map(human_id={headsets.human_id})",
            "human.mesh(human_id={headsets.human_id})",
            "human.camera(human_id={headsets.human_id})",
            "hologram.move(agent_id={headsets.human_id})",
            "ros",
        ),
        subscribes=("hologram.state", "holograms.state", "human.alignment", "coord.ownership", "ros", "game.events"),
        queries=(
            "coord.snapshot",
            "coord.claim(agent_id={headsets.human_id})",
            "coord.release(agent_id={headsets.human_id})",
            "coord.offer(agent_id={headsets.human_id})",
            "coord.accept(agent_id={headsets.human_id})",
            # spawns and removals as the connection's human, else as the connection itself
            "coord.spawn(agent_id={headsets.human_id})",
            "coord.spawn(agent_id={@node}.c$*)",
            "coord.remove(agent_id={headsets.human_id})",
            "coord.remove(agent_id={@node}.c$*)",
            "coord.upload",
            "model",
            "ros.service",
        ),
        answers=("ros.service",),
        watches=("coord.epoch",),
    )

    def start(self) -> None:
        p = self.params
        self.router = r = Router(
            p,
            workspace=self.workspace,
            source=self.source,
            device_id=self.ctx.device_id,
            node_id=self.node_id,
            incarnation=self.ctx.incarnation,
            types=rostypes.types(),
            counters=self.counters,
        )
        self.hub, self.holds, self.states = r.hub, r.holds, r.states
        self._tokens: dict[int, Handle] = {}
        self._events = EventQueue(p.event_limit, p.event_bytes)
        self._out: list[_Out] = []
        self._out_posted = False
        self.server: WebSocketServer | None = None
        self.runner: WebSocketServer | InlineRunner
        if p.serve and not self.ctx.simulated:
            self.server = gateway_server(
                p, self.workspace, self.hub, self.clock.now, self._post_events, self.fetch_model
            )
            self.runner = self.server
            if p.gil_switch_interval_s > 0:
                # three threads share the GIL here (zenoh callbacks, the node,
                # the asyncio loop): the default 5 ms switch interval shows up
                # as 5 ms tails in every hand-over
                sys.setswitchinterval(p.gil_switch_interval_s)
        else:
            self.runner = InlineRunner(self.hub, self.clock.now, self._post_events)
        self.subscribe(self.pattern("hologram.state"), HologramStates, self.on_states)
        self.subscribe(self.pattern("holograms.state"), HologramStates, self.on_states)
        self.subscribe(self.pattern("human.alignment"), Alignment, self.on_alignment)
        self.subscribe(self.pattern("coord.ownership"), None, self.on_ownership)
        self.watch(self.pattern("coord.epoch"), self.on_coordinator)
        self.services = ServiceRelay(self, self.runner.submit, p.service_timeout_s, p.max_remote_calls)
        self.passthrough = (
            PassThrough(self, self._deliver_later, self.hub.has_subscribers, p.max_message_bytes, p.max_depth)
            if p.pass_through
            else None
        )
        if r.mapping.of_role(Role.EVENTS):
            self.subscribe(self.pattern("game.events"), GameEvent, self.on_game_event)
        self._run([r.snapshot()])
        self.tick_hz = p.tick_hz
        if self.server is not None:
            self.server.start()
            self.log.info("rosbridge server on %s://%s:%d", "wss" if p.tls_cert else "ws", p.host, self.server.port)

    def stop(self) -> None:
        self.runner.stop()
        for h in self._tokens.values():
            h.undeclare()
        self._tokens.clear()
        self.services.close()
        if self.passthrough is not None:
            self.passthrough.close()

    @property
    def port(self) -> int:
        return self.server.port if self.server is not None else 0

    def health_counters(self) -> dict[str, float]:
        c: dict[str, float] = {f"hub_{k}": float(v) for k, v in self.hub.counters.items()}
        c.update({f"holds_{k}": float(v) for k, v in self.holds.counters.items()})
        c["clients"] = float(len(self.hub.clients))
        c["dropped"] = float(self.hub.dropped())
        # bytes waiting for the clients (read on the node thread while the hub
        # runs on its own: each figure is one consistent read)
        c["queued_bytes"] = float(self.hub.queued_bytes)
        c["queued_bytes_max"] = float(self.hub.most_queued())
        c["events_dropped"] = float(self._events.dropped)
        if self.server is not None:
            c["auth_refused"] = float(self.server.refused)
            c["auth_throttled"] = float(self.server.throttle.throttled)
        c["events_bytes"] = float(self._events.bytes)
        if self.server is not None:
            c.update({k: float(v) for k, v in self.server.stats().items()})
        return c

    # ------------------------------------------------------------------ hub -> node

    def _post_events(self, events: list[Event]) -> None:
        """Called on the hub's thread: hand the events to the node thread
        (:class:`EventQueue`). It is delivered, not posted: when the node is
        idle the hub's thread runs it there and then (the inbox's inline
        path), so a headset's move reaches zenoh without waiting for the
        node's thread to wake."""
        if self._events.put(events):
            self.bus.inbox.deliver(self._drain_events)

    def _drain_events(self) -> None:
        for batch in self._events.take():
            now = self.clock.now()
            for ev in batch:
                try:
                    match ev:
                        case (
                            ClientPublished() | ClientSubscribed() | ServiceRequested() | ClientError() | ClientClosed()
                        ):
                            self._run(self.router.on_hub_event(ev, now))
                        case _:
                            self.services.on_event(ev, now)
                except SarwError as err:  # in carrying it out (the routing's own come as Rejected)
                    who = client_of(ev)
                    self._run([Rejected("hub" if who is None else f"client {who}", err, who)])

    # ------------------------------------------------------------------ the routing's effects

    def _run(self, effects: list[Effect]) -> None:
        """Carry out the routing's effects, in order."""
        for e in effects:
            match e:
                case Publish():
                    self.publish(e.key, e.frame)
                case Deliver():
                    self._deliver_later(e.topic, e.msg_json, e.msg, e.type_name, e.binding)
                case ToHub():
                    self.runner.submit(e.call)
                case Request():
                    self.request(e.key, e.frame, self._replied(e), e.timeout)
                case PassOn():
                    if self.passthrough is not None:
                        ev = e.ev
                        self.passthrough.publish(ev.topic, ev.type, ev.msg_json, ev.binding, ev.known)
                case Live():
                    self._tokens[e.client] = self.bus.declare_token(e.key)
                case Gone():
                    tok = self._tokens.pop(e.client, None)
                    if tok is not None:
                        tok.undeclare()
                case Rejected():
                    self.rejections.record(e.source, e.err, self.clock.now())
                    if e.client is not None:  # as status, to a client that asked with set_level
                        self._report(e.client, e.err)
                case _:
                    assert_never(e)

    def _report(self, client: int, err: SarwError) -> None:
        self.runner.submit(lambda hub, now: hub.report(client, err))

    def _replied(self, e: Request) -> Callable[[list[tuple[str, Frame]]], None]:
        def on_reply(replies: list[tuple[str, Frame]]) -> None:
            self._run(e.then(replies, self.clock.now()))

        return on_reply

    # ------------------------------------------------------------------ the bus -> the routing

    def on_states(self, key: str, frame: HologramStates) -> None:
        self._run(self.router.on_states(frame, self.clock.now()))

    def on_alignment(self, key: str, frame: Alignment) -> None:
        self._run(self.router.on_alignment(frame, self.clock.now()))

    def on_ownership(self, key: str, frame: Frame) -> None:
        self._run(self.router.on_ownership(key, frame, self.clock.now()))

    def on_coordinator(self, token: str, alive: bool) -> None:
        self._run(self.router.on_coordinator(token, alive))

    def on_game_event(self, key: str, frame: GameEvent) -> None:
        self._run(self.router.on_game_event(frame))

    def tick(self, now: float) -> None:
        self._run(self.router.tick(now))
        self.services.tick(now)
        if isinstance(self.runner, InlineRunner):  # no server loop ticks the hub
            due = self.hub.next_deadline()
            if due is not None and now >= due:
                self.runner.submit(lambda hub, now: hub.tick(now))

    # ------------------------------------------------------------------ models, for HTTP

    def fetch_model(self, model_hash: str, done: Callable[[ModelBlob | None], None]) -> None:
        """Ask the coordinator's store for a model (called on the server's
        loop thread: the query is made on the node thread); ``done`` gets the
        blob, or ``None`` when none came. The query outlives the server's
        wait (``model_timeout_s``), so a slow answer is still cached."""
        timeout = self.params.model_timeout_s + 1.0

        def on_reply(replies: list[tuple[str, Frame]]) -> None:
            blob = next((f for _, f in replies if isinstance(f, ModelBlob) and f.model_hash == model_hash), None)
            self.count("models_fetched" if blob is not None else "models_missing")
            done(blob)

        def ask() -> None:
            self.request(self.key("model", model_hash=model_hash), None, on_reply, timeout=timeout)

        self.bus.inbox.post(ask)

    # ------------------------------------------------------------------ to the hub

    def _deliver_later(
        self,
        topic: str,
        msg_json: str,
        msg: dict[str, Any] | None = None,
        type_name: str = "",
        binding: rosmsg.TimeStyle = rosmsg.TimeStyle.ROS1,
    ) -> None:
        """Queue a delivery to the hub; one hand-over per burst of the inbox."""
        self._out.append((topic, msg_json, msg, type_name, binding))
        if not self._out_posted:
            self._out_posted = True
            self.bus.inbox.post(self._flush_out)

    def _flush_out(self) -> None:
        batch, self._out = self._out, []
        self._out_posted = False
        if batch:
            self.runner.submit(lambda hub, now: [hub.publish(t, j, now, m, ty, b) for t, j, m, ty, b in batch])


NODE = Gateway
