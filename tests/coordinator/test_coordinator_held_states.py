"""A state change held by the batching (two moves within batch_ms) goes out
when the batch's time is up, not at the coordinator's next regular tick."""

from __future__ import annotations

from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import AgentKind, Header, HologramMove, HologramStates, OwnershipClaim, Pose

WS = "sim"


def test_a_held_change_goes_out_after_batch_ms() -> None:
    ls = Lockstep(WS, health=False)
    try:
        ls.add(
            CoordinatorNode,
            "coord",
            {"claim_window_ms": 0.0, "tick_hz": 10.0, "batch_ms": 2.0, "holograms": [{"id": "h1", "model": "tomato"}]},
        )
        bus = ls.network.endpoint(WS, "robot")
        token = keys.key(WS, "live", device_id="bot", node_id="r1", incarnation="i1")
        bus.declare_token(token)
        ls.run_until(0.05)
        bus.query(
            keys.key(WS, "coord.claim", hologram_id="h1", agent_id="r1"),
            OwnershipClaim(Header(), "h1", "r1", AgentKind.ROBOT, token),
        )
        seen: list[tuple[float, float]] = []  # (when, x)

        def on_states(key: str, f: HologramStates) -> None:
            seen.extend((ls.clock.now(), s.pose.position[0]) for s in f.states if not f.snapshot)

        bus.subscribe(keys.key(WS, "holograms.state"), on_states, HologramStates)
        ls.run_until(0.2)
        seen.clear()
        move = keys.key(WS, "hologram.move", hologram_id="h1", agent_id="r1")
        t0 = ls.clock.now()
        bus.publish(move, HologramMove(Header(stamp=t0), "h1", "r1", Pose((1.0, 0.0, 0.0))))
        ls.settle()
        bus.publish(move, HologramMove(Header(stamp=t0), "h1", "r1", Pose((2.0, 0.0, 0.0))))  # same instant: held
        ls.settle()
        ls.run_until(t0 + 0.05)  # the next regular tick is 100 ms away
        assert [x for _, x in seen] == [1.0, 2.0]
        assert seen[0][0] == t0
        assert abs(seen[1][0] - (t0 + 0.002)) < 1e-6
    finally:
        ls.close()
