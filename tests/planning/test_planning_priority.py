"""The paper's task rule and the multi-robot split."""

from __future__ import annotations

from sarw_edge.planning import Candidate, TaskPriority, allocate, rank_targets
from sarw_edge.planning.priority import combine_views
from sarw_edge.protocol.frames import VptObject


def cand(hid: str, occluded: bool, cost: float, x: float = 0.0) -> Candidate:
    return Candidate(hid, (x, 0.0, 0.5), occluded, cost)


def test_occluded_first_then_highest_cost() -> None:
    cs = [cand("a", False, 0.2), cand("b", False, 0.9), cand("c", True, 0.1), cand("d", False, 0.5)]
    assert [c.hologram_id for c in rank_targets(cs)] == ["c", "b", "d", "a"]
    assert [c.hologram_id for c in rank_targets(cs, TaskPriority.COST)] == ["b", "d", "a", "c"]


def test_ties_go_to_the_nearer_then_the_smaller_id() -> None:
    cs = [cand("b", False, 0.5, x=1.0), cand("a", False, 0.5, x=3.0), cand("c", False, 0.5, x=1.0)]
    assert [c.hologram_id for c in rank_targets(cs, robot_xy=(0.0, 0.0))] == ["b", "c", "a"]
    assert [c.hologram_id for c in rank_targets(cs, TaskPriority.NEAREST, (4.0, 0.0))] == ["a", "b", "c"]


def vo(hid: str, occluded: bool, cost: float) -> VptObject:
    return VptObject(hid, 0.0, 0.0, cost, 0.0 if occluded else 1.0, occluded, False, 2.0)


def test_combine_views_over_two_humans() -> None:
    views = {"h1": [vo("a", True, 0.9), vo("b", False, 0.8)], "h2": [vo("a", False, 0.3), vo("b", False, 0.6)]}
    out = combine_views(views, ["a", "b", "z"])
    assert out["a"] == (False, 0.3)
    assert out["b"] == (False, 0.6)
    assert out["z"][0] is True


def test_two_robots_split_without_sharing_a_target() -> None:
    ranked = rank_targets([cand("far", True, 0.1, x=5.0), cand("near", False, 0.9, x=0.5), cand("x", False, 0.1)])
    a = allocate({"r1": (0.0, 0.0), "r2": (6.0, 0.0)}, ranked)
    assert a.of("r2") == "far" and a.of("r1") == "near"
    assert len(set(a.targets.values())) == len(a.targets)


def test_a_robot_keeps_its_current_target() -> None:
    ranked = rank_targets([cand("top", True, 1.0, x=0.0), cand("next", False, 0.5, x=6.0)])
    a = allocate({"r1": (6.0, 0.0), "r2": (0.0, 0.0)}, ranked, current={"r1": "top"})
    assert a.of("r1") == "top" and a.of("r2") == "next"


def test_more_robots_than_targets() -> None:
    a = allocate({"r1": (0.0, 0.0), "r2": (1.0, 0.0), "r3": (2.0, 0.0)}, [cand("only", True, 1.0, x=2.0)])
    assert a.targets == {"r3": "only"}
