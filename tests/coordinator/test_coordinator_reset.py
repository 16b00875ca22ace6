"""Putting the table back between two games: the core's Reset, and the node's
``coord/reset`` queryable (the preload back, leases ended, journaled, one
batched state frame)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sarw_edge.coordinator import (
    Ack,
    Answer,
    Claim,
    ClaimAnswer,
    ClaimResult,
    Coordinator,
    CoordinatorConfig,
    Effect,
    JournalRow,
    ModelAdded,
    Move,
    Offer,
    OwnershipChanged,
    Remove,
    Reset,
    ResetHologram,
    Spawn,
    Spawned,
    StatesChanged,
    TokenSeen,
)
from sarw_edge.kinds.claimer import Claimer
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.node import Lockstep
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    AgentKind,
    Frame,
    Header,
    HologramStates,
    OwnershipRelease,
    Pose,
    Reply,
    TableReset,
)

WS = "rst"
MODEL = "cd" * 32


def tok(agent: str) -> str:
    return f"sarw/{WS}/live/dev/{agent}/i1"


def at(x: float) -> Pose:
    return Pose((x, 0.0, 0.0))


def answer(effects: list[Effect]) -> Ack:
    (a,) = [e.reply for e in effects if isinstance(e, Answer)]
    assert isinstance(a, Ack)
    return a


def table() -> Coordinator:
    c = Coordinator(CoordinatorConfig(claim_window_s=0.0))
    c.handle(ModelAdded(MODEL), 0.0)
    c.handle(TokenSeen(tok("r1")), 0.0)
    for hid, x in (("a", 1.0), ("b", 2.0), ("c", 3.0)):
        assert answer(c.handle(Spawn(hid, "sys", MODEL, at(x)), 0.0)).ok
    return c


def test_a_reset_puts_every_hologram_named_back_free_in_one_change() -> None:
    c = table()
    c.handle(Claim("a", "r1", AgentKind.ROBOT, tok("r1")), 1.0)
    c.handle(Move("a", "r1", at(5.0)), 1.1)
    c.handle(Offer("a", "r1", "h1"), 1.2)
    assert answer(c.handle(Remove("b", "sys"), 1.3)).ok
    before = c.version
    starts = (ResetHologram("a", MODEL, at(1.0)), ResetHologram("b", MODEL, at(2.0)))
    out = c.handle(Reset(starts, "referee"), 2.0)
    ack = answer(out)
    assert ack.ok and ack.version == before + 1
    # a held hologram: its lease ended with the reset's reason, it is back at its start
    released = [e for e in out if isinstance(e, OwnershipChanged)]
    assert [(e.hologram_id, e.agent_id, e.granted, e.reason) for e in released] == [("a", "r1", False, "reset")]
    # a removed one: spawned again
    assert [e.hologram_id for e in out if isinstance(e, Spawned)] == ["b"]
    assert {e.row.hologram_id for e in out if isinstance(e, JournalRow)} == {"a", "b"}
    (changed,) = [e for e in out if isinstance(e, StatesChanged)]
    assert [(s.hologram_id, s.owner, s.pose) for s in changed.states] == [("a", "", at(1.0)), ("b", "", at(2.0))]
    assert all(s.version >= ack.version for s in changed.states)
    # holograms not named are left as they were; the offer went with the lease
    st = c.state("c")
    assert st is not None and st.pose == at(3.0) and st.version < ack.version
    refused = answer(c.handle(Offer("a", "r1", "h1"), 2.1))
    assert not refused.ok and refused.reason == "not_holder (free)"
    assert c.counters["resets"] == 1 and c.counters["reset_releases"] == 1 and c.counters["reset_spawns"] == 1
    # and it may be claimed again at once
    (grant,) = [e.reply for e in c.handle(Claim("a", "r1", AgentKind.ROBOT, tok("r1")), 2.2) if isinstance(e, Answer)]
    assert isinstance(grant, ClaimAnswer) and grant.result is ClaimResult.GRANTED


def test_a_reset_naming_nothing_or_an_unknown_model_changes_nothing() -> None:
    c = table()
    v = c.version
    assert not answer(c.handle(Reset((), "referee"), 1.0)).ok
    gone = ResetHologram("z", "ef" * 32, at(0.0))
    ack = answer(c.handle(Reset((ResetHologram("a", MODEL, at(9.0)), gone), "referee"), 1.0))
    assert not ack.ok and "unknown_model" in ack.reason
    assert c.version == v and c.state("z") is None
    st = c.state("a")
    assert st is not None and st.pose == at(1.0)


def coordinator_params(db: str = "", **kw: Any) -> dict[str, Any]:
    return {
        "db": db,
        "holograms": [{"id": "h", "model": "tomato", "position": [1.0, 0.0, 0.0]}],
        "game": "compact-1h1r",
        "restart_grace_s": 1.0,
        **kw,
    }


def test_the_node_resets_its_preload_journaled_in_one_state_frame(tmp_path: Path) -> None:
    db = str(tmp_path / "coord.db")
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params(db))
    ls.add(Claimer, "r1", {"hologram": "h"})
    ls.add(Claimer, "r2", {"hologram": "apple", "release_after_s": 0.3})
    ls.run_until(1.0)
    assert coord.core.owner("h") == "r1" and coord.core.owner("apple") == ""
    moved = {hid: coord.core.state(hid) for hid in ("h", "apple")}
    assert all(s is not None and s.pose.position[0] != 0.0 for s in moved.values())
    got: list[tuple[str, Frame]] = []
    probe = ls.network.endpoint(WS, "probe")
    probe.subscribe(keys.pattern(WS, "holograms.state"), lambda k, f: got.append((k, f)))
    probe.subscribe(keys.pattern(WS, "coord.ownership"), lambda k, f: got.append((k, f)))
    ls.settle()
    probe.inbox.drain()
    got.clear()
    (_, reply) = probe.query(keys.key(WS, "coord.reset"), TableReset(Header(), "referee"))[0]
    ls.run_until(ls.clock.now() + 0.05)  # past the batch's few ms
    probe.inbox.drain()
    assert isinstance(reply, Reply) and reply.ok and reply.epoch == coord.epoch
    preload = {"h": (1.0, 0.0, 0.0), "bottle": (1.5, -0.2, 0.0), "apple": (-1.5, -1.2, 0.0)}
    preload |= {"tomato": (-1.78, 0.5, 1.6), "cabbage": (1.65, 1.5, 0.0)}
    for hid, xyz in preload.items():
        st = coord.core.state(hid)
        assert st is not None and st.owner == "" and st.pose.position == xyz and st.version >= reply.version
    # one batched frame with every hologram, and the holder told its lease ended
    frames = [f for _, f in got if isinstance(f, HologramStates) and not f.snapshot]
    assert len(frames) == 1
    assert {s.hologram_id for s in frames[0].states} == set(preload)
    released = [f for _, f in got if isinstance(f, OwnershipRelease)]
    assert [(r.hologram_id, r.agent_id, r.reason) for r in released] == [("h", "r1", "reset")]
    assert ls.node("r1").counters["lost"] == 1.0
    # journaled: a killed coordinator comes back with the table as the reset left it
    ls.kill("coord")
    ls.kill("r1")
    coord2 = ls.add(CoordinatorNode, "coord2", coordinator_params(db))
    for hid, xyz in preload.items():
        st = coord2.core.state(hid)
        assert st is not None and st.owner == "" and st.pose.position == xyz
    # a second reset needs nothing new: the same answer, the versions higher
    (_, again) = probe.query(keys.key(WS, "coord.reset"), TableReset(Header(), "referee"))[0]
    assert isinstance(again, Reply) and again.ok and again.epoch == coord2.epoch


def test_a_coordinator_without_a_preload_refuses_a_reset() -> None:
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", {"tick_hz": 10.0})
    probe = ls.network.endpoint(WS, "probe")
    (_, reply) = probe.query(keys.key(WS, "coord.reset"), TableReset(Header(), "referee"))[0]
    assert isinstance(reply, Reply) and not reply.ok and "no preload" in reply.reason
    assert coord.counters["resets_refused"] == 1
    assert probe.query(keys.key(WS, "coord.reset")) == []  # no payload: a rejection
    assert coord.rejections.total == 1
