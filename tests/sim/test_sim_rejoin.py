"""Nodes rejoin a running game, under the lockstep driver:
a robot agent killed while it carries a hologram comes back as a new
incarnation, learns from the referee that the game runs, and the game
completes; the referee answers where the game stands."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

from sarw_edge.apps.study.layout import game_nodes
from sarw_edge.kinds import node_class
from sarw_edge.manipulation import CarryState, ClaimStatus, ClaimView
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import GameState, OwnershipRelease
from sarw_edge.robot import Phase
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.referee import Collected


@contextlib.contextmanager
def compact_game(workspace: str, seed: int) -> Iterator[tuple[Lockstep, Any, dict[str, Any], dict[str, Any]]]:
    """The compact game's nodes under the lockstep driver: (driver, scenario, node specs by id, nodes by id)."""
    sc = load_scenario("compact-1h1r")
    ls = Lockstep(workspace=workspace, seed=seed, health=False)
    try:
        specs = {s.id: s for s in game_nodes(sc, "compact-1h1r", time_limit_s=600.0)}
        nodes: dict[str, Any] = {sid: ls.add(node_class(s.kind), sid, s.params) for sid, s in specs.items()}
        yield ls, sc, specs, nodes
    finally:
        ls.close()


def test_a_robot_agent_killed_while_carrying_rejoins_and_the_game_completes() -> None:
    with compact_game("rejoin", seed=3) as (ls, sc, specs, nodes):
        agent = nodes["agent-r1"]
        # carrying: to the table, or to the human for a hand-over (the default)
        ls.run_until(until=lambda: agent.brain.phase in (Phase.CARRY, Phase.DELIVER), max_steps=2_000_000)
        carried = agent.brain.carry.hologram_id
        t_kill = ls.clock.now()
        ls.kill("agent-r1")
        ls.run_until(t_kill + 2.0)
        referee = nodes["referee"]
        # the referee answers a node that asks where the game stands
        probe = ls.network.endpoint("rejoin", "probe")
        got: list[GameState] = []
        probe.request(keys.key("rejoin", "game.state"), None, lambda rs: got.extend(f for _, f in rs))
        ls.settle()
        (state,) = got
        assert state.started and not state.ended and state.scenario == sc.name
        assert set(state.collected) | set(state.remaining) == {h.id for h in sc.holograms}
        assert carried in state.remaining
        # the new incarnation of the agent asks too, instead of waiting for a start that has passed
        again = ls.add(node_class("robot-agent"), "agent-r1", specs["agent-r1"].params)
        assert again.active and again.counters.get("game_joined_running") == 1.0
        ls.run_until(until=lambda: referee.result is not None, max_steps=5_000_000)
        assert referee.result.reason == "complete"
        played_on = again.counters.get("delivered", 0.0) + again.counters.get("handed_over", 0.0)
        assert played_on >= 1.0  # it played on


def test_late_claim_news_of_another_hologram_leaves_the_carried_one_in_hand() -> None:
    """While the robot carries X, news about another hologram Y arrives late,
    as it does after its host was cut off (a claim of Y that timed out, a lease
    on Y that ended): the robot notes it and carries X on, and the game
    completes. (Before, a refusal of Y set the robot idle with X still in
    hand; it then failed to start a new carry on every tick and held X to the
    end of the game.)"""
    with compact_game("late", seed=3) as (ls, sc, _, nodes):
        agent = nodes["agent-r1"]
        ls.run_until(until=lambda: agent.brain.phase in (Phase.CARRY, Phase.DELIVER), max_steps=2_000_000)
        carried, phase = agent.brain.carry.hologram_id, agent.brain.phase
        other = next(h.id for h in sc.holograms if h.id != carried)
        agent.on_claim(ClaimView(other, ClaimStatus.REFUSED, "h1", "timeout"))
        agent.on_claim(ClaimView(other, ClaimStatus.LOST, "", "lease ended"))
        brain = agent.brain
        assert (brain.carry.hologram_id, brain.carry.state, brain.phase) == (carried, CarryState.CARRYING, phase)
        assert agent.brain.refused.get(other) is not None  # noted: not claimed again before the back-off
        referee = nodes["referee"]
        ls.run_until(until=lambda: referee.result is not None, max_steps=5_000_000)
        assert referee.result.reason == "complete"
        assert agent.rejections.total == 0 and agent.errors.total == 0
        assert any(k in ("released", "handed_over") and h == carried for _, k, h in agent.brain.decisions)


def test_a_robot_host_cut_off_while_carrying_plays_on_once_healed() -> None:
    """The lab's partition under the lockstep driver: while the robot carries,
    its host (base, agent, VPT worker) is cut off for 10 s. The coordinator
    ends the robot's lease at once and frees the hologram; once healed the
    robot learns it, plays on without a rejection or an error, and the game
    completes with every hologram collected once."""
    with compact_game("cut", seed=5) as (ls, sc, _, nodes):
        agent, referee = nodes["agent-r1"], nodes["referee"]
        probe = ls.network.endpoint("cut", "probe")  # on the coordinator's side
        released: list[tuple[float, OwnershipRelease]] = []
        probe.subscribe(
            keys.pattern("cut", "coord.ownership"),
            lambda k, f: released.append((ls.clock.now(), f)) if isinstance(f, OwnershipRelease) else None,
        )
        ls.run_until(until=lambda: agent.brain.phase in (Phase.CARRY, Phase.DELIVER), max_steps=2_000_000)
        carried, t_cut = agent.brain.carry.hologram_id, ls.clock.now()
        ls.partition(["base-r1", "agent-r1", "vpt"])
        ls.run_until(t_cut + 10.0)
        # the lease ended at once (the human goes on meanwhile)
        assert [(f.hologram_id, t) for t, f in released if f.agent_id == "r1" and t >= t_cut] == [(carried, t_cut)]
        ls.heal()
        ls.run_until(until=lambda: referee.result is not None, max_steps=5_000_000)
        assert referee.result.reason == "complete"
        collected = [e.hologram_id for e in referee.events if isinstance(e, Collected)]
        assert sorted(collected) == sorted(h.id for h in sc.holograms)
        assert agent.rejections.total == 0 and agent.errors.total == 0
        assert agent.brain.carry.state is CarryState.IDLE
