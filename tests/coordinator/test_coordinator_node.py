"""The coordinator node under the lockstep driver, with claimer nodes as agents."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sarw_edge.data.models import game_model_bytes
from sarw_edge.holograms import content_hash, export_mesh
from sarw_edge.kinds.claimer import Claimer
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.node import Lockstep
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    AgentKind,
    Frame,
    Header,
    HologramMove,
    HologramMoves,
    HologramPose,
    HologramRemove,
    HologramSpawn,
    HologramStates,
    ModelBlob,
    ModelRef,
    OwnershipClaim,
    OwnershipGrant,
    OwnershipRefusal,
    OwnershipRelease,
    Pose,
    Reply,
)

WS = "sim"


def coordinator_params(db: str = "", **kw: Any) -> dict[str, Any]:
    return {
        "db": db,
        "holograms": [{"id": "h", "model": "tomato", "position": [1.0, 0.0, 0.0]}],
        "restart_grace_s": 1.0,
        **kw,
    }


def events(ls: Lockstep, stream: str) -> list[tuple[str, Frame]]:
    got: list[tuple[str, Frame]] = []
    probe = ls.network.endpoint(WS, f"probe-{stream}")
    probe.subscribe(keys.pattern(WS, stream), lambda k, f: got.append((k, f)))
    return got


def drain(ls: Lockstep) -> None:
    for e in ls.network.endpoints:
        e.inbox.drain()


def test_contention_human_wins_the_window_and_only_the_holder_moves() -> None:
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params())
    owners = events(ls, "coord.ownership")
    agents = {
        "r1": ls.add(Claimer, "r1", {"hologram": "h", "kind": "robot"}),
        "r2": ls.add(Claimer, "r2", {"hologram": "h", "kind": "robot"}),
        "hum": ls.add(Claimer, "hum", {"hologram": "h", "kind": "human", "speed": 0.5}),
    }
    ls.run_until(1.0)
    drain(ls)
    assert coord.core.owner("h") == "hum"
    assert [a.counters["granted"] for a in agents.values()] == [0.0, 0.0, 1.0]
    assert [a.counters["refused"] for a in agents.values()] == [1.0, 1.0, 0.0]
    assert agents["r1"].outcome is not None and agents["r1"].outcome.owner == "hum"
    grants = [f for _, f in owners if isinstance(f, OwnershipGrant)]
    assert [g.agent_id for g in grants] == ["hum"]
    st = coord.core.state("h")
    assert st is not None and st.owner == "hum" and st.pose.position[0] > 1.2  # carried along +x
    assert coord.counters["states_published"] > 10
    # a move from another agent changes nothing and is counted
    bus = ls.network.endpoint(WS, "rogue")
    before = coord.core.state("h")
    bus.publish(
        keys.key(WS, "hologram.move", hologram_id="h", agent_id="r1"),
        HologramMove(Header(), "h", "r1", Pose((9.0, 9.0, 0.0))),
    )
    ls.settle()
    assert coord.core.state("h") == before
    assert coord.core.counters["moves_refused"] == 1


def test_killed_holder_frees_the_hologram_where_it_last_was() -> None:
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params())
    owners = events(ls, "coord.ownership")
    ls.add(Claimer, "r1", {"hologram": "h"})
    ls.run_until(0.5)
    assert coord.core.owner("h") == "r1"
    last = coord.core.state("h")
    ls.kill("r1")
    drain(ls)
    st = coord.core.state("h")
    assert st is not None and last is not None
    assert st.owner == "" and st.pose == last.pose and st.version > last.version
    rel = [f for _, f in owners if isinstance(f, OwnershipRelease)]
    assert [(r.agent_id, r.reason) for r in rel] == [("r1", "lease_ended")]


def test_restart_keeps_live_holders_and_every_hologram(tmp_path: Path) -> None:
    db = str(tmp_path / "coord.db")
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params(db, flush_interval_ms=50.0))
    ls.add(Claimer, "r1", {"hologram": "h"})
    ls.add(Claimer, "r2", {"hologram": "h", "claim_after_s": 5.0})  # claims while the coordinator is down
    ls.run_until(1.0)
    assert coord.core.owner("h") == "r1"
    before = coord.core.state("h")
    assert before is not None
    ls.kill("coord")  # no stop(): the journal is as a SIGKILL leaves it
    ls.run_until(1.2)
    coord2 = ls.add(CoordinatorNode, "coord2", coordinator_params(db))
    assert coord2.restored == 1
    st = coord2.core.state("h")
    assert st is not None and st.owner == "r1"
    # r1 held its newest move through the outage and sent it as the new
    # incarnation came up: the pose is where r1 was at 1.2 s (it moves at 0.2 m/s)
    assert abs(st.pose.position[0] - (before.pose.position[0] + 0.2 * 0.2)) <= 0.2 * (0.02 + 1e-6)
    assert ls.node("r1").link.client.counters["moves_held"] >= 1
    ls.run_until(8.0)  # past the restart grace: r1's token is alive, so it keeps it
    assert coord2.core.owner("h") == "r1"
    st2 = coord2.core.state("h")
    assert st2 is not None and st2.pose.position[0] > st.pose.position[0]  # moves apply again
    assert st2.version > before.version  # versions resume above every one handed out
    assert ls.node("r2").counters["refused"] == 1.0


def test_restart_releases_holders_that_died(tmp_path: Path) -> None:
    db = str(tmp_path / "coord.db")
    ls = Lockstep(WS)
    ls.add(CoordinatorNode, "coord", coordinator_params(db))
    ls.add(Claimer, "r1", {"hologram": "h"})
    ls.run_until(0.5)
    ls.kill("coord")
    ls.kill("r1")
    coord2 = ls.add(CoordinatorNode, "coord2", coordinator_params(db, restart_grace_s=1.0))
    assert coord2.core.owner("h") == "r1"
    ls.run_until(2.0)
    assert coord2.core.owner("h") == ""


def test_late_joiner_gets_snapshot_model_bytes_and_upload_spawn() -> None:
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params())
    refs = events(ls, "hologram.model")
    ls.run_until(0.3)
    late = ls.network.endpoint(WS, "late")
    (_, snap) = late.query(keys.key(WS, "coord.snapshot"))[0]
    assert isinstance(snap, HologramStates) and snap.snapshot
    (state,) = snap.states
    assert state.hologram_id == "h" and state.model_hash == content_hash(game_model_bytes("tomato"))
    (_, blob) = late.query(keys.key(WS, "model", model_hash=state.model_hash))[0]
    assert isinstance(blob, ModelBlob) and content_hash(blob.data) == state.model_hash
    assert late.query(keys.key(WS, "model", model_hash="0" * 64)) == []

    # spawning needs a known model: upload first
    import trimesh

    data = export_mesh(trimesh.creation.box((0.2, 0.2, 0.2)), "glb")
    mh = content_hash(data)
    spawn = HologramSpawn(Header(), "box1", "late", mh, Pose((2.0, 0.0, 0.0)))
    (_, r1) = late.query(keys.key(WS, "coord.spawn", hologram_id="box1", agent_id="late"), spawn)[0]
    assert isinstance(r1, Reply) and not r1.ok and "unknown_model" in r1.reason
    bad = ModelBlob(Header(), mh, "glb", data + b"x")
    (_, r2) = late.query(keys.key(WS, "coord.upload", model_hash=mh), bad)[0]
    assert isinstance(r2, Reply) and not r2.ok
    (_, r3) = late.query(keys.key(WS, "coord.upload", model_hash=mh), ModelBlob(Header(), mh, "glb", data))[0]
    assert isinstance(r3, Reply) and r3.ok
    (_, r4) = late.query(keys.key(WS, "coord.spawn", hologram_id="box1", agent_id="late"), spawn)[0]
    assert isinstance(r4, Reply) and r4.ok
    ls.settle()
    drain(ls)
    assert coord.core.state("box1") is not None
    spheres = {f.hologram_id: f.sphere_radius for _, f in refs if isinstance(f, ModelRef)}
    assert spheres["box1"] > 0.17  # half the box diagonal: 0.173


def test_keepalive_republishes_the_table_and_bad_requests_are_counted() -> None:
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params(keepalive_hz=2.0))
    states = events(ls, "holograms.state")
    ls.run_until(2.05)
    drain(ls)
    snaps = [f for _, f in states if isinstance(f, HologramStates) and f.snapshot]
    assert len(snaps) >= 4
    late = ls.network.endpoint(WS, "late")
    assert late.query(keys.key(WS, "coord.claim", hologram_id="h", agent_id="x")) == []  # no payload
    assert coord.rejections.total == 1


def test_a_removal_acts_as_the_agent_in_its_key() -> None:
    """A removal on alice's key whose frame names the holder r1 is refused by
    the bus before the coordinator sees it (counted, ``key_id``), and one as
    alice herself is refused by the coordinator: r1 holds the hologram, which
    stays r1's."""
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params())
    ls.add(Claimer, "r1", {"hologram": "h", "kind": "robot"})
    ls.run_until(1.0)
    drain(ls)
    assert coord.core.owner("h") == "r1"
    gw = ls.network.endpoint(WS, "gateway")
    as_alice = keys.key(WS, "coord.remove", hologram_id="h", agent_id="alice")
    assert as_alice == f"sarw/{WS}/coord/remove/h/alice"
    assert gw.query(as_alice, HologramRemove(Header(), "h", "r1")) == []
    assert coord.rejections.counts == {"key_id": 1}
    ((_, refused),) = gw.query(as_alice, HologramRemove(Header(), "h", "alice"))
    assert isinstance(refused, Reply) and not refused.ok and refused.reason == "held by 'r1'"
    assert "removes" not in coord.core.counters and coord.core.counters["removes_refused"] == 1
    st = coord.core.state("h")
    assert st is not None and st.owner == "r1" and not st.removed


def test_batched_moves_apply_only_from_holders() -> None:
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params())
    states = events(ls, "holograms.state")
    ls.add(Claimer, "r1", {"hologram": "h", "speed": 0.0})
    ls.run_until(0.5)
    assert coord.core.owner("h") == "r1"
    bus = ls.network.endpoint(WS, "sim-driver")
    r1 = [HologramPose("h", "r1", Pose((5.0, 0.0, 0.0))), HologramPose("nope", "r1", Pose())]
    bus.publish(keys.key(WS, "holograms.move", agent_id="r1"), HologramMoves(Header(), r1))
    bus.publish(
        keys.key(WS, "holograms.move", agent_id="r2"),
        HologramMoves(Header(), [HologramPose("h", "r2", Pose((7.0, 0.0, 0.0)))]),
    )
    # a batch on r2's key with one of r1's moves in it is refused whole at the door
    mixed = [HologramPose("h", "r2", Pose((8.0, 0.0, 0.0))), HologramPose("h", "r1", Pose((6.0, 0.0, 0.0)))]
    bus.publish(keys.key(WS, "holograms.move", agent_id="r2"), HologramMoves(Header(), mixed))
    ls.settle()
    ls.run_until(0.6)
    drain(ls)
    seen = [
        s.pose.position[0] for _, f in states if isinstance(f, HologramStates) for s in f.states if s.hologram_id == "h"
    ]
    assert 5.0 in seen and 7.0 not in seen and 6.0 not in seen
    assert coord.core.counters["moves_refused"] == 1 and coord.core.counters["moves_unknown"] == 1
    assert coord.rejections.counts.get("key_agent") == 1


def test_bad_params_name_the_field() -> None:
    import pytest

    from sarw_edge.errors import ConfigError

    for params, field in [
        ({"flush_interval_ms": 500.0}, "flush_interval_ms"),
        ({"claim_window_ms": -1.0}, "claim_window_s"),
        ({"models": ["no-such-model"]}, "models"),
        ({"keepalive_hz": 0.0}, "keepalive_hz"),
    ]:
        with pytest.raises(ConfigError) as info:
            Lockstep(WS).add(CoordinatorNode, "coord", params)
        assert field in str(info.value)


def test_a_journal_that_cannot_be_written_stops_the_node_before_any_ack() -> None:
    import pytest

    from sarw_edge.errors import CoordinatorError
    from sarw_edge.kinds.coordinator import JournalFailed
    from sarw_edge.protocol.frames import AgentKind, OwnershipClaim

    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params(claim_window_ms=0.0))

    def broken(effects: object) -> int:
        raise CoordinatorError("disk full", field="db", cause="journal")

    coord.store.write = broken  # type: ignore[method-assign]
    late = ls.network.endpoint(WS, "late")
    token = keys.key(WS, "live", device_id="d", node_id="late", incarnation="i1")
    late.declare_token(token)
    ls.settle()
    claim = OwnershipClaim(Header(), "h", "late", AgentKind.ROBOT, token)
    with pytest.raises(JournalFailed):
        late.query(keys.key(WS, "coord.claim", hologram_id="h", agent_id="late"), claim)
    assert coord.failed


def test_a_claim_in_the_window_is_answered_with_the_decision() -> None:
    """A claim for a free hologram is held until its window settles, then
    answered with the grant (the winner) or a refusal naming the winner."""
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params(claim_window_ms=50.0, tick_hz=100.0))
    asker = ls.network.endpoint(WS, "asker")
    asker.declare_token(keys.key(WS, "live", device_id="d", node_id="a", incarnation="i1"))
    asker.declare_token(keys.key(WS, "live", device_id="d", node_id="b", incarnation="i2"))
    ls.run_until(0.1)
    answers: dict[str, list[tuple[float, Frame]]] = {"robot": [], "human": []}
    for agent, kind, token in (("robot", AgentKind.ROBOT, "i1"), ("human", AgentKind.HUMAN, "i2")):
        node_id = "a" if token == "i1" else "b"
        claim = OwnershipClaim(
            Header(ls.clock.now(), "map", "d/x"),
            "h",
            agent,
            kind,
            keys.key(WS, "live", device_id="d", node_id=node_id, incarnation=token),
        )
        asker.request(
            keys.key(WS, "coord.claim", hologram_id="h", agent_id=agent),
            claim,
            lambda rs, agent=agent: answers[agent].extend((ls.clock.now(), f) for _, f in rs),
        )
    ls.settle()
    assert answers == {"robot": [], "human": []}  # held while the window is open
    ls.run_until(0.3)
    (t_h, grant), (t_r, refusal) = answers["human"][0], answers["robot"][0]
    assert isinstance(grant, OwnershipGrant) and grant.agent_id == "human"
    assert isinstance(refusal, OwnershipRefusal) and refusal.owner == "human" and refusal.reason == "held"
    assert 0.15 <= t_h == t_r <= 0.17  # the window closes 50 ms after the first claim, at a tick
    assert coord.core.owner("h") == "human" and coord.counters["claims_held"] == 2
