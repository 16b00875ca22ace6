"""The workspace's own rosbridge services (``<services_prefix>/...``, ``/sarw``
by default), their types in ``protocols/ros/sarw_msgs/srv/``:

=====================  ==============================  =========================
service                type                            does
=====================  ==============================  =========================
``/sarw/claim``        ``sarw_msgs/Claim``             hold a hologram until released
``/sarw/release``      ``sarw_msgs/Release``           put it down
``/sarw/accept``       ``sarw_msgs/Accept``            take a hologram offered to
                                                       this human (a hand-over)
``/sarw/offer``        ``sarw_msgs/Offer``             hand a held hologram to a
                                                       named agent (``to_agent``
                                                       empty: withdraw the offer)
``/sarw/list_holograms`` ``sarw_msgs/ListHolograms``   every hologram (map, ROS axes)
``/sarw/spawn_hologram`` ``sarw_msgs/SpawnHologram``   a bundled model (``model``) or
                                                       a mesh (``mesh_b64`` +
                                                       ``mesh_format``) at ``pose``
``/sarw/remove_hologram`` ``sarw_msgs/RemoveHologram`` take it out
=====================  ==============================  =========================

One convention for all: the call's ``args`` are checked and filled against
the request type (an unknown field or a wrong type is refused naming the
field); the answer is the response type, a success with ``result: true``, or
a refusal with ``result: false`` whose values say why (``reason``, and for a
claim or an accept the ``owner``). A hand-over is the coordinator's atomic
transfer (``coord/offer/<id>/<holder>``, ``coord/accept/<id>/<taker>``): the
hologram stays its holder's until the one it is offered to accepts. Spawns and removals go through the coordinator
(``coord/upload/<hash>`` for a mesh it does not have, then
``coord/spawn/<id>/<actor>`` / ``coord/remove/<id>/<actor>``, journaled before
the reply); the actor is the connection's human, else the connection itself
(``<node_id>.c<client>``, an agent that never holds a hologram), the only
agents the access rules let this gateway spawn and remove as. A
spawn's pose is in the headset's own world frame and axes, turned into
``map`` with that headset's newest alignment.
"""

from __future__ import annotations

import base64
import binascii
from collections.abc import Mapping
from typing import Any

from sarw_edge.data.models import game_model_bytes
from sarw_edge.errors import GatewayError, KeyExprError, SarwError
from sarw_edge.gateway import holds as hd
from sarw_edge.gateway import rosmsg
from sarw_edge.gateway.effects import Effect, Replies, Request, Stamps, ToHub
from sarw_edge.gateway.events import ServiceRequested
from sarw_edge.gateway.rostypes import FieldError, Types
from sarw_edge.gateway.world import Alignments, Clients
from sarw_edge.holograms.model import content_hash, load_model
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import HologramRemove, HologramSpawn, HologramState, HologramStates, ModelBlob, Reply

#: what a call leads to: the node's effects, and the holds' (the routing turns those into the node's)
Step = Effect | hd.Effect

#: service name (after the prefix) -> its sarw_msgs type
SERVICES = {
    "claim": "sarw_msgs/Claim",
    "release": "sarw_msgs/Release",
    "accept": "sarw_msgs/Accept",
    "offer": "sarw_msgs/Offer",
    "list_holograms": "sarw_msgs/ListHolograms",
    "spawn_hologram": "sarw_msgs/SpawnHologram",
    "remove_hologram": "sarw_msgs/RemoveHologram",
}
MESH_FORMATS = ("glb", "obj", "ply", "stl")


class WorkspaceServices:
    """The ``/sarw/...`` services of one gateway, sans I/O: each call's
    answers and requests come back as effects."""

    def __init__(
        self,
        prefix: str,
        types: Types,
        holds: hd.Holds,
        states: Mapping[str, HologramState],
        clients: Clients,
        aligned: Alignments,
        stamps: Stamps,
        counters: dict[str, float],
    ) -> None:
        pre = prefix.rstrip("/")
        self.types = {f"{pre}/{name}": typ for name, typ in SERVICES.items()}
        self.claim, self.release, self.accept = f"{pre}/claim", f"{pre}/release", f"{pre}/accept"
        self.hub_types = types
        self.holds = holds
        self.states = states
        self.clients = clients
        self.aligned = aligned
        self.stamps = stamps
        self.counters = counters
        #: claim calls waiting for the hold's decision: (client, hologram) -> call ids
        self.claim_calls: dict[tuple[int, str], list[int]] = {}

    @property
    def names(self) -> list[str]:
        return sorted(self.types)

    @staticmethod
    def reply(call: int, ok: bool, values: Any) -> ToHub:
        """Answer the hub's service call ``call`` (on the hub's thread)."""
        return ToHub(lambda hub, now: hub.reply_service(call, ok, values))

    def refuse(self, ev: ServiceRequested, reason: str, **more: Any) -> ToHub:
        """A refusal: ``result: false``, the response type's fields with why."""
        typ = self.types[ev.service]
        fill = self.hub_types.response_filler(typ, rosmsg.TimeStyle.ROS1)
        values: dict[str, Any] = {"reason": reason, **more}
        return self.reply(ev.call_id, False, fill(values) if fill is not None else values)

    def answer_claims(self, client: int, hologram_id: str, ok: bool, owner: str, reason: str) -> list[Effect]:
        calls = self.claim_calls.pop((client, hologram_id), [])
        return [self.reply(call, ok, {"granted": ok, "owner": owner, "reason": reason}) for call in calls]

    # ------------------------------------------------------------------ calls

    def handle(self, ev: ServiceRequested, now: float, out: list[Step]) -> None:
        """Effects of the call to ``out``; a refused call is answered, then
        its error raised (the routing counts it)."""
        fill = self.hub_types.request_filler(self.types[ev.service], rosmsg.TimeStyle.ROS1)
        try:
            args = fill(ev.args if isinstance(ev.args, dict) else {"": ev.args}) if fill is not None else {}
        except FieldError as err:
            out.append(self.refuse(ev, str(err)))
            raise
        name = ev.service.rsplit("/", 1)[1]
        try:
            match name:
                case "list_holograms":
                    out.append(Request(self.stamps.key("coord.snapshot"), None, lambda r, now: self._list(ev, r)))
                case "claim" | "release" | "accept":
                    self._hold_call(ev, args, now, out)
                case "offer":
                    self._offer(ev, args, now, out)
                case "spawn_hologram":
                    out.append(self._spawn(ev, args, now))
                case "remove_hologram":
                    out.append(self._remove(ev, args, now))
        except SarwError as err:
            out.append(self.refuse(ev, str(err)))
            raise

    def _actor(self, ev: ServiceRequested) -> str:
        """Who a spawn or removal acts as (any authenticated connection may do
        both): the connection's human, else the connection itself,
        ``<node_id>.c<client>``. The key names it (``coord/remove/<id>/<actor>``),
        and the access rules allow this gateway's humans and ``<node_id>.c$*``
        only, so a removal of a hologram someone else holds is refused."""
        return self.clients.human_of(ev.client, ev.humans) or f"{self.clients.node_id}.c{ev.client}"

    def _agent(self, ev: ServiceRequested, given: str, hologram_id: str) -> str:
        """Who a claim, release, accept or offer acts for: ``agent_id``, else
        the human the connection holds the hologram for or publishes as, else
        its only human. It must be one of the gateway's headsets' humans that the
        connection's token speaks for (the access rules allow no other)."""
        speaks = sorted(h.human_id for h in self.clients.headsets if ev.humans is None or h.human_id in ev.humans)
        agent = given
        if not agent:
            held = self.holds.holds.get((ev.client, hologram_id))
            agent = held.human_id if held else self.clients.human_of(ev.client, ev.humans)
            if not agent and len(speaks) == 1:
                agent = speaks[0]
        if agent not in speaks:
            self.counters["services_refused"] = self.counters.get("services_refused", 0.0) + 1
            raise GatewayError(
                f"{ev.service}: args.agent_id: expected a human this connection speaks for "
                f"({', '.join(speaks) or 'none'}), got {agent!r}",
                field="agent_id",
                cause="gateway:agent_id",
            )
        return agent

    @staticmethod
    def _hologram_id(value: str, field: str) -> str:
        if not value:
            raise KeyExprError(f"field {field!r}: expected a hologram id, got ''", field=field)
        return keys.check_id(value, field)

    def _hold_call(self, ev: ServiceRequested, args: dict[str, Any], now: float, out: list[Step]) -> None:
        """A claim, an accept (both answered when the hold is decided) or a release."""
        holo = self._hologram_id(args["hologram_id"], "hologram_id")
        agent = self._agent(ev, args["agent_id"], holo)
        token = self.clients.token(ev.client, out.append)
        if ev.service == self.claim:
            self.claim_calls.setdefault((ev.client, holo), []).append(ev.call_id)
            out += self.holds.claim(ev.client, agent, holo, token, now)
        elif ev.service == self.accept:  # answered like a claim
            self.claim_calls.setdefault((ev.client, holo), []).append(ev.call_id)
            out += self.holds.accept(ev.client, agent, holo, token, now)
        else:
            out += self.holds.release_for(ev.client, agent, holo, token, ev.call_id, now)

    def _offer(self, ev: ServiceRequested, args: dict[str, Any], now: float, out: list[Step]) -> None:
        """Offer a held hologram to ``to_agent`` (empty: withdraw the offer),
        answered with the coordinator's Reply."""
        holo = self._hologram_id(args["hologram_id"], "hologram_id")
        agent = self._agent(ev, args["agent_id"], holo)
        to_agent = args["to_agent"]
        if to_agent:
            keys.check_id(to_agent, "to_agent")
        cc = self.holds.claimant(ev.client, agent, self.clients.token(ev.client, out.append))
        sent = cc.offer(holo, to_agent, now) if to_agent else cc.withdraw(holo, now)

        def answered(replies: Replies, now: float) -> list[Effect]:
            cc.on_offer_reply(holo, replies, now)  # answered: no more resending
            return self._acked(ev, replies)

        out.append(Request(sent.key, sent.frame, answered))

    def _list(self, ev: ServiceRequested, replies: Replies) -> list[Effect]:
        states = dict(self.states)
        for _, f in replies:
            if isinstance(f, HologramStates):
                states = {s.hologram_id: s for s in f.states if not s.removed}
        return [
            self.reply(ev.call_id, True, rosmsg.hologram_list(sorted(states.values(), key=lambda s: s.hologram_id)))
        ]

    # ------------------------------------------------------------------ spawn and remove

    def _spawn(self, ev: ServiceRequested, args: dict[str, Any], now: float) -> Request:
        holo = self._hologram_id(args["id"], "id")
        if args["model"] and args["mesh_b64"]:
            raise FieldError("fields 'model', 'mesh_b64': expected one of them, got both", field="model")
        if args["model"]:
            data, fmt = game_model_bytes(args["model"]), "glb"
        elif args["mesh_b64"]:
            fmt = args["mesh_format"].lower().lstrip(".")
            if fmt not in MESH_FORMATS:
                raise FieldError(
                    f"field 'mesh_format': expected one of {list(MESH_FORMATS)}, got {args['mesh_format']!r}",
                    field="mesh_format",
                )
            try:
                data = base64.b64decode(args["mesh_b64"], validate=True)
            except (binascii.Error, ValueError):
                raise FieldError("field 'mesh_b64': expected base64 text", field="mesh_b64") from None
            load_model(data, fmt, name=holo)  # parses, or a ModelError says why (before anything is sent)
        else:
            raise FieldError("fields 'model', 'mesh_b64': expected a model name or a mesh, got neither", field="model")
        headset = self.clients.headset_of(ev.client, ev.humans)
        pose = rosmsg.pose_from_msg(args["pose"], headset.axes if headset else rosmsg.Axes.ROS, "pose")
        if headset is not None:  # in the headset's world: to map
            pose = self.aligned.to_map(headset.human_id, pose)
        agent = self._actor(ev)
        model_hash = content_hash(data)
        spawn = HologramSpawn(self.stamps.header(now, stream="spawn"), holo, agent, model_hash, pose)

        def uploaded(replies: Replies, now: float) -> list[Effect]:
            if not any(isinstance(f, Reply) and f.ok for _, f in replies):
                return self._acked(ev, replies, id=holo)
            key = self.stamps.key("coord.spawn", hologram_id=holo, agent_id=agent)
            return [Request(key, spawn, lambda replies, now: self._acked(ev, replies, id=holo))]

        blob = ModelBlob(self.stamps.header(now, stream="upload"), model_hash, fmt, data)
        return Request(self.stamps.key("coord.upload", model_hash=model_hash), blob, uploaded)

    def _remove(self, ev: ServiceRequested, args: dict[str, Any], now: float) -> Request:
        holo = self._hologram_id(args["id"], "id")
        agent = self._actor(ev)
        rm = HologramRemove(self.stamps.header(now, stream="remove"), holo, agent)
        key = self.stamps.key("coord.remove", hologram_id=holo, agent_id=agent)
        return Request(key, rm, lambda replies, now: self._acked(ev, replies))

    def _acked(self, ev: ServiceRequested, replies: Replies, **more: Any) -> list[Effect]:
        """The coordinator's Reply as the service's answer."""
        answers = [f for _, f in replies if isinstance(f, Reply)]
        if not answers:
            return [self.refuse(ev, "no coordinator answered", **more)]
        if any(f.ok for f in answers):
            return [self.reply(ev.call_id, True, {"ok": True, "reason": "", **more})]
        return [self.refuse(ev, answers[0].reason or "refused", **more)]
