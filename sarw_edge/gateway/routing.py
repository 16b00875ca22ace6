"""The gateway's routing between its headsets and the workspace, sans I/O.

In: what the hub reports (a client's publication on a mapped topic, a
subscription, a call of a workspace service, a disconnect), the
coordinator's states, snapshots and incarnations, alignments, ownership
events, game events, and the time. Out: the node's effects
(:mod:`sarw_edge.gateway.effects`), carried out in order. Nothing here
reads a clock or talks to a bus.

* a headset's camera pose -> ``human.head`` (HeadPose in its own world;
  with ``publish_head_map`` also ``human.head_map``, in ``map``); its spatial
  mesh -> ``human.mesh``; its camera -> ``human.camera``;
* a headset's hologram move (a pose message per hologram, or a TFMessage
  naming holograms by ``child_frame_id``) -> in ``map`` with that headset's
  newest alignment (:class:`~sarw_edge.gateway.world.Alignments`) -> held
  for the human (:class:`~sarw_edge.gateway.holds.Holds`: a claim request on
  the first move, a HologramMove once held);
* the coordinator's states (mirrored by
  :class:`~sarw_edge.coordinator.mirror.TableMirror`) -> each headset's
  messages (:class:`~sarw_edge.gateway.fanout.Fanout`), the current ones to
  a new subscriber; a refused move or claim -> ``/<human_id>/refusals`` and
  the hologram's true state to that client;
* hand-overs offered to a headset's human -> ``/<human_id>/offers``
  (:class:`~sarw_edge.gateway.offers.OfferBook`); the game's events ->
  ``/<human_id>/events``;
* the ``/sarw/...`` services (:class:`~sarw_edge.gateway.workspace_services.WorkspaceServices`);
* an unmapped publication -> :class:`~sarw_edge.gateway.effects.PassOn`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from typing import Any, assert_never

from sarw_edge.coordinator.mirror import TableMirror
from sarw_edge.errors import GatewayError, SarwError
from sarw_edge.gateway import holds as hd
from sarw_edge.gateway import rosmsg
from sarw_edge.gateway.effects import (
    Deliver,
    Effect,
    Gone,
    PassOn,
    Publish,
    Rejected,
    Replies,
    Request,
    Stamps,
    ToHub,
)
from sarw_edge.gateway.events import (
    ClientClosed,
    ClientError,
    ClientPublished,
    ClientSubscribed,
    ServiceRequested,
    client_of,
)
from sarw_edge.gateway.fanout import Fanout
from sarw_edge.gateway.hub import Hub
from sarw_edge.gateway.mapping import Bound, Mapping, Role, Route
from sarw_edge.gateway.offers import OfferBook, OfferNote
from sarw_edge.gateway.ops import canonical_type
from sarw_edge.gateway.params import GatewayParams
from sarw_edge.gateway.payload import dumps
from sarw_edge.gateway.rostypes import Types
from sarw_edge.gateway.workspace_services import Step, WorkspaceServices
from sarw_edge.gateway.world import Alignments, Clients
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
    Pose,
    SpatialMesh,
)

#: the hub's events the routing takes (the rest are the relay's of remote services)
Routed = ClientPublished | ClientSubscribed | ServiceRequested | ClientError | ClientClosed


class Router:
    def __init__(
        self,
        p: GatewayParams,
        *,
        workspace: str,
        source: str,
        device_id: str,
        node_id: str,
        incarnation: str,
        types: Types,
        counters: dict[str, float],
    ) -> None:
        self.params = p
        self.mapping = Mapping.build(p.headsets, p.routes)
        self.stamps = Stamps(workspace, source)
        self.counters = counters
        self.holds = hd.Holds(workspace, source, p.release_after_s, p.retry_after_s, p.claim_timeout_s)
        self.table = TableMirror()
        self.states: dict[str, HologramState] = self.table.states  # the same dict, updated in place
        self.offers = OfferBook(h.human_id for h in p.headsets)
        self.aligned = Alignments()
        self.clients = Clients(workspace, device_id, node_id, incarnation, p.headsets)
        self.services = WorkspaceServices(
            p.services_prefix, types, self.holds, self.states, self.clients, self.aligned, self.stamps, counters
        )
        #: the rosbridge hub under these routes (it runs on the server's
        #: thread: the routing only asks it whether a topic has subscribers)
        self.hub = Hub(
            types=types,
            queue_limit=p.queue_limit,
            max_message_bytes=p.max_message_bytes,
            client_queue_bytes=p.client_queue_bytes,
            total_queue_bytes=p.total_queue_bytes,
            max_depth=p.max_depth,
            rule=self.mapping.rule,
            workspace_service=self.services.types.__contains__,
            relay_services=p.relay_services,
        )
        self.hub.known_topics = {r.template: r.type for r in self.mapping.routes if not r.per_hologram}
        self.hub.known_services = self.services.names
        self.fanout = Fanout(self.mapping, self.aligned, self.hub.has_subscribers)

    def _count(self, name: str, n: float = 1.0) -> None:
        self.counters[name] = self.counters.get(name, 0.0) + n

    # ------------------------------------------------------------------ from the hub

    def on_hub_event(self, ev: Routed, now: float) -> list[Effect]:
        out: list[Step] = []
        try:
            match ev:
                case ClientPublished():
                    self._published(ev, now, out)
                case ClientSubscribed():
                    self._subscribed(ev, now, out)
                case ServiceRequested():
                    self.services.handle(ev, now, out)
                case ClientError():
                    out.append(Rejected(f"client {ev.client}", ev.error))
                case ClientClosed():
                    out += self.holds.disconnect(ev.client, now)
                    if self.clients.closed(ev.client):
                        out.append(Gone(ev.client))
                case _:
                    assert_never(ev)
        except SarwError as err:
            who = client_of(ev)
            out.append(Rejected("hub" if who is None else f"client {who}", err, who))
        return self._expand(out, now)

    def _published(self, ev: ClientPublished, now: float, out: list[Step]) -> None:
        b = self.mapping.resolve(ev.topic)
        if b is None:
            out.append(PassOn(ev))
            return
        r = b.route
        self.clients.human[ev.client] = r.human_id
        typ = canonical_type(ev.type) if ev.type else r.type
        if r.role is Role.HEAD:
            self._head(r, typ, ev.msg, now, out)
        elif r.role is Role.HOLOGRAMS:
            for holo_id, pose in self._hologram_poses(r, b, typ, ev.msg):
                token = self.clients.token(ev.client, out.append)
                out += self.holds.move(
                    ev.client, r.human_id, holo_id, token, self.aligned.to_map(r.human_id, pose), now
                )
        elif r.role is Role.RELEASE:
            holo = rosmsg.string_from_msg(ev.msg).strip()
            out += self.holds.release(ev.client, holo or None, now)
        elif r.role is Role.MESH:
            v, f = rosmsg.mesh_from_msg(ev.msg, r.axes)
            self._count("meshes")
            mesh_id = keys.check_id(b.item_id, "mesh_id") if b.item_id else "spatial"
            head = self.stamps.header(now, r.world_frame, stream=f"mesh/{r.human_id}")
            out.append(
                Publish(
                    self.stamps.key("human.mesh", human_id=r.human_id), SpatialMesh(head, r.human_id, v, f, mesh_id)
                )
            )
        elif r.role is Role.CAMERA:
            img = rosmsg.compressed_image_from_msg(ev.msg)
            head = self.stamps.header(self._stamp(img.stamp, now), img.frame_id or r.world_frame, stream="cam")
            frame = CompressedImage(head, r.human_id, img.format, img.data)
            out.append(Publish(self.stamps.key("human.camera", human_id=r.human_id), frame))

    def _stamp(self, stamp: float, now: float) -> float:
        return stamp if self.params.use_message_stamps and stamp > 0 else now

    def _head(self, r: Route, typ: str, msg: dict[str, Any], now: float, out: list[Step]) -> None:
        sp = rosmsg.stamped_pose_from_msg(typ if typ in rosmsg.POSE_TYPES else r.type, msg, r.axes)
        self._count("head_poses")
        stamp = self._stamp(sp.stamp, now)
        h = r.human_id
        head = HeadPose(self.stamps.header(stamp, r.world_frame, stream=f"head/{h}"), h, sp.pose)
        out.append(Publish(self.stamps.key("human.head", human_id=h), head))
        if self.params.publish_head_map:
            in_map = HeadPose(
                self.stamps.header(stamp, "map", stream=f"head_map/{h}"), h, self.aligned.to_map(h, sp.pose)
            )
            out.append(Publish(self.stamps.key("human.head_map", human_id=h), in_map))

    @staticmethod
    def _hologram_poses(r: Route, b: Bound, typ: str, msg: dict[str, Any]) -> list[tuple[str, Pose]]:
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

    def _subscribed(self, ev: ClientSubscribed, now: float, out: list[Step]) -> None:
        b = self.mapping.resolve(ev.topic)
        if b is not None and b.route.role is Role.HOLOGRAMS:
            out += self._send_current(ev.client, b, now)
        elif b is not None and b.route.role is Role.OFFERS:
            msgs = [dumps({"data": n.data()}) for n in self.offers.current(b.route.human_id)]
            if msgs:
                client, topic = ev.client, ev.topic
                out.append(ToHub(lambda hub, now: [hub.send_to(client, topic, m, now) for m in msgs]))

    # ------------------------------------------------------------------ holds -> coordinator

    def _expand(self, steps: Iterable[Step], now: float) -> list[Effect]:
        """The holds' effects as the node's (the others as they are)."""
        out: list[Effect] = []
        for e in steps:
            match e:
                case hd.SendClaim():
                    out.append(Request(e.out.key, e.out.frame, self._claim_replied(e)))
                case hd.SendRelease():
                    out.append(Request(e.out.key, e.out.frame, self._release_replied(e)))
                case hd.SendOffer():
                    out.append(Request(e.out.key, e.out.frame, self._offer_replied(e)))
                case hd.SendMove():
                    key = self.stamps.key("hologram.move", hologram_id=e.hologram_id, agent_id=e.human_id)
                    head = self.stamps.header(now, stream=f"move/{e.hologram_id}")
                    out.append(Publish(key, HologramMove(head, e.hologram_id, e.human_id, e.pose)))
                case hd.Refused():
                    out += self.services.answer_claims(e.client, e.hologram_id, False, e.owner, e.reason)
                    out += self._tell_refused(e.human_id, e.hologram_id, e.owner, e.reason)
                    st = self.states.get(e.hologram_id)
                    if st is not None:
                        out += self._send_state_to(e.client, st, now)
                case hd.Granted():
                    out += self.services.answer_claims(e.client, e.hologram_id, True, e.human_id, "")
                case hd.Released():
                    out.append(self.services.reply(e.call, e.ok, {"ok": e.ok, "reason": e.reason}))
                case _:
                    out.append(e)
        return out

    def _claim_replied(self, e: hd.SendClaim) -> Callable[[Replies, float], list[Effect]]:
        def then(replies: Replies, now: float) -> list[Effect]:
            return self._expand(self.holds.on_claim_reply(e.client, e.human_id, e.out.hologram_id, replies, now), now)

        return then

    def _release_replied(self, e: hd.SendRelease) -> Callable[[Replies, float], list[Effect]]:
        def then(replies: Replies, now: float) -> list[Effect]:
            return self._expand(self.holds.on_release_reply(e, replies, now), now)

        return then

    def _offer_replied(self, e: hd.SendOffer) -> Callable[[Replies, float], list[Effect]]:
        def then(replies: Replies, now: float) -> list[Effect]:
            return self._expand(self.holds.on_offer_reply(e, replies, now), now)

        return then

    def _tell_refused(self, human_id: str, hologram_id: str, owner: str, reason: str) -> list[Effect]:
        """A refused move or claim, told to that human's ``/<human_id>/refusals``
        (a ``std_msgs/String`` of JSON: what ROS# apps read most easily)."""
        topics = [r.template for r in self.mapping.of_role(Role.REFUSALS, human_id)]
        if not topics:
            return []
        msg = {"data": json.dumps({"hologram_id": hologram_id, "owner": owner, "reason": reason})}
        msg_json = dumps(msg)
        self._count("refusals_told")
        return [ToHub(lambda hub, now: [hub.publish(t, msg_json, now, msg, rosmsg.STRING) for t in topics])]

    def on_ownership(self, key: str, frame: Frame, now: float) -> list[Effect]:
        """Ownership events: a grant decided after a claim window, or a lease
        ended; offers to a headset's human, and their ends."""
        return [
            *self._expand(self.holds.on_ownership(key, frame, now), now),
            *self._tell_offers(self.offers.on_ownership(frame)),
        ]

    def tick(self, now: float) -> list[Effect]:
        return self._expand(self.holds.tick(now), now)

    # ------------------------------------------------------------------ out: offers, events

    def _tell_offers(self, notes: list[OfferNote]) -> list[Effect]:
        """Each note to its human's ``/<human_id>/offers`` subscribers."""
        out: list[tuple[str, str, dict[str, Any]]] = []
        for n in notes:
            msg = {"data": n.data()}
            out += [(r.template, dumps(msg), msg) for r in self.mapping.of_role(Role.OFFERS, n.human_id)]
        if notes:
            self._count("offers_told", len(notes))
        if not out:
            return []
        return [ToHub(lambda hub, now: [hub.publish(t, j, now, m, rosmsg.STRING) for t, j, m in out])]

    def on_game_event(self, frame: GameEvent) -> list[Effect]:
        text = " ".join(x for x in (frame.kind, frame.hologram_id, frame.agent_id, frame.detail) if x)
        msg = dumps({"data": text})
        topics = [r.template for r in self.mapping.of_role(Role.EVENTS)]
        return [ToHub(lambda hub, now: [hub.publish(t, msg, now) for t in topics])]

    # ------------------------------------------------------------------ out: hologram states

    def snapshot(self) -> Request:
        """Ask the coordinator for its whole table."""
        return Request(self.stamps.key("coord.snapshot"), None, self._on_snapshot)

    def _on_snapshot(self, replies: Replies, now: float) -> list[Effect]:
        out: list[Effect] = []
        for _, f in replies:
            if isinstance(f, HologramStates):
                out += self.on_states(f, now)
        return out

    def on_coordinator(self, token: str, alive: bool) -> list[Effect]:
        if alive and self.table.coordinator_up(keys.epoch_of(token)):
            return [*self._tell_offers(self.offers.clear()), self.snapshot()]  # a new incarnation keeps no offers
        return []

    def on_states(self, frame: HologramStates, now: float) -> list[Effect]:
        # epochs first, then versions (TableMirror): a restarted coordinator's
        # table replaces ours; a state seen on both keys counts once
        changed = self.table.apply(frame)
        out: list[Effect] = []
        if self.table.wants_snapshot:
            self.table.wants_snapshot = False
            out.append(self.snapshot())
        if changed:
            self._count("states", len(changed))
            out += [Deliver(t, m) for t, m in self.fanout.changed(changed, None, now)]
        if frame.snapshot:  # the coordinator's keepalive: the TF tables again
            out += [Deliver(t, m) for t, m in self.fanout.tables(self.states.values(), now)]
        return out

    def on_alignment(self, frame: Alignment, now: float) -> list[Effect]:
        self.aligned.update(frame)
        live = [s for s in self.states.values() if not s.removed]
        return [Deliver(t, m) for t, m in self.fanout.changed(live, frame.human_id, now)] if live else []

    def _send_current(self, client: int, b: Bound, now: float) -> list[Effect]:
        topic, msgs = self.fanout.current(b, self.states, now)
        if not msgs:
            return []
        return [ToHub(lambda hub, now: [hub.send_to(client, topic, m, now) for m in msgs])]

    def _send_state_to(self, client: int, st: HologramState, now: float) -> list[Effect]:
        """The true state of ``st``'s hologram to ``client`` (its move was refused)."""
        out: list[Effect] = []
        for r in self.mapping.of_role(Role.HOLOGRAMS, self.clients.human.get(client)):
            out += self._send_current(client, Bound(r, st.hologram_id if r.per_hologram else ""), now)
        return out
