"""ClaimLink under the lockstep driver: what the client decides on its own
(a claim nobody answers timing out) reaches ``on_change`` like an answer."""

from __future__ import annotations

from typing import Any

from sarw_edge.manipulation import ClaimLink, ClaimStatus, ClaimView
from sarw_edge.node import Lockstep, Node
from sarw_edge.protocol.frames import AgentKind


class Claimer(Node[Any]):
    KIND = "link-claimer"

    def start(self) -> None:
        self.changes: list[ClaimView] = []
        self.link = ClaimLink(self, AgentKind.ROBOT, on_change=self.changes.append, timeout_s=1.0)
        self.tick_hz = 10.0
        self.link.claim("h1")

    def tick(self, now: float) -> None:
        self.link.tick(now)


def test_a_claim_nobody_answers_times_out_and_on_change_hears_it() -> None:
    ls = Lockstep("cl", health=False)
    try:
        node = ls.add(Claimer, "r1")
        ls.run_until(3.0)  # no coordinator: every request comes back empty
        assert node.link.status("h1") is ClaimStatus.REFUSED
        assert [(v.status, v.reason) for v in node.changes] == [(ClaimStatus.REFUSED, "timeout")]
    finally:
        ls.close()
