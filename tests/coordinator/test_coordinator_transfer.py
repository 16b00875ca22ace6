"""The hand-over: an offer to a named agent, an atomic transfer on its accept."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from sarw_edge.coordinator import (
    Accept,
    Ack,
    Claim,
    ClaimAnswer,
    ClaimResult,
    Coordinator,
    CoordinatorConfig,
    Event,
    JournalRow,
    ModelAdded,
    Move,
    Offer,
    Offered,
    OwnershipChanged,
    Release,
    Tick,
    TokenGone,
    TokenSeen,
)
from sarw_edge.protocol.frames import AgentKind
from tests.coordinator.test_coordinator_core import AGENTS, KIND, MODEL, answer, claim, ev_strategy, fresh, pose, tok


def accept(agent: str, kind: AgentKind = AgentKind.HUMAN) -> Accept:
    return Accept("h", agent, kind, tok(agent))


def held_and_offered() -> Coordinator:
    c = fresh()
    assert answer(c.handle(claim("r1"), 0.0)).result is ClaimResult.GRANTED  # type: ignore[union-attr]
    eff = c.handle(Offer("h", "r1", "h1"), 0.1)
    assert answer(eff) == Ack(True, "", c.state("h").version)  # type: ignore[union-attr]
    assert [e for e in eff if isinstance(e, Offered)] == [Offered("h", "r1", "h1", c.state("h").version)]  # type: ignore[union-attr]
    return c


def test_an_offer_keeps_the_hologram_the_holders_and_no_third_agent_can_claim_it() -> None:
    c = held_and_offered()
    assert c.owner("h") == "r1"
    r = answer(c.handle(claim("r2"), 0.2))
    assert isinstance(r, ClaimAnswer) and r.result is ClaimResult.REFUSED and r.owner == "r1"
    # the holder still moves it while it waits
    c.handle(Move("h", "r1", pose(1.0)), 0.3)
    assert c.state("h").pose == pose(1.0)  # type: ignore[union-attr]


def test_the_hand_over_completes_only_when_the_named_agent_accepts() -> None:
    c = held_and_offered()
    wrong = answer(c.handle(accept("r2", AgentKind.ROBOT), 0.2))
    assert isinstance(wrong, ClaimAnswer) and wrong.result is ClaimResult.REFUSED and wrong.reason == "not_offered"
    assert c.owner("h") == "r1"
    eff = c.handle(accept("h1"), 0.3)
    r = answer(eff)
    assert isinstance(r, ClaimAnswer) and r.result is ClaimResult.GRANTED and r.owner == "h1"
    # one journaled row, one grant naming the old holder: never a moment in which it is free
    assert next(e for e in eff if isinstance(e, JournalRow)).row.owner == "h1"
    changes = [e for e in eff if isinstance(e, OwnershipChanged)]
    assert len(changes) == 1 and changes[0].granted and changes[0].reason == "transferred"
    assert changes[0].from_agent == "r1"
    assert c.owner("h") == "h1" and c.state("h").attached_to == "h1"  # type: ignore[union-attr]
    # the old holder has nothing left to do with it
    assert answer(c.handle(Release("h", "r1"), 0.4)).ok is False  # type: ignore[union-attr]
    assert answer(c.handle(accept("h1"), 0.5)).result is ClaimResult.GRANTED  # type: ignore[union-attr]


def test_an_offer_ends_with_a_withdrawal_a_release_or_the_lease() -> None:
    c = held_and_offered()
    eff = c.handle(Offer("h", "r1", ""), 0.2)
    assert [e.reason for e in eff if isinstance(e, Offered)] == ["withdrawn"]
    assert answer(c.handle(accept("h1"), 0.3)).result is ClaimResult.REFUSED  # type: ignore[union-attr]
    c = held_and_offered()
    c.handle(Release("h", "r1"), 0.2)
    assert answer(c.handle(accept("h1"), 0.3)).result is ClaimResult.REFUSED  # type: ignore[union-attr]
    c = held_and_offered()
    c.handle(TokenGone(tok("r1")), 0.2)
    assert answer(c.handle(accept("h1"), 0.3)).result is ClaimResult.REFUSED  # type: ignore[union-attr]
    assert c.owner("h") == ""


def test_only_the_holder_offers_and_not_to_itself() -> None:
    c = fresh()
    assert answer(c.handle(Offer("h", "r1", "h1"), 0.0)).ok is False  # type: ignore[union-attr]
    c.handle(claim("r1"), 0.0)
    assert answer(c.handle(Offer("h", "r2", "h1"), 0.1)).ok is False  # type: ignore[union-attr]
    assert answer(c.handle(Offer("h", "r1", "r1"), 0.1)).ok is False  # type: ignore[union-attr]
    assert c.counters["offers_refused"] == 3


# --------------------------------------------------------------------------- property

transfer_strategy = st.one_of(
    ev_strategy,
    st.builds(
        lambda a, b, h: Offer(h, a, b), st.sampled_from(AGENTS), st.sampled_from([*AGENTS, ""]), st.sampled_from("ab")
    ),
    st.builds(lambda a, h: Accept(h, a, KIND[a], tok(a)), st.sampled_from(AGENTS), st.sampled_from("ab")),
)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(transfer_strategy, st.floats(0, 0.03)), max_size=60), st.sampled_from([0.0, 0.02]))
def test_ownership_passes_only_to_a_free_claimant_or_the_named_acceptor(
    steps: list[tuple[Event, float]], window: float
) -> None:
    c = Coordinator(CoordinatorConfig(claim_window_s=window, token_grace_s=0.05))
    c.handle(ModelAdded(MODEL), 0.0)
    for a in AGENTS:
        c.handle(TokenSeen(tok(a)), 0.0)
    now = 0.0
    offered: dict[str, str] = {}  # what the published offers say
    for ev, dt in steps:
        now += dt
        owners = {s.hologram_id: s.owner for s in c.states()}
        eff = c.handle(ev, now)
        for e in eff:
            if isinstance(e, Offered):
                offered[e.hologram_id] = e.to_agent
            if isinstance(e, OwnershipChanged) and e.granted:
                old = owners.get(e.hologram_id, "")
                if e.reason == "transferred":
                    # a transfer: from the holder, to the agent it named, on that agent's accept
                    assert isinstance(ev, Accept) and ev.agent_id == e.agent_id
                    assert old == e.from_agent and offered.get(e.hologram_id) == e.agent_id
                else:
                    assert old in ("", e.agent_id)
                offered.pop(e.hologram_id, None)
            if isinstance(e, OwnershipChanged) and not e.granted:
                offered.pop(e.hologram_id, None)
        if isinstance(ev, Accept | Claim | Offer):
            assert sum(1 for e in eff if type(e).__name__ == "Answer") == 1
        if isinstance(ev, Claim):
            # an offer never lets a third agent in
            before = owners.get(ev.hologram_id, "")
            if before and before != ev.agent_id:
                assert c.owner(ev.hologram_id) == before
    c.handle(Tick(), now + 1.0)
