"""The coordinator core: rules by example, invariants by property tests."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarw_edge.coordinator import (
    Ack,
    Answer,
    Claim,
    ClaimAnswer,
    ClaimResult,
    Coordinator,
    CoordinatorConfig,
    Effect,
    Event,
    FlushPoses,
    JournalRow,
    JournalVersions,
    KeepAlive,
    ModelAdded,
    Move,
    OwnershipChanged,
    Release,
    Remove,
    Spawn,
    StatesChanged,
    Tick,
    TokenGone,
    TokenSeen,
)
from sarw_edge.errors import CoordinatorError
from sarw_edge.protocol.frames import AgentKind, Pose

WS = "t"
MODEL = "ab" * 32


def tok(agent: str, inc: str = "i1") -> str:
    return f"sarw/{WS}/live/dev/{agent}/{inc}"


def pose(x: float) -> Pose:
    return Pose((x, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def answer(effects: list[Effect]) -> ClaimAnswer | Ack:
    found = [e.reply for e in effects if isinstance(e, Answer)]
    assert len(found) == 1, effects
    return found[0]


def fresh(window: float = 0.0, **kw: object) -> Coordinator:
    c = Coordinator(CoordinatorConfig(claim_window_s=window, **kw))  # type: ignore[arg-type]
    c.handle(ModelAdded(MODEL), 0.0)
    for a in ("r1", "r2", "h1"):
        c.handle(TokenSeen(tok(a)), 0.0)
    assert answer(c.handle(Spawn("h", "sys", MODEL, pose(0.0)), 0.0)) == Ack(True, "", 1)
    return c


def claim(agent: str, kind: AgentKind = AgentKind.ROBOT, stamp: float = 0.0, hid: str = "h") -> Claim:
    return Claim(hid, agent, kind, tok(agent), stamp)


def test_spawn_journals_before_ack_and_needs_a_known_model() -> None:
    c = Coordinator(CoordinatorConfig())
    r = answer(c.handle(Spawn("h", "a", MODEL, pose(0)), 0.0))
    assert isinstance(r, Ack) and not r.ok and "unknown_model" in r.reason
    c.handle(ModelAdded(MODEL), 0.0)
    eff = c.handle(Spawn("h", "a", MODEL, pose(0)), 0.0)
    kinds = [type(e) for e in eff]
    assert kinds.index(JournalVersions) < kinds.index(JournalRow) < kinds.index(Answer)
    assert answer(c.handle(Spawn("h", "a", MODEL, pose(0)), 0.0)) == Ack(False, "exists", 1)


def test_immediate_claim_is_exclusive_and_refusal_names_owner() -> None:
    c = fresh()
    eff = c.handle(claim("r1"), 0.1)
    g = answer(eff)
    assert isinstance(g, ClaimAnswer) and g.result is ClaimResult.GRANTED and g.version == 2
    kinds = [type(e) for e in eff]
    assert kinds.index(JournalRow) < kinds.index(Answer)
    r = answer(c.handle(claim("h1", AgentKind.HUMAN), 0.2))
    assert isinstance(r, ClaimAnswer) and r.result is ClaimResult.REFUSED and r.owner == "r1"
    again = answer(c.handle(claim("r1"), 0.3))
    assert isinstance(again, ClaimAnswer) and again.result is ClaimResult.GRANTED and again.version == 2
    assert c.owner("h") == "r1"


def test_window_human_first_then_stamp_then_id() -> None:
    c = fresh(window=0.02)
    for agent, kind, stamp in [
        ("r2", AgentKind.ROBOT, 0.0),
        ("r1", AgentKind.ROBOT, 0.0),
        ("h1", AgentKind.HUMAN, 9.0),
    ]:
        r = answer(c.handle(claim(agent, kind, stamp), 0.100))
        assert isinstance(r, ClaimAnswer) and r.result is ClaimResult.PENDING
        assert r.settle_at == pytest.approx(0.12)
    assert c.owner("h") == ""
    eff = c.handle(Tick(), 0.121)
    grants = [e for e in eff if isinstance(e, OwnershipChanged)]
    assert [(g.agent_id, g.granted) for g in grants] == [("h1", True)]
    r = answer(c.handle(claim("r1"), 0.13))
    assert isinstance(r, ClaimAnswer) and r.result is ClaimResult.REFUSED and r.owner == "h1"

    c2 = fresh(window=0.02)
    c2.handle(claim("r2", stamp=1.0), 0.0)
    c2.handle(claim("r1", stamp=2.0), 0.0)
    c2.handle(Tick(), 0.05)
    assert c2.owner("h") == "r2"  # the earlier stamp
    c3 = fresh(window=0.02)
    c3.handle(claim("r2", stamp=1.0), 0.0)
    c3.handle(claim("r1", stamp=1.0), 0.0)
    c3.handle(Tick(), 0.05)
    assert c3.owner("h") == "r1"  # same stamp: the smaller id


def test_priority_breaks_ties_within_a_kind() -> None:
    c = fresh(window=0.02)
    c.handle(Claim("h", "r1", AgentKind.ROBOT, tok("r1"), 0.0, priority=0), 0.0)
    c.handle(Claim("h", "r2", AgentKind.ROBOT, tok("r2"), 5.0, priority=3), 0.0)
    c.handle(Tick(), 1.0)
    assert c.owner("h") == "r2"


def test_only_the_holder_moves_and_refused_moves_are_counted() -> None:
    c = fresh()
    c.handle(claim("r1"), 0.0)
    before = c.states()
    assert c.handle(Move("h", "r2", pose(5)), 0.1) == []
    assert c.handle(Move("nope", "r1", pose(5)), 0.1) == []
    assert c.states() == before
    assert c.counters["moves_refused"] == 1 and c.counters["moves_unknown"] == 1
    eff = c.handle(Move("h", "r1", pose(2)), 0.1)
    (changed,) = [e for e in eff if isinstance(e, StatesChanged)]
    assert changed.states[0].pose == pose(2) and changed.states[0].owner == "r1"


def test_release_puts_down_at_pose_or_in_place() -> None:
    c = fresh()
    c.handle(claim("r1"), 0.0)
    c.handle(Move("h", "r1", pose(3)), 0.0)
    assert isinstance(answer(c.handle(Release("h", "r2"), 0.0)), Ack)
    assert c.owner("h") == "r1"
    r = answer(c.handle(Release("h", "r1"), 0.0))
    assert r == Ack(True, "", c.version)
    st0 = c.state("h")
    assert st0 is not None and st0.owner == "" and st0.pose == pose(3)
    c.handle(claim("r2"), 0.0)
    c.handle(Release("h", "r2", pose(7)), 0.0)
    st1 = c.state("h")
    assert st1 is not None and st1.pose == pose(7) and st1.owner == ""


def test_token_gone_releases_where_it_last_was_and_blocks_that_token() -> None:
    c = fresh()
    c.handle(claim("r1"), 0.0)
    c.handle(Move("h", "r1", pose(4)), 0.0)
    eff = c.handle(TokenGone(tok("r1")), 0.5)
    (rel,) = [e for e in eff if isinstance(e, OwnershipChanged)]
    assert not rel.granted and rel.reason == "lease_ended" and rel.agent_id == "r1" and rel.pose == pose(4)
    assert c.owner("h") == ""
    r = answer(c.handle(claim("r1"), 0.6))
    assert isinstance(r, ClaimAnswer) and r.result is ClaimResult.REFUSED and r.reason == "token_gone"
    r2 = answer(c.handle(Claim("h", "r1", AgentKind.ROBOT, tok("r1", "i2")), 0.6))
    assert isinstance(r2, ClaimAnswer) and r2.result is ClaimResult.GRANTED


def test_unseen_token_lease_must_be_confirmed() -> None:
    c = fresh(token_grace_s=1.0)
    c.handle(Claim("h", "x", AgentKind.ROBOT, tok("x")), 0.0)
    assert c.owner("h") == "x"
    c.handle(Tick(), 0.9)
    assert c.owner("h") == "x"
    eff = c.handle(Tick(), 1.01)
    assert [e.reason for e in eff if isinstance(e, OwnershipChanged)] == ["lease_unconfirmed"]
    c.handle(Claim("h", "y", AgentKind.ROBOT, tok("y")), 2.0)
    c.handle(TokenSeen(tok("y")), 2.1)
    c.handle(Tick(), 10.0)
    assert c.owner("h") == "y"


def test_bad_token_is_refused_with_a_reason() -> None:
    c = fresh()
    r = answer(c.handle(Claim("h", "x", AgentKind.ROBOT, "not/a/token"), 0.0))
    assert isinstance(r, ClaimAnswer) and r.result is ClaimResult.REFUSED and r.reason == "bad_token"
    r2 = answer(c.handle(claim("r1", hid="missing"), 0.0))
    assert isinstance(r2, ClaimAnswer) and r2.reason == "unknown_hologram"


def test_restore_keeps_confirmed_owners_and_releases_the_rest() -> None:
    c = fresh()
    c.handle(Spawn("g", "sys", MODEL, pose(1)), 0.0)
    c.handle(claim("r1"), 0.0)
    c.handle(claim("r2", hid="g"), 0.0)
    rows = c.rows()
    r = Coordinator.restore(rows, c.version, [MODEL], now=100.0, config=CoordinatorConfig(restart_grace_s=2.0))
    assert r.owner("h") == "r1" and r.owner("g") == "r2"
    r.handle(TokenSeen(tok("r1")), 100.5)
    eff = r.handle(Tick(), 102.5)
    assert [(e.hologram_id, e.reason) for e in eff if isinstance(e, OwnershipChanged)] == [("g", "lease_unconfirmed")]
    assert r.owner("h") == "r1" and r.owner("g") == ""
    assert min(s.version for s in r.states()) > 0
    assert all(s.version > c.version for s in r.states() if s.hologram_id == "g")


def test_remove_rules_and_spawner_restriction() -> None:
    c = fresh(spawners=frozenset({"sys", "r1"}))
    c.handle(claim("r1"), 0.0)
    assert answer(c.handle(Remove("h", "r2"), 0.0)).ok is False  # type: ignore[union-attr]
    assert answer(c.handle(Remove("h", "sys"), 0.0)).ok is False  # type: ignore[union-attr]
    eff = c.handle(Remove("h", "r1"), 0.0)
    assert answer(eff).ok is True  # type: ignore[union-attr]
    assert [s.removed for e in eff if isinstance(e, StatesChanged) for s in e.states][-1] is True
    assert c.state("h") is None and len(c) == 0
    assert answer(c.handle(Spawn("z", "r2", MODEL, pose(0)), 0.0)).ok is False  # type: ignore[union-attr]


def test_flush_coalesces_poses_and_keepalive_sends_the_table() -> None:
    c = fresh(flush_interval_s=0.05, keepalive_s=1.0)
    c.handle(claim("r1"), 0.0)
    for i in range(10):
        c.handle(Move("h", "r1", pose(i)), 0.001 * i)
    eff = c.handle(Tick(), 0.06)
    (flush,) = [e for e in eff if isinstance(e, FlushPoses)]
    assert flush.poses == (("h", pose(9), c.version),)
    assert not [e for e in c.handle(Tick(), 0.2) if isinstance(e, FlushPoses)]
    ka = [e for e in c.handle(Tick(), 1.1) if isinstance(e, KeepAlive)]
    assert len(ka) == 1 and ka[0].states[0].hologram_id == "h"


def test_a_clock_stepped_back_does_not_stop_the_flush() -> None:
    c = fresh(flush_interval_s=0.05)
    c.handle(claim("r1"), 1000.0)
    c.handle(Tick(), 1000.0)
    c.handle(Move("h", "r1", pose(1)), 10.0)  # the wall clock went back
    c.handle(Tick(), 10.0)
    eff = c.handle(Tick(), 10.06)
    assert [type(e) for e in eff if isinstance(e, FlushPoses)] == [FlushPoses]


def test_release_by_a_candidate_withdraws() -> None:
    c = fresh(window=0.02)
    c.handle(claim("r1"), 0.0)
    c.handle(claim("r2"), 0.0)
    assert answer(c.handle(Release("h", "r1"), 0.005)) == Ack(True, "withdrawn", 1)
    c.handle(Tick(), 0.05)
    assert c.owner("h") == "r2"


def test_config_is_checked() -> None:
    with pytest.raises(CoordinatorError, match="flush_interval_s"):
        CoordinatorConfig(flush_interval_s=0.5)


# --------------------------------------------------------------------------- properties

AGENTS = ["r1", "r2", "h1"]
KIND = {"r1": AgentKind.ROBOT, "r2": AgentKind.ROBOT, "h1": AgentKind.HUMAN}
HOLOS = ["a", "b"]

ev_strategy = st.one_of(
    st.builds(
        lambda a, h, s: Claim(h, a, KIND[a], tok(a), s),
        st.sampled_from(AGENTS),
        st.sampled_from(HOLOS),
        st.floats(0, 1),
    ),
    st.builds(
        lambda a, h, x, p: Release(h, a, pose(x) if p else None),
        st.sampled_from(AGENTS),
        st.sampled_from(HOLOS),
        st.floats(-5, 5),
        st.booleans(),
    ),
    st.builds(lambda a, h, x: Move(h, a, pose(x)), st.sampled_from(AGENTS), st.sampled_from(HOLOS), st.floats(-5, 5)),
    st.builds(lambda a: TokenGone(tok(a)), st.sampled_from(AGENTS)),
    st.builds(lambda a: TokenSeen(tok(a)), st.sampled_from(AGENTS)),
    st.builds(lambda h: Spawn(h, "sys", MODEL, pose(0)), st.sampled_from(HOLOS)),
    st.builds(lambda a, h: Remove(h, a), st.sampled_from([*AGENTS, "sys"]), st.sampled_from(HOLOS)),
    st.just(Tick()),
)


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.tuples(ev_strategy, st.floats(0, 0.03)), max_size=60),
    st.sampled_from([0.0, 0.02]),
)
def test_invariants(steps: list[tuple[Event, float]], window: float) -> None:
    c = Coordinator(CoordinatorConfig(claim_window_s=window, token_grace_s=0.05))
    c.handle(ModelAdded(MODEL), 0.0)
    now = 0.0
    holder: dict[str, str] = {}  # what the published ownership events say
    last_version: dict[str, int] = {}
    for ev, dt in steps:
        now += dt
        before = c.states()
        eff = c.handle(ev, now)
        for e in eff:
            if isinstance(e, OwnershipChanged):
                if e.granted:
                    # never two owners: a grant only for a free hologram (or the holder again)
                    assert holder.get(e.hologram_id, "") in ("", e.agent_id)
                    holder[e.hologram_id] = e.agent_id
                else:
                    assert holder.get(e.hologram_id) == e.agent_id
                    holder[e.hologram_id] = ""
            if isinstance(e, StatesChanged):
                for s in e.states:
                    # versions only grow
                    assert s.version > last_version.get(s.hologram_id, 0)
                    last_version[s.hologram_id] = s.version
                    if s.removed:
                        holder.pop(s.hologram_id, None)
            if isinstance(e, Answer) and isinstance(e.reply, Ack) and isinstance(ev, Release) and e.reply.ok:
                st_ = c.state(ev.hologram_id)
                # a released hologram has no owner
                assert st_ is not None and (st_.owner == "" or e.reply.reason == "withdrawn")
        if isinstance(ev, Move) and not eff:
            # a refused move changes nothing
            assert c.states() == before
        for s in c.states():
            assert s.owner == holder.get(s.hologram_id, "")
        if isinstance(ev, (Spawn, Remove, Claim, Release)):
            assert sum(isinstance(e, Answer) for e in eff) == 1
    # what the journal keeps restores the same table (owners as leases to confirm)
    again = Coordinator.restore(c.rows(), c.version, [MODEL], now)
    assert again.states() == c.states()
    if c.states():
        eff = again.handle(Spawn("zz", "sys", MODEL, pose(0)), now)
        assert answer(eff).version > c.version  # type: ignore[union-attr]


def test_a_token_back_after_a_partition_may_claim_again() -> None:
    """Its host was cut off: the lease ended when the token went; once the
    same token is seen again its claims are taken."""
    c = fresh()
    c.handle(claim("r1"), 0.0)
    c.handle(TokenGone(tok("r1")), 1.0)
    assert c.owner("h") == ""
    c.handle(TokenSeen(tok("r1")), 11.0)
    r = answer(c.handle(claim("r1"), 11.5))
    assert isinstance(r, ClaimAnswer) and r.result is ClaimResult.GRANTED
