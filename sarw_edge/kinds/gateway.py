"""``gateway``: the HoloLens gateway node, a rosbridge v2 server joining headset apps
(ROS#), roslibpy and roslibjs clients to the workspace.

Threads: the WebSocket server and the rosbridge :class:`Hub` run on an
asyncio loop in a background thread (:class:`WebSocketServer`); every
handler of this node runs on the node thread. The hub's events come to the
node thread through the bus inbox; the node hands deliveries back with
``runner.submit`` (``loop.call_soon_threadsafe``). Under the lockstep driver
(``ctx.simulated``) or with ``serve: false`` the hub runs inline
(:class:`InlineRunner`) and no socket is opened.

What flows (see :mod:`sarw_edge.gateway.mapping` for the device file):

* a headset's camera pose -> ``human.head`` (HeadPose in ``holo/<human_id>``);
  its spatial mesh -> ``human.mesh``; its camera -> ``human.camera``;
* hologram states of the coordinator -> each headset, in its own world
  (``T_holo_map``, the inverse of the newest Alignment, identity until one
  comes; composed as poses in plain floats) and axes; a headset's hologram
  moves -> claimed for the human
  (:class:`Holds`), converted to ``map``, sent as HologramMove;
* unmapped topics -> other clients, and over zenoh as RosMessage under
  ``sarw/<ws>/ros/<topic>`` (a gateway ignores its own echo;
  :mod:`sarw_edge.gateway.passthrough`);
* services ``<services_prefix>/claim``, ``/release``, ``/list_holograms``
  (and rosapi's ``topics``, ``topic_type``, ``services``, ``get_time``);
* services clients advertise (``advertise_service``) -> a queryable on
  ``sarw/<ws>/ros_srv/<service>``, and calls of services no client here
  provides -> a query there (:mod:`sarw_edge.gateway.remote_services`);
* hand-overs offered to a headset's human (``coord.ownership``) ->
  ``/<human_id>/offers`` (:mod:`sarw_edge.gateway.offers`);
* HTTP on the same port (:mod:`sarw_edge.gateway.web`): the headset app
  (``app_dir``, else the package's), ``/app/config.json``, and
  ``/models/<hash>.glb`` from the coordinator's store (a ``model`` query,
  asked on the node thread, awaited on the server's loop).

Security: ``tokens`` (any human) and each headset's own ``token`` (its
connection may publish on that human's topics only) from the URL query or a
Bearer header; TLS with ``tls_cert`` / ``tls_key``. Limits (the README's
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
import threading
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any, assert_never

from sarw_edge.bus.base import Handle
from sarw_edge.coordinator.mirror import TableMirror
from sarw_edge.errors import GatewayError, SarwError
from sarw_edge.gateway import holds as hd
from sarw_edge.gateway import rosmsg, rostypes
from sarw_edge.gateway.events import client_of
from sarw_edge.gateway.hub import (
    ClientClosed,
    ClientError,
    ClientPublished,
    ClientSubscribed,
    Event,
    Hub,
    RemoteServiceAnswered,
    RemoteServiceRequested,
    ServiceAdvertised,
    ServiceRequested,
    ServiceUnadvertised,
)
from sarw_edge.gateway.mapping import Bound, HeadsetParams, Mapping, Role, Route
from sarw_edge.gateway.offers import OfferBook, OfferNote
from sarw_edge.gateway.ops import canonical_type
from sarw_edge.gateway.params import GatewayParams, check_files, headset_tokens
from sarw_edge.gateway.passthrough import PassThrough
from sarw_edge.gateway.payload import dumps
from sarw_edge.gateway.remote_services import ServiceRelay
from sarw_edge.gateway.room import room_view
from sarw_edge.gateway.rosmsg import StampedPose
from sarw_edge.gateway.server import InlineRunner, ServerConfig, WebSocketServer
from sarw_edge.gateway.web import Site, folder_reader, package_reader
from sarw_edge.gateway.workspace_services import WorkspaceServices
from sarw_edge.geometry import compose_pose_msgs, invert_pose_msg
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    Alignment,
    CompressedImage,
    Frame,
    GameEvent,
    HeadPose,
    HologramMove,
    HologramState,
    HologramStates,
    ModelBlob,
    Pose,
    SpatialMesh,
)

#: a headset world not aligned yet is ``map`` itself
_IDENTITY = Pose()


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
        self.mapping = Mapping.build(p.headsets, p.routes)
        self.hub_types = rostypes.types()
        self.workspace_services = WorkspaceServices(self, p.services_prefix)
        services = set(self.workspace_services.names)
        self.hub = Hub(
            types=self.hub_types,
            queue_limit=p.queue_limit,
            max_message_bytes=p.max_message_bytes,
            client_queue_bytes=p.client_queue_bytes,
            total_queue_bytes=p.total_queue_bytes,
            max_depth=p.max_depth,
            rule=self.mapping.rule,
            workspace_service=services.__contains__,
            relay_services=p.relay_services,
        )
        self.hub.known_topics = {r.template: r.type for r in self.mapping.routes if not r.per_hologram}
        self.hub.known_services = sorted(services)
        self.holds = hd.Holds(self.workspace, self.source, p.release_after_s, p.retry_after_s, p.claim_timeout_s)
        self.table = TableMirror()
        self.states: dict[str, HologramState] = self.table.states  # the same dict, updated in place
        self.offers = OfferBook(h.human_id for h in p.headsets)
        #: human -> (T_map_holo, T_holo_map) of the newest Alignment, as poses
        self.alignments: dict[str, tuple[Pose, Pose]] = {}
        self._tokens: dict[int, tuple[str, Handle]] = {}
        self._client_human: dict[int, str] = {}
        self._ev_lock = threading.Lock()
        self._ev_pubs: deque[ClientPublished] = deque()
        self._ev_bytes = 0
        self._ev_other: list[Event] = []
        self._ev_posted = False
        self._ev_dropped = 0
        self._out: list[tuple[str, str, dict[str, Any] | None, str, rosmsg.TimeStyle]] = []
        self._keys: dict[tuple[str, ...], str] = {}
        self._out_posted = False
        self.server: WebSocketServer | None = None
        self.runner: WebSocketServer | InlineRunner
        if p.serve and not self.ctx.simulated:
            check_files(p)
            own = headset_tokens(p)
            times = {h.human_id: h.time for h in p.headsets}
            cfg = ServerConfig(
                host=p.host,
                port=p.port,
                ping_interval_s=p.ping_interval_s,
                ping_timeout_s=p.ping_timeout_s,
                max_message_bytes=p.max_message_bytes,
                write_timeout_s=p.write_timeout_s,
                tokens=(*p.tokens, *own),
                token_humans=tuple((tok, frozenset([hid])) for tok, hid in own.items()),
                # each token's time binding, tokens from tokens_file too
                token_bindings=tuple((tok, times[hid]) for tok, hid in own.items()),
                tls_cert=p.tls_cert,
                tls_key=p.tls_key,
                compression=p.compression,
                model_timeout_s=p.model_timeout_s,
                model_cache_bytes=p.model_cache_bytes,
            )
            site = Site(
                self.workspace,
                headsets=tuple(h.human_id for h in p.headsets),
                tokens=cfg.tokens,
                token_humans=cfg.token_humans,
                reach_m=p.reach_m,
                colours=dict(p.colours),
                files=folder_reader(Path(p.app_dir)) if p.app_dir else package_reader(),
                room=room_view(p),
            )
            self.server = WebSocketServer(self.hub, cfg, self.clock.now, self._post_events, site, self.fetch_model)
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
        if self.mapping.of_role(Role.EVENTS):
            self.subscribe(self.pattern("game.events"), GameEvent, self.on_game_event)
        self.request(self.key("coord.snapshot"), None, self._on_snapshot)
        self.tick_hz = p.tick_hz
        if self.server is not None:
            self.server.start()
            self.log.info("rosbridge server on %s://%s:%d", "wss" if p.tls_cert else "ws", p.host, self.server.port)

    def stop(self) -> None:
        self.runner.stop()
        for _, h in self._tokens.values():
            h.undeclare()
        self._tokens.clear()
        self.services.close()
        if self.passthrough is not None:
            self.passthrough.close()

    def _key(self, stream: str, **ids: str) -> str:
        """:meth:`key`, cached: building a key checks every id, and the hot
        paths (head poses, moves, pass-through) repeat the same few keys."""
        ck = (stream, *ids.values())
        k = self._keys.get(ck)
        if k is None:
            if len(self._keys) >= 10_000:
                self._keys.clear()
            k = self._keys[ck] = self.key(stream, **ids)
        return k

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
        c["events_dropped"] = float(self._ev_dropped)
        if self.server is not None:
            c["auth_refused"] = float(self.server.refused)
            c["auth_throttled"] = float(self.server.throttle.throttled)
        c["events_bytes"] = float(self._ev_bytes)
        if self.server is not None:
            c.update({k: float(v) for k, v in self.server.stats().items()})
        return c

    # ------------------------------------------------------------------ hub -> node

    def _post_events(self, events: list[Event]) -> None:
        """Called on the hub's thread: hand the events to the node thread.

        Publications (pass-through, head poses, meshes) wait in a bounded
        queue, the oldest dropped and counted, so a burst the node thread
        cannot carry to zenoh never grows memory or latency; the rest (hologram
        moves, subscriptions, services, disconnects) are never dropped. One
        inbox thunk serves everything queued meanwhile. It is delivered, not
        posted: when the node is idle the hub's thread runs it there and then
        (the inbox's inline path), so a headset's move reaches zenoh without
        waiting for the node's thread to wake."""
        p = self.params
        with self._ev_lock:
            for ev in events:
                if isinstance(ev, ClientPublished) and not self._is_move(ev.topic):
                    self._ev_pubs.append(ev)
                    self._ev_bytes += len(ev.msg_json)
                    while len(self._ev_pubs) > p.event_limit or self._ev_bytes > p.event_bytes:
                        self._ev_bytes -= len(self._ev_pubs.popleft().msg_json)
                        self._ev_dropped += 1
                else:
                    self._ev_other.append(ev)
            if self._ev_posted:
                return
            self._ev_posted = True
        self.bus.inbox.deliver(self._drain_events)

    def _is_move(self, topic: str) -> bool:
        b = self.mapping.resolve(topic)
        return b is not None and b.route.role in (Role.HOLOGRAMS, Role.RELEASE)

    def _drain_events(self) -> None:
        with self._ev_lock:
            other, self._ev_other = self._ev_other, []
            pubs = list(self._ev_pubs)
            self._ev_pubs.clear()
            self._ev_bytes = 0
            self._ev_posted = False
        # a client's disconnect last: after everything it sent before it
        self._on_hub_events([e for e in other if not isinstance(e, ClientClosed)])
        self._on_hub_events(list(pubs))
        self._on_hub_events([e for e in other if isinstance(e, ClientClosed)])

    def _on_hub_events(self, events: list[Event]) -> None:
        now = self.clock.now()
        for ev in events:
            try:
                self._on_hub_event(ev, now)
            except SarwError as err:
                who = client_of(ev)
                self.rejections.record("hub" if who is None else f"client {who}", err, now)
                if who is not None:  # as status, to a client that asked with set_level
                    self._report(who, err)

    def _report(self, client: int, err: SarwError) -> None:
        self.runner.submit(lambda hub, now: hub.report(client, err))

    def _on_hub_event(self, ev: Event, now: float) -> None:
        match ev:
            case ClientPublished():
                b = self.mapping.resolve(ev.topic)
                if b is None:
                    if self.passthrough is not None:
                        self.passthrough.publish(ev.topic, ev.type, ev.msg_json, ev.binding, ev.known)
                else:
                    self._client_human[ev.client] = b.route.human_id
                    self._mapped_in(ev, b, now)
            case ClientSubscribed():
                b = self.mapping.resolve(ev.topic)
                if b is not None and b.route.role is Role.HOLOGRAMS:
                    self._send_current(ev.client, b)
                elif b is not None and b.route.role is Role.OFFERS:
                    self._send_offers(ev.client, ev.topic, self.offers.current(b.route.human_id))
            case ServiceRequested():
                self.workspace_services.handle(ev, now)
            case RemoteServiceRequested():
                self.services.call(ev, now)
            case RemoteServiceAnswered():
                self.services.answered(ev)
            case ServiceAdvertised():
                self.services.offer(ev.service)
            case ServiceUnadvertised():
                self.services.withdraw(ev.service)
            case ClientError():
                self.rejections.record(f"client {ev.client}", ev.error, now)
            case ClientClosed():
                self.run_holds(self.holds.disconnect(ev.client, now), now)
                self._client_human.pop(ev.client, None)
                tok = self._tokens.pop(ev.client, None)
                if tok is not None:
                    tok[1].undeclare()
            case _:
                assert_never(ev)

    # ------------------------------------------------------------------ in: mapped topics

    def _stamp(self, stamp: float, now: float) -> float:
        return stamp if self.params.use_message_stamps and stamp > 0 else now

    def _mapped_in(self, ev: ClientPublished, b: Bound, now: float) -> None:
        r = b.route
        typ = canonical_type(ev.type) if ev.type else r.type
        if r.role is Role.HEAD:
            sp = rosmsg.stamped_pose_from_msg(typ if typ in rosmsg.POSE_TYPES else r.type, ev.msg, r.axes)
            self.count("head_poses")
            stamp = self._stamp(sp.stamp, now)
            self.publish(
                self._key("human.head", human_id=r.human_id),
                HeadPose(self.header(r.world_frame, stamp, stream=f"head/{r.human_id}"), r.human_id, sp.pose),
            )
            if self.params.publish_head_map:
                head_in_map = self.to_map(r.human_id, sp.pose)
                self.publish(
                    self._key("human.head_map", human_id=r.human_id),
                    HeadPose(
                        self.header("map", stamp, stream=f"head_map/{r.human_id}"),
                        r.human_id,
                        head_in_map,
                    ),
                )
        elif r.role is Role.HOLOGRAMS:
            for holo_id, pose_holo in self._hologram_poses(r, b, typ, ev.msg):
                moved = self.to_map(r.human_id, pose_holo)
                token = self.client_token(ev.client)
                self.run_holds(self.holds.move(ev.client, r.human_id, holo_id, token, moved, now), now)
        elif r.role is Role.RELEASE:
            holo = rosmsg.string_from_msg(ev.msg).strip()
            self.run_holds(self.holds.release(ev.client, holo or None, now), now)
        elif r.role is Role.MESH:
            v, f = rosmsg.mesh_from_msg(ev.msg, r.axes)
            self.count("meshes")
            self.publish(
                self.key("human.mesh", human_id=r.human_id),
                SpatialMesh(
                    self.header(r.world_frame, now, stream=f"mesh/{r.human_id}"),
                    r.human_id,
                    v,
                    f,
                    keys.check_id(b.item_id, "mesh_id") if b.item_id else "spatial",
                ),
            )
        elif r.role is Role.CAMERA:
            img = rosmsg.compressed_image_from_msg(ev.msg)
            self.publish(
                self.key("human.camera", human_id=r.human_id),
                CompressedImage(
                    self.header(img.frame_id or r.world_frame, self._stamp(img.stamp, now), stream="cam"),
                    r.human_id,
                    img.format,
                    img.data,
                ),
            )

    def _hologram_poses(self, r: Route, b: Bound, typ: str, msg: dict[str, Any]) -> list[tuple[str, Pose]]:
        """(hologram id, pose in the headset's world, ROS axes) of a move message."""
        if typ == rosmsg.TF_MESSAGE:
            sps = rosmsg.tf_from_msg(msg, r.axes)
        elif typ in rosmsg.POSE_TYPES:
            sps = [rosmsg.stamped_pose_from_msg(typ, msg, r.axes)]
        else:
            raise GatewayError(f"topic {r.template!r}: expected {r.type}, got {typ!r}", field="type")
        out = []
        for sp in sps:
            holo = b.hologram_id or sp.child
            if not holo:
                raise GatewayError("child_frame_id: expected the hologram id, got ''", field="child_frame_id")
            out.append((keys.check_id(holo, "hologram_id"), sp.pose))
        return out

    def to_map(self, human_id: str, pose: Pose) -> Pose:
        """``pose``, given in the headset world of ``human_id``, in ``map``
        (normalised; the identity until that headset's first Alignment)."""
        aligned = self.alignments.get(human_id)
        return compose_pose_msgs(aligned[0] if aligned is not None else _IDENTITY, pose)

    # ------------------------------------------------------------------ holds -> coordinator

    def client_token(self, client: int) -> str:
        tok = self._tokens.get(client)
        if tok is None:
            key = keys.key(
                self.workspace,
                "live",
                device_id=self.ctx.device_id,
                node_id=f"{self.node_id}.c{client}",
                incarnation=self.ctx.incarnation,
            )
            tok = self._tokens[client] = (key, self.bus.declare_token(key))
        return tok[0]

    def run_holds(self, effects: list[hd.Effect], now: float) -> None:
        for e in effects:
            match e:
                case hd.SendClaim():
                    self._send_claim(e)
                case hd.SendRelease():
                    self._send_release(e)
                case hd.SendMove():
                    self.publish(
                        self._key("hologram.move", hologram_id=e.hologram_id, agent_id=e.human_id),
                        HologramMove(self.header(stream=f"move/{e.hologram_id}"), e.hologram_id, e.human_id, e.pose),
                    )
                case hd.Refused():
                    self.workspace_services.answer_claims(e.client, e.hologram_id, False, e.owner, e.reason)
                    self.workspace_services.tell_refused(e.human_id, e.hologram_id, e.owner, e.reason)
                    st = self.states.get(e.hologram_id)
                    if st is not None:
                        self._send_state_to(e.client, st)
                case hd.Granted():
                    self.workspace_services.answer_claims(e.client, e.hologram_id, True, e.human_id, "")
                case hd.Released():
                    self.workspace_services.reply(e.call, e.ok, {"ok": e.ok, "reason": e.reason})
                case _:
                    assert_never(e)

    def _send_claim(self, e: hd.SendClaim) -> None:
        def on_reply(replies: list[tuple[str, Frame]]) -> None:
            now = self.clock.now()
            self.run_holds(self.holds.on_claim_reply(e.client, e.human_id, e.out.hologram_id, replies, now), now)

        self.request(e.out.key, e.out.frame, on_reply)

    def _send_release(self, e: hd.SendRelease) -> None:
        def on_reply(replies: list[tuple[str, Frame]]) -> None:
            now = self.clock.now()
            self.run_holds(self.holds.on_release_reply(e, replies, now), now)

        self.request(e.out.key, e.out.frame, on_reply)

    def on_ownership(self, key: str, frame: Frame) -> None:
        """Ownership events: a grant decided after a claim window, or a lease
        ended; offers to a headset's human, and their ends."""
        now = self.clock.now()
        self.run_holds(self.holds.on_ownership(key, frame, now), now)
        self._tell_offers(self.offers.on_ownership(frame))

    # ------------------------------------------------------------------ out: offers

    def _tell_offers(self, notes: list[OfferNote]) -> None:
        """Each note to its human's ``/<human_id>/offers`` subscribers."""
        out: list[tuple[str, str, dict[str, Any]]] = []
        for n in notes:
            msg = {"data": n.data()}
            out += [(r.template, dumps(msg), msg) for r in self.mapping.of_role(Role.OFFERS, n.human_id)]
        if notes:
            self.count("offers_told", len(notes))
        if out:
            self.runner.submit(lambda hub, now: [hub.publish(t, j, now, m, rosmsg.STRING) for t, j, m in out])

    def _send_offers(self, client: int, topic: str, notes: list[OfferNote]) -> None:
        """The offers open now, to a new subscriber of ``topic``."""
        msgs = [dumps({"data": n.data()}) for n in notes]
        if msgs:
            self.runner.submit(lambda hub, now: [hub.send_to(client, topic, m, now) for m in msgs])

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

    # ------------------------------------------------------------------ out: hologram states

    def _on_snapshot(self, replies: list[tuple[str, Frame]]) -> None:
        for k, f in replies:
            if isinstance(f, HologramStates):
                self.on_states(k, f)

    def on_coordinator(self, token: str, alive: bool) -> None:
        if alive and self.table.coordinator_up(keys.epoch_of(token)):
            self._tell_offers(self.offers.clear())  # a new incarnation keeps no offers
            self.request(self.key("coord.snapshot"), None, self._on_snapshot)

    def on_states(self, key: str, frame: HologramStates) -> None:
        # epochs first, then versions (TableMirror): a restarted coordinator's
        # table replaces ours; a state seen on both keys counts once
        changed = self.table.apply(frame)
        if self.table.wants_snapshot:
            self.table.wants_snapshot = False
            self.request(self.key("coord.snapshot"), None, self._on_snapshot)
        if changed:
            self.count("states", len(changed))
            self._fan_out(changed, None)
        if frame.snapshot and not self.params.tf_full_table:
            self._refresh_tf()

    def _refresh_tf(self) -> None:
        """The whole table to every TransformStamped-list route (at the
        coordinator's keepalive): what a client dropped comes back."""
        for r in self.mapping.of_role(Role.HOLOGRAMS):
            if r.per_hologram or r.type != rosmsg.TF_MESSAGE or not self.hub.has_subscribers(r.template):
                continue
            table = [self._pose_for(r, st) for st in self.states.values() if not st.removed]
            if table:
                self._deliver_later(r.template, dumps(rosmsg.msg_from_tf(table, r.axes, r.headset.time)))

    def on_alignment(self, key: str, frame: Alignment) -> None:
        self.alignments[frame.human_id] = (frame.transform, invert_pose_msg(frame.transform))
        live = [s for s in self.states.values() if not s.removed]
        if live:
            self._fan_out(live, frame.human_id)

    def _pose_for(self, r: Route, st: HologramState) -> StampedPose:
        aligned = self.alignments.get(r.human_id)
        pose = st.pose if aligned is None else compose_pose_msgs(aligned[1], st.pose)
        return StampedPose(pose, r.world_frame, self.clock.now(), st.hologram_id)

    def _messages(self, states: list[HologramState], human_id: str | None) -> list[tuple[str, str]]:
        """(topic, msg_json) of ``states`` for every hologram route (of ``human_id``)."""
        out: list[tuple[str, str]] = []
        for r in self.mapping.of_role(Role.HOLOGRAMS, human_id):
            style = r.headset.time
            if r.per_hologram:
                for st in states:
                    topic = r.topic_for(st.hologram_id)
                    if st.removed or not self.hub.has_subscribers(topic):
                        continue
                    out.append(
                        (topic, dumps(rosmsg.msg_from_stamped_pose(r.type, self._pose_for(r, st), r.axes, style)))
                    )
            elif self.hub.has_subscribers(r.template):
                sps = [self._pose_for(r, st) for st in states if not st.removed]
                if not sps:
                    continue
                if r.type == rosmsg.TF_MESSAGE:
                    # the changed transforms only: a change costs what changed,
                    # not the table; a client keeping only the newest message
                    # (ROS#'s queue_length 1) that dropped one gets the whole
                    # table with the coordinator's next keepalive (refresh_tf)
                    if self.params.tf_full_table:  # the old way, kept to measure against
                        sps = [self._pose_for(r, st) for st in self.states.values()]
                    out.append((r.template, dumps(rosmsg.msg_from_tf(sps, r.axes, style))))
                else:
                    for sp in sps:
                        out.append((r.template, dumps(rosmsg.msg_from_stamped_pose(r.type, sp, r.axes, style))))
        return out

    def _fan_out(self, states: list[HologramState], human_id: str | None) -> None:
        for t, m in self._messages(states, human_id):
            self._deliver_later(t, m)

    def _send_current(self, client: int, b: Bound) -> None:
        r = b.route
        states = [self.states[b.hologram_id]] if b.hologram_id in self.states else []
        if not r.per_hologram:
            states = list(self.states.values())
        if not states:
            return
        style = r.headset.time
        if r.type == rosmsg.TF_MESSAGE and not r.per_hologram:
            msgs = [dumps(rosmsg.msg_from_tf([self._pose_for(r, s) for s in states], r.axes, style))]
        else:
            msgs = [dumps(rosmsg.msg_from_stamped_pose(r.type, self._pose_for(r, s), r.axes, style)) for s in states]
        topic = r.topic_for(b.hologram_id)
        self.runner.submit(lambda hub, now: [hub.send_to(client, topic, m, now) for m in msgs])

    def _send_state_to(self, client: int, st: HologramState) -> None:
        human = self._client_human.get(client)
        for r in self.mapping.of_role(Role.HOLOGRAMS, human):
            self._send_current(client, Bound(r, st.hologram_id if r.per_hologram else ""))

    def on_game_event(self, key: str, frame: GameEvent) -> None:
        text = " ".join(x for x in (frame.kind, frame.hologram_id, frame.agent_id, frame.detail) if x)
        msg = dumps({"data": text})
        topics = [r.template for r in self.mapping.of_role(Role.EVENTS)]
        self.runner.submit(lambda hub, now: [hub.publish(t, msg, now) for t in topics])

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

    # ------------------------------------------------------------------ who a connection is

    def human_of(self, client: int) -> str:
        """The human a connection speaks for: the one whose topics it published on, else its token's only one."""
        h = self._client_human.get(client)
        if h is None:
            c = self.hub.clients.get(client)
            humans = c.humans if c is not None else None
            h = next(iter(humans)) if humans is not None and len(humans) == 1 else ""
        return h

    def headset_of(self, client: int) -> HeadsetParams | None:
        """The headset of that human (its axes and world), or the only one there is."""
        human = self.human_of(client)
        for hs in self.params.headsets:
            if hs.human_id == human:
                return hs
        return self.params.headsets[0] if len(self.params.headsets) == 1 else None

    def tick(self, now: float) -> None:
        self.run_holds(self.holds.tick(now), now)
        self.services.tick(now)
        if isinstance(self.runner, InlineRunner):  # no server loop ticks the hub
            due = self.hub.next_deadline()
            if due is not None and now >= due:
                self.runner.submit(lambda hub, now: hub.tick(now))


NODE = Gateway
