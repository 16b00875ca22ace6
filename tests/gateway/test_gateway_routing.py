"""The gateway's routing, sans I/O: a headset's move goes in once and comes
back as the node's effects; the coordinator's states as each headset's messages."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest

from sarw_edge import geometry as g
from sarw_edge.gateway import rostypes
from sarw_edge.gateway.effects import Gone, Live, PassOn, Publish, Rejected, Request
from sarw_edge.gateway.events import ClientClosed, ClientPublished
from sarw_edge.gateway.fanout import Fanout
from sarw_edge.gateway.mapping import HeadsetParams
from sarw_edge.gateway.params import GatewayParams
from sarw_edge.gateway.routing import Router
from sarw_edge.gateway.world import Alignments
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    Alignment,
    Header,
    HologramMove,
    HologramState,
    OwnershipClaim,
    OwnershipGrant,
    Pose,
)

TYPES = rostypes.types()


def router() -> Router:
    p = GatewayParams(headsets=[HeadsetParams("alice")], serve=False)
    return Router(
        p, workspace="ws", source="dev/gw", device_id="dev", node_id="gw", incarnation="i1", types=TYPES, counters={}
    )


def pose_msg(x: float, y: float, w: float = 1.0) -> dict[str, Any]:
    return {
        "header": {"frame_id": "", "stamp": {"secs": 0, "nsecs": 0}},
        "pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": w}},
    }


def published(client: int, topic: str, msg: dict[str, Any]) -> ClientPublished:
    return ClientPublished(client, topic, "geometry_msgs/PoseStamped", msg, json.dumps(msg), urgent=True)


def test_a_move_comes_back_as_a_claim_then_a_hologram_move_in_map() -> None:
    r = router()
    # the headset's world: turned 90 degrees and 1 m along x in map
    r.on_alignment(Alignment(Header(), "alice", Pose((1.0, 0.0, 0.0), g.quat_from_yaw(math.pi / 2)), 1.0), 0.0)
    live, claim = r.on_hub_event(published(7, "/alice/hologram/h1", pose_msg(2.0, 0.0)), 0.1)
    token = keys.key("ws", "live", device_id="dev", node_id="gw.c7", incarnation="i1")
    assert live == Live(7, token)  # the connection's token first: its claim names it
    assert isinstance(claim, Request) and claim.key == keys.key("ws", "coord.claim", hologram_id="h1", agent_id="alice")
    assert isinstance(claim.frame, OwnershipClaim) and claim.frame.token == token
    (move,) = claim.then([(claim.key, OwnershipGrant(Header(), "h1", "alice", 1, token))], 0.2)
    assert isinstance(move, Publish) and isinstance(move.frame, HologramMove)
    assert move.key == keys.key("ws", "hologram.move", hologram_id="h1", agent_id="alice")
    assert move.frame.pose.position == pytest.approx((1.0, 2.0, 0.0))  # x of the headset is y of map
    # held now: the next move goes out at once, with no claim and no new token
    (again,) = r.on_hub_event(published(7, "/alice/hologram/h1", pose_msg(0.0, 0.0)), 0.3)
    assert isinstance(again, Publish) and again.frame.pose.position == pytest.approx((1.0, 0.0, 0.0))
    # the connection goes: its hold is released, then its token undeclared
    release, gone = r.on_hub_event(ClientClosed(7), 0.4)
    assert isinstance(release, Request) and release.key == keys.key(
        "ws", "coord.release", hologram_id="h1", agent_id="alice"
    )
    assert gone == Gone(7)


def test_bad_input_is_rejected_for_its_client_and_unmapped_topics_pass_on() -> None:
    r = router()
    (rej,) = r.on_hub_event(published(3, "/alice/hologram/h1", pose_msg(0.0, 0.0, w=0.0)), 0.0)
    assert isinstance(rej, Rejected) and rej.client == 3 and rej.source == "client 3"
    ev = published(3, "/elsewhere", pose_msg(0.0, 0.0))
    assert r.on_hub_event(ev, 0.0) == [PassOn(ev)]


def test_a_tf_route_gets_what_changed_and_the_table_at_a_keepalive() -> None:
    r = router()
    fan = Fanout(r.mapping, Alignments(), lambda topic: topic == "/alice/holograms")
    table = {f"h{i}": HologramState(f"h{i}", "m", Pose((float(i), 0.0, 0.0))) for i in range(4)}
    ((topic, msg),) = fan.changed([table["h2"]], None, 1.0)
    assert topic == "/alice/holograms"
    assert [t["child_frame_id"] for t in json.loads(msg)["transforms"]] == ["h2"]
    ((_, whole),) = fan.tables(table.values(), 1.0)
    assert [t["child_frame_id"] for t in json.loads(whole)["transforms"]] == ["h0", "h1", "h2", "h3"]
    assert fan.changed([table["h2"]], "bob", 1.0) == []  # another human's routes only
