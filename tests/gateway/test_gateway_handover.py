"""Hand-overs through the gateway: a headset takes what a robot offers it
(``/sarw/accept``) and hands a hologram it holds to a robot (``/sarw/offer``)."""

from __future__ import annotations

from typing import Any

from sarw_edge.manipulation import ClaimLink, ClaimStatus
from sarw_edge.node.base import Node
from sarw_edge.protocol.frames import AgentKind
from tests.gateway.test_gateway_node import received, runner, send, settle, world

__all__ = ["world"]


class Robot(Node[Any]):
    KIND = "test-robot"

    def start(self) -> None:
        self.claims = ClaimLink(self, AgentKind.ROBOT, agent_id="r1")
        self.tick_hz = 20.0

    def tick(self, now: float) -> None:
        self.claims.tick(now)


def test_a_headset_takes_what_a_robot_offers_and_hands_it_back(world: Any) -> None:
    ls, gw = world
    coord = ls.node("coord")
    bot = ls.add(Robot, "robot1")
    settle(ls)
    bot.claims.claim("h1")
    ls.run_until(ls.clock.now() + 0.2)
    c = runner(gw).connect()
    # not offered to alice yet: refused, the robot keeps it
    send(ls, gw, c, op="call_service", service="/sarw/accept", args={"hologram_id": "h1", "agent_id": "alice"}, id=1)
    (r,) = received(c)
    assert r["values"]["granted"] is False and r["values"]["owner"] == "r1"
    bot.claims.offer("h1", "alice")
    ls.run_until(ls.clock.now() + 0.2)
    send(ls, gw, c, op="call_service", service="/sarw/accept", args={"hologram_id": "h1", "agent_id": "alice"}, id=2)
    ls.run_until(ls.clock.now() + 0.2)
    (r,) = received(c)
    assert r["values"]["granted"] is True and coord.core.owner("h1") == "alice"
    assert bot.claims.status("h1") is ClaimStatus.TRANSFERRED
    # alice hands it back: the robot takes it, alice's hold ends
    args = {"hologram_id": "h1", "agent_id": "alice", "to_agent": "r1"}
    send(ls, gw, c, op="call_service", service="/sarw/offer", args=args, id=3)
    ls.run_until(ls.clock.now() + 0.1)
    (r,) = received(c)
    assert r["values"] == {"ok": True, "reason": ""}
    bot.claims.accept("h1")
    ls.run_until(ls.clock.now() + 0.2)
    assert coord.core.owner("h1") == "r1" and bot.claims.status("h1") is ClaimStatus.GRANTED
    assert not gw.holds.holds
    # an offer of what one does not hold is refused, with the coordinator's reason
    send(ls, gw, c, op="call_service", service="/sarw/offer", args=args, id=4)
    ls.run_until(ls.clock.now() + 0.1)
    (r,) = received(c)
    assert r["values"]["ok"] is False and "not_holder" in r["values"]["reason"]
