"""Whole games under the lockstep driver, through the real coordinator, VPT
worker and robot agent nodes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from sarw_edge.apps.study.layout import game_nodes
from sarw_edge.apps.study.study import Recorder, StudyConfig, run_game, run_study
from sarw_edge.kinds import node_class
from sarw_edge.manipulation import ClaimLink, ClaimStatus
from sarw_edge.node.base import Node
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol.frames import AgentKind, HologramMove, VptObject, VptObjects
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.world import World


def test_a_short_game_ends_with_every_hologram_on_the_table() -> None:
    sc = load_scenario("compact-1h1r")
    tr = run_game(sc, "compact-1h1r", seed=1)
    assert tr.reason == "complete"
    assert sorted(tr.collected_by) == sorted(h.id for h in sc.holograms)
    assert tr.conflicts == 0 and tr.foreign_moves == 0
    # both kinds of agent took part, through the coordinator
    assert {a for a in tr.collected_by.values()} <= {"h1", "r1"}
    assert any(e["kind"] == "grant" and e["agent_id"] == "r1" for e in tr.events)


def test_two_humans_and_two_robots_finish_without_conflicting_claims() -> None:
    sc = load_scenario("team-2h2r")
    tr = run_game(sc, "team-2h2r", seed=2)
    assert tr.reason == "complete"
    assert len(tr.collected_by) == 6
    assert tr.conflicts == 0 and tr.foreign_moves == 0
    grants = [e for e in tr.events if e["kind"] == "grant"]
    # no hologram was granted while another agent held it, but by a hand-over
    # the holder offered to that agent
    holder: dict[str, str] = {}
    offered: dict[str, str] = {}
    for e in tr.events:
        if e["kind"] == "offer":
            assert holder.get(e["hologram_id"]) == e["agent_id"]
            offered[e["hologram_id"]] = e["detail"]
        if e["kind"] == "grant":
            old = holder.get(e["hologram_id"], "")
            handed = old and offered.get(e["hologram_id"]) == e["agent_id"]
            assert old in ("", e["agent_id"]) or (handed and e["detail"] == f"transferred from {old}")
            holder[e["hologram_id"]] = e["agent_id"]
            offered.pop(e["hologram_id"], None)
        elif e["kind"] == "release":
            holder.pop(e["hologram_id"], None)
    assert {e["agent_id"] for e in grants} & {"r1", "r2"}


class FakeVpt(Node[Any]):
    """Publishes a crafted object-level VPT of human h1 at 2 Hz."""

    KIND = "fake-vpt"
    LOOKS: dict[str, tuple[bool, float]] = {}

    def start(self) -> None:
        self.tick_hz = 2.0

    def tick(self, now: float) -> None:
        objs = [
            VptObject(h, c * 3.14, c * 3.14, c, 0.0 if o else 1.0, o, False, 2.0)
            for h, (o, c) in sorted(self.LOOKS.items())
        ]
        self.publish(
            self.key("human.vpt.objects", human_id="h1"),
            VptObjects(self.header("map", stream="vpt"), "h1", (0.0, 0.0, 1.6), (1.0, 0.0, 0.0), objs),
        )


class Holder(Node[Any]):
    """An agent that claims one hologram and keeps it."""

    KIND = "holder"
    TARGET = "cabbage"

    def start(self) -> None:
        self.link = ClaimLink(self, AgentKind.HUMAN, agent_id="hx")
        self.tick_hz = 5.0
        self.asked = False

    def tick(self, now: float) -> None:
        self.link.tick(now)
        if not self.asked:
            self.link.claim(self.TARGET)
            self.asked = True


def _robot_only(
    ls: Lockstep, scenario: str, kinds: tuple[str, ...] = ("coordinator", "sim-robot", "robot-agent")
) -> tuple[Any, Recorder]:
    sc = load_scenario(scenario)
    rec = ls.add(Recorder, "recorder")
    agent = None
    # the paper text's rule, and no human to hand over to: the robot delivers to the table
    robot = {"rule": "occluded-then-cost", "delivery": "table"}
    for spec in game_nodes(sc, scenario, referee=False, agent_params=robot):
        if spec.kind in kinds:
            node = ls.add(node_class(spec.kind), spec.id, spec.params)
            if spec.kind == "robot-agent":
                agent = node
    return agent, rec


def test_on_a_crafted_scene_the_robot_takes_occluded_first_then_highest_cost() -> None:
    FakeVpt.LOOKS = {"bottle": (False, 0.2), "apple": (False, 0.7), "tomato": (True, 0.1), "cabbage": (True, 0.5)}
    ls = Lockstep(workspace="t1", seed=0, health=False)
    try:
        ls.add(FakeVpt, "vpt")
        agent, rec = _robot_only(ls, "compact-1h1r")
        ls.run_until(t_end=400.0, until=lambda: agent.counters.get("delivered", 0) >= 4)
        carried = [h for _, kind, h in agent.brain.decisions if kind == "carry"]
        assert carried == ["cabbage", "tomato", "apple", "bottle"]
        assert rec.foreign_moves == 0
    finally:
        ls.close()


def test_a_robot_never_moves_a_hologram_it_does_not_own() -> None:
    FakeVpt.LOOKS = {"bottle": (False, 0.2), "apple": (False, 0.7), "tomato": (False, 0.1), "cabbage": (True, 0.9)}
    ls = Lockstep(workspace="t2", seed=0, health=False)
    moves: list[HologramMove] = []
    try:
        _robot_only(ls, "compact-1h1r", ("coordinator",))
        holder = ls.add(Holder, "holder")
        ls.run_until(t_end=1.0)
        assert holder.link.status("cabbage") is ClaimStatus.GRANTED
        ls.add(FakeVpt, "vpt")
        agent, rec = _robot_only(ls, "compact-1h1r", ("sim-robot", "robot-agent"))
        tap = ls.network.endpoint("t2", "tap")
        tap.subscribe("sarw/t2/hologram/*/move/*", lambda k, f: moves.append(f), HologramMove)
        ls.run_until(t_end=300.0, until=lambda: agent.counters.get("delivered", 0) >= 3)
        tap.inbox.drain()
        assert agent.counters.get("delivered", 0) == 3
        assert rec.foreign_moves == 0
        robot_moves = [m for m in moves if m.agent_id == "r1"]
        assert robot_moves and all(m.hologram_id != "cabbage" for m in robot_moves)
        world = World.build(load_scenario("compact-1h1r"))
        assert not any(h == "cabbage" for _, k, h in agent.brain.decisions if k == "carry")
        assert world.models  # the scene was the one the agent planned in
    finally:
        ls.close()


def test_the_same_seed_gives_the_same_study(tmp_path: Path) -> None:
    cfg = StudyConfig(trials=1, seed=7, scenario="compact-1h1r")
    a = run_study(cfg, tmp_path)
    b = run_study(cfg, None)
    assert a["groups"] == b["groups"]
    assert a["welch_t"] != a["welch_t"] or a["welch_t"] == b["welch_t"]  # nan with n = 1
    res = json.loads((tmp_path / "results.json").read_text())
    for g in ("human", "human_robot"):
        assert set(res["groups"][g]) >= {"n", "times_s", "mean_s", "median_s", "std_s"}
        assert res["groups"][g]["n"] == 1
    assert {"welch_t", "welch_df", "p_value", "seed", "version"} <= set(res)
    lines = [json.loads(x) for x in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert {x["group"] for x in lines} == {"human", "human_robot"}
    for name in ("fig5b_costs.png", "fig7_times.png", "fig6_map.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv", [["scenarios"], ["study", "--trials", "0"], ["game", "--scenario", "nope"]])
def test_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    from sarw_edge.apps.study.cli import main

    rc = main(argv)
    out = capsys.readouterr()
    if argv == ["scenarios"]:
        assert rc == 0 and "paper-1h1r" in out.out
    else:
        assert rc == 2 and out.err.startswith("error:")


def test_a_game_with_the_alignment_node_in_the_loop() -> None:
    """Headsets report in their own (offset) worlds; the alignment node aligns
    them from the robot's sightings, so the VPT worker and the robot run."""
    sc = load_scenario("compact-1h1r")
    tr = run_game(sc, "compact-1h1r", seed=3, alignment=True)
    assert tr.reason == "complete"
    assert tr.first_vpt  # head_map came from the alignment, VPT from the worker
    assert tr.conflicts == 0 and tr.foreign_moves == 0


def test_the_robot_plans_on_the_headsets_spatial_mesh_without_a_map() -> None:
    """No prebuilt map: the agent's grid comes from the spatial-mapping mesh
    the headset publishes, and the table from the game."""
    sc = load_scenario("compact-1h1r")
    agent = {"map": "", "map_source": "spatial-mesh", "game": "compact-1h1r"}
    tr = run_game(sc, "compact-1h1r", seed=4, agent_params=agent)
    assert tr.reason == "complete"
    assert tr.agent_counters["agent-r1"].get("meshes", 0) >= 1  # it did build its grid from the mesh
    assert any(e["kind"] == "grant" and e["agent_id"] == "r1" for e in tr.events)  # and it fetched some
    assert tr.conflicts == 0 and tr.foreign_moves == 0
