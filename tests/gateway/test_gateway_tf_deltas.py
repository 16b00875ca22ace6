"""A TFMessage hologram route sends what changed, not the table, and the
whole table again with each coordinator keepalive (lockstep, real nodes)."""

from __future__ import annotations

import json
from typing import Any

from sarw_edge.gateway.server import InlineRunner
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.kinds.gateway import Gateway
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import AgentKind, Header, HologramMove, OwnershipClaim, OwnershipGrant, Pose

WS = "sim"
N = 30


def _world() -> tuple[Lockstep, Gateway, Any, Any]:
    ls = Lockstep(WS, health=False)
    holos = [{"id": f"h{i}", "model": "tomato", "position": [0.1 * i, 0.0, 0.8]} for i in range(N)]
    ls.add(CoordinatorNode, "coord", {"claim_window_ms": 0.0, "keepalive_hz": 1.0, "holograms": holos})
    gw = ls.add(Gateway, "gw", {"headsets": [{"human_id": "alice"}]})
    assert isinstance(gw.runner, InlineRunner)
    app = gw.runner.connect("app")
    gw.runner.feed(app, json.dumps({"op": "subscribe", "topic": "/alice/holograms", "type": "tf2_msgs/TFMessage"}))
    bus = ls.network.endpoint(WS, "robot")
    token = keys.key(WS, "live", device_id="bot", node_id="robot1", incarnation="i1")
    bus.declare_token(token)
    ls.run_until(0.1)
    replies = bus.query(
        keys.key(WS, "coord.claim", hologram_id="h3", agent_id="robot1"),
        OwnershipClaim(Header(), "h3", "robot1", AgentKind.ROBOT, token),
    )
    assert any(isinstance(f, OwnershipGrant) for _, f in replies)
    ls.run_until(0.2)
    app.data_to_send()  # the table on subscribe, the grant
    return ls, gw, app, bus


def _transforms(app: Any) -> list[list[str]]:
    out = []
    for text in app.data_to_send():
        m = json.loads(text)
        if m.get("topic") == "/alice/holograms":
            out.append([t["child_frame_id"] for t in m["msg"]["transforms"]])
    return out


def test_a_move_sends_the_moved_transform_and_the_keepalive_the_table() -> None:
    ls, _, app, bus = _world()
    try:
        t = ls.clock.now()
        for k in range(5):  # five moves, 50 ms apart, between two keepalives
            bus.publish(
                keys.key(WS, "hologram.move", hologram_id="h3", agent_id="robot1"),
                HologramMove(Header(stamp=t), "h3", "robot1", Pose((1.0 + 0.01 * k, 0.0, 0.9))),
            )
            ls.run_until(t + 0.05 * (k + 1))
        moves = _transforms(app)
        assert len(moves) == 5
        assert all(m == ["h3"] for m in moves)
        ls.run_until(ls.clock.now() + 1.1)  # a keepalive: the whole table comes back
        assert any(len(m) == N for m in _transforms(app))
    finally:
        ls.close()
