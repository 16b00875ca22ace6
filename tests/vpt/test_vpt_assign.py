"""Rendezvous assignment of humans to workers."""

from __future__ import annotations

from collections import Counter

from sarw_edge.protocol import keys
from sarw_edge.vpt.assign import Incarnation, WorkerSet, owner, parse_token

HUMANS = [f"h{i}" for i in range(200)]


def test_owner_is_deterministic_and_spread() -> None:
    ws = ["d/w0", "d/w1", "d/w2", "d/w3"]
    a = {h: owner(h, ws) for h in HUMANS}
    assert a == {h: owner(h, list(reversed(ws))) for h in HUMANS}
    counts = Counter(a.values())
    assert set(counts) == set(ws) and min(counts.values()) > 25
    assert owner("h", []) is None


def test_removing_a_worker_moves_only_its_humans() -> None:
    ws = ["d/w0", "d/w1", "d/w2"]
    before = {h: owner(h, ws) for h in HUMANS}
    after = {h: owner(h, ["d/w0", "d/w2"]) for h in HUMANS}
    moved = {h for h in HUMANS if before[h] != after[h]}
    assert moved == {h for h in HUMANS if before[h] == "d/w1"}


def test_a_joining_worker_takes_a_share_from_every_other() -> None:
    ws = ["d/w0", "d/w1"]
    before = {h: owner(h, ws) for h in HUMANS}
    after = {h: owner(h, [*ws, "d/w2"]) for h in HUMANS}
    taken = [before[h] for h in HUMANS if before[h] != after[h]]
    assert all(after[h] == "d/w2" for h in HUMANS if before[h] != after[h])
    assert set(taken) == {"d/w0", "d/w1"} and 40 < len(taken) < 100


def _token(node: str, inc: str = "i1") -> str:
    return keys.key("ws", "live", device_id="d", node_id=node, incarnation=inc)


def test_worker_set_counts_tokens_of_its_kind_only() -> None:
    me = Incarnation("d", "w0", "i0")
    s = WorkerSet(me, "vpt-worker")
    assert s.members() == ("d/w0",)
    assert not s.on_token(_token("w1"), True)  # kind not known yet
    assert s.on_presence("d", "w1", "i1", "vpt-worker")
    assert not s.on_presence("d", "c1", "i1", "coordinator")
    s.on_token(_token("c1"), True)
    assert s.members() == ("d/w0", "d/w1")
    assert s.on_token(_token("w1"), False)
    assert s.members() == ("d/w0",)
    assert parse_token("sarw/ws/holograms/state") is None
    assert parse_token(_token("w1")) == Incarnation("d", "w1", "i1")
