"""A hand-over over the bus: the coordinator node, and agents with ClaimLinks,
under the lockstep driver."""

from __future__ import annotations

from typing import Any

from sarw_edge.kinds import node_class
from sarw_edge.manipulation import ClaimLink, ClaimStatus, ClaimView
from sarw_edge.node.base import Node
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol.frames import AgentKind


class Agent(Node[Any]):
    KIND = "test-agent"

    def start(self) -> None:
        self.seen: list[ClaimView] = []
        kind = AgentKind.HUMAN if self.node_id.startswith("h") else AgentKind.ROBOT
        self.claims = ClaimLink(self, kind, on_change=self.seen.append)
        self.tick_hz = 20.0

    def tick(self, now: float) -> None:
        self.claims.tick(now)


def _run(ls: Lockstep, seconds: float) -> None:
    end = ls.clock.now() + seconds
    while ls.clock.now() < end:
        ls.step()


def test_a_hand_over_over_the_bus() -> None:
    ls = Lockstep(workspace="t", seed=1, health=False)
    try:
        coord = ls.add(
            node_class("coordinator"),
            "coordinator",
            {"holograms": [{"id": "cube", "model": "apple"}], "tick_hz": 50.0},
        )
        robot, other, human = ls.add(Agent, "r1"), ls.add(Agent, "r2"), ls.add(Agent, "h1")
        _run(ls, 0.2)
        robot.claims.claim("cube")
        _run(ls, 0.2)
        assert robot.claims.status("cube") is ClaimStatus.GRANTED
        robot.claims.offer("cube", "h1")
        _run(ls, 0.2)
        assert robot.claims.status("cube") is ClaimStatus.OFFERED
        assert human.claims.offers() == {"cube": "r1"} and other.claims.offers() == {}
        # nobody else gets in while it is offered, not even by accepting
        other.claims.claim("cube")
        other.claims.accept("cube")
        _run(ls, 0.5)
        assert other.claims.status("cube") is ClaimStatus.REFUSED
        assert coord.core.owner("cube") == "r1"
        # the hand-over completes only when the human takes it
        _run(ls, 1.0)
        assert coord.core.owner("cube") == "r1"
        human.claims.accept("cube")
        _run(ls, 0.2)
        assert human.claims.status("cube") is ClaimStatus.GRANTED
        assert robot.claims.status("cube") is ClaimStatus.TRANSFERRED
        assert coord.core.owner("cube") == "h1" and human.claims.offers() == {}
        assert coord.core.counters["transfers"] == 1
    finally:
        ls.close()


def test_a_withdrawn_offer_cannot_be_accepted() -> None:
    ls = Lockstep(workspace="t", seed=1, health=False)
    try:
        coord = ls.add(node_class("coordinator"), "coordinator", {"holograms": [{"id": "cube", "model": "apple"}]})
        robot, human = ls.add(Agent, "r1"), ls.add(Agent, "h1")
        _run(ls, 0.2)
        robot.claims.claim("cube")
        _run(ls, 0.2)
        robot.claims.offer("cube", "h1")
        _run(ls, 0.2)
        robot.claims.withdraw("cube")
        _run(ls, 0.2)
        assert human.claims.offers() == {} and robot.claims.status("cube") is ClaimStatus.GRANTED
        human.claims.accept("cube")
        _run(ls, 0.2)
        assert human.claims.status("cube") is ClaimStatus.REFUSED
        assert human.claims.view("cube").reason == "not_offered"
        assert coord.core.owner("cube") == "r1"
    finally:
        ls.close()
