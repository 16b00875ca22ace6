"""The claimant's protocol helper, driven against the coordinator core."""

from __future__ import annotations

from sarw_edge.coordinator import (
    Answer,
    Claim,
    ClaimAnswer,
    ClaimResult,
    Coordinator,
    CoordinatorConfig,
    ModelAdded,
    OwnershipChanged,
    Release,
    Spawn,
    Tick,
    TokenGone,
    TokenSeen,
)
from sarw_edge.manipulation import ClaimClient, ClaimStatus
from sarw_edge.protocol.frames import (
    AgentKind,
    Frame,
    Header,
    HologramState,
    OwnershipClaim,
    OwnershipGrant,
    OwnershipRefusal,
    OwnershipRelease,
    Pose,
    Reply,
)

WS = "t"
MODEL = "ab" * 32


def tok(a: str) -> str:
    return f"sarw/{WS}/live/dev/{a}/i1"


class Wire:
    """Turns the core's effects into the frames the node would send."""

    def __init__(self, window: float) -> None:
        self.core = Coordinator(CoordinatorConfig(claim_window_s=window))
        self.core.handle(ModelAdded(MODEL), 0.0)
        self.core.handle(Spawn("h", "sys", MODEL, Pose()), 0.0)
        self.events: list[Frame] = []

    def _events(self, eff: list[object]) -> None:
        for e in eff:
            if isinstance(e, OwnershipChanged):
                if e.granted:
                    self.events.append(OwnershipGrant(Header(), e.hologram_id, e.agent_id, e.version, e.token))
                else:
                    self.events.append(OwnershipRelease(Header(), e.hologram_id, e.agent_id, e.pose, e.reason))

    def claim(self, f: Frame, now: float) -> list[tuple[str, Frame]]:
        assert isinstance(f, OwnershipClaim)
        eff = self.core.handle(Claim(f.hologram_id, f.agent_id, f.agent_kind, f.token, f.header.stamp), now)
        self._events(list(eff))
        (ans,) = [e.reply for e in eff if isinstance(e, Answer)]
        assert isinstance(ans, ClaimAnswer)
        if ans.result is ClaimResult.GRANTED:
            return [("k", OwnershipGrant(Header(), ans.hologram_id, ans.agent_id, ans.version, ans.token))]
        owner, reason = (ans.owner, ans.reason) if ans.result is ClaimResult.REFUSED else ("", "pending")
        return [("k", OwnershipRefusal(Header(), ans.hologram_id, ans.agent_id, owner, reason))]

    def tick(self, now: float) -> None:
        self._events(list(self.core.handle(Tick(), now)))


def test_pending_then_decided_by_event_or_by_retry() -> None:
    w = Wire(window=0.02)
    for a in ("r1", "hum"):
        w.core.handle(TokenSeen(tok(a)), 0.0)
    robot = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"), retry_s=0.03)
    human = ClaimClient(WS, "hum", AgentKind.HUMAN, tok("hum"), retry_s=0.03)
    out_r = robot.claim("h", 0.0)
    assert out_r.key == f"sarw/{WS}/coord/claim/h/r1"
    assert robot.on_claim_reply("h", w.claim(out_r.frame, 0.0), 0.0).status is ClaimStatus.PENDING
    out_h = human.claim("h", 0.005)
    assert human.on_claim_reply("h", w.claim(out_h.frame, 0.005), 0.005).status is ClaimStatus.PENDING
    w.tick(0.021)
    (grant,) = w.events
    # the human hears the event; the robot missed it and learns by its retry
    assert human.on_ownership("k", grant, 0.022) is not None
    assert human.status("h") is ClaimStatus.GRANTED and human.holding() == ["h"]
    assert robot.due(0.01) == []
    (again,) = robot.due(0.031)
    v = robot.on_claim_reply("h", w.claim(again.frame, 0.031), 0.031)
    assert v.status is ClaimStatus.REFUSED and v.owner == "hum"
    assert robot.due(1.0) == []


def test_no_answer_times_out_and_lease_end_is_lost() -> None:
    c = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"), retry_s=0.1, timeout_s=0.5)
    c.claim("h", 0.0)
    assert c.on_claim_reply("h", [], 0.01).status is ClaimStatus.PENDING
    assert len(c.due(0.2)) == 1
    c.due(0.6)
    assert c.view("h").status is ClaimStatus.REFUSED and c.view("h").reason == "timeout"

    w = Wire(window=0.0)
    w.core.handle(TokenSeen(tok("r1")), 0.0)
    out = c.claim("h", 1.0)
    assert c.on_claim_reply("h", w.claim(out.frame, 1.0), 1.0).status is ClaimStatus.GRANTED
    eff = w.core.handle(TokenGone(tok("r1")), 1.5)
    w._events(list(eff))
    lost = c.on_ownership("k", w.events[-1], 1.5)
    assert lost is not None and lost.status is ClaimStatus.LOST and lost.reason == "lease_ended"


def test_release_round_trip() -> None:
    c = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"))
    c.claim("h", 0.0)
    c.on_claim_reply("h", [("k", OwnershipGrant(Header(), "h", "r1", 3, tok("r1")))], 0.0)
    out = c.release("h", 0.1, Pose((1.0, 2.0, 0.0)))
    assert isinstance(out.frame, OwnershipRelease) and out.frame.pose == Pose((1.0, 2.0, 0.0))
    assert out.key == f"sarw/{WS}/coord/release/h/r1"
    assert c.status("h") is ClaimStatus.RELEASING
    assert c.on_release_reply("h", [("k", Reply(Header(), True, "", 4))], 0.1).status is ClaimStatus.RELEASED


def test_a_lease_that_ended_unseen_shows_in_the_states() -> None:
    """The release event was missed (our host was cut off): a newer state
    naming another owner, or none, makes the hologram LOST; a state showing it
    where we put it down makes a release that got no answer RELEASED."""
    from sarw_edge.protocol.frames import HologramState

    c = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"))
    c.claim("h", 0.0)
    c.on_claim_reply("h", [("k", OwnershipGrant(Header(), "h", "r1", 3, tok("r1")))], 0.0)
    assert c.on_state(HologramState("h", MODEL, Pose(), "r1", version=5), 0, 0.1) is None  # our own moves
    assert c.on_state(HologramState("h", MODEL, Pose(), "", version=2), 0, 0.1) is None  # older than the grant
    lost = c.on_state(HologramState("h", MODEL, Pose(), "", version=6), 0, 0.2)
    assert lost is not None and lost.status is ClaimStatus.LOST and lost.reason == "lease ended"

    put = Pose((1.0, 2.0, 0.0))
    for where, status in ((put, ClaimStatus.RELEASED), (Pose((0.5, 0.0, 0.0)), ClaimStatus.LOST)):
        c = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"))
        c.claim("h", 0.0)
        c.on_claim_reply("h", [("k", OwnershipGrant(Header(), "h", "r1", 3, tok("r1")))], 0.0)
        c.release("h", 0.1, put)
        v = c.on_state(HologramState("h", MODEL, where, "", version=9), 0, 0.3)
        assert v is not None and v.status is status
    # a restarted coordinator (a newer epoch) with lower counters is newer still
    c = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"))
    c.claim("h", 0.0)
    c.on_claim_reply("h", [("k", OwnershipGrant(Header(), "h", "r1", 30, tok("r1"), epoch=1))], 0.0)
    assert c.on_state(HologramState("h", MODEL, Pose(), "", version=2), 1, 0.1) is None
    v = c.on_state(HologramState("h", MODEL, Pose(), "", version=2), 2, 0.1)
    assert v is not None and v.status is ClaimStatus.LOST


def _granted(c: ClaimClient, hid: str = "h") -> None:
    c.claim(hid, 0.0)
    c.on_claim_reply(hid, [("k", OwnershipGrant(Header(), hid, c.agent_id, 3, c.token))], 0.0)


def test_a_release_is_sent_again_until_answered_and_a_repeat_is_harmless() -> None:
    w = Wire(window=0.0)
    w.core.handle(TokenSeen(tok("r1")), 0.0)
    c = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"), release_retry_s=0.25)
    out = c.claim("h", 0.0)
    c.on_claim_reply("h", w.claim(out.frame, 0.0), 0.0)
    first = c.release("h", 1.0, Pose((1.0, 0.0, 0.0)))
    assert c.on_reply(first, [], 1.01).status is ClaimStatus.RELEASING  # nobody answered
    assert c.due(1.1) == []
    (again,) = c.due(1.26)
    assert again.kind == "release" and again.frame.pose == Pose((1.0, 0.0, 0.0))
    # the first one did arrive after all: the coordinator applies it once ...
    acks = [e.reply for e in w.core.handle(Release("h", "r1", first.frame.pose), 1.3) if isinstance(e, Answer)]
    assert acks[0].ok and w.core.owner("h") == ""
    # ... and the repeat changes nothing: "not_holder", which the client reads as released
    (ack,) = [e.reply for e in w.core.handle(Release("h", "r1", None), 1.31) if isinstance(e, Answer)]
    assert not ack.ok and ack.reason.startswith("not_holder")
    v = c.on_reply(again, [("k", Reply(Header(), ack.ok, ack.reason, ack.version))], 1.31)
    assert v.status is ClaimStatus.RELEASED and c.due(5.0) == []


def test_an_outage_holds_retries_and_moves_until_the_coordinator_is_back() -> None:
    c = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"), release_retry_s=0.25, release_timeout_s=30.0)
    _granted(c, "h")
    _granted(c, "g")
    assert c.on_coordinator(False, 1.0) == []
    for x in (1.0, 2.0, 3.0):
        assert c.move("h", Pose((x, 0.0, 0.0)), 1.0 + x).pose.position[0] == x
    c.release("g", 2.0)
    assert c.due(10.0) == []  # nothing is sent while it is away
    back = c.on_coordinator(True, 10.5)
    assert [(o.kind, o.hologram_id) for o in back] == [("release", "g")]
    moves = c.held_moves()
    assert [(k, m.pose.position[0]) for k, m in moves] == [(f"sarw/{WS}/hologram/h/move/r1", 3.0)]  # the newest only
    assert c.held_moves() == []
    assert c.counters["moves_held"] == 3


def test_a_release_is_given_up_at_its_deadline_and_the_hold_is_an_orphan() -> None:
    c = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"), release_timeout_s=30.0)
    _granted(c, "h")
    c.release("h", 1.0)
    c.on_coordinator(False, 1.0)
    c.due(31.5)
    v = c.view("h")
    assert v.status is ClaimStatus.RELEASED and v.reason == "undelivered"
    assert c.counters["releases_undelivered"] == 1
    table = [HologramState("h", MODEL, Pose(), "r1", "r1", 9), HologramState("x", MODEL, Pose(), "r1", "r1", 9)]
    assert c.orphans(table) == ["h", "x"]  # the coordinator still says r1 holds them
    c.claim("x", 32.0)
    assert c.orphans(table) == ["h"]


def test_an_offer_and_a_withdrawal_sent_during_an_outage_are_sent_when_it_is_back() -> None:
    c = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"), release_retry_s=0.25, release_timeout_s=30.0)
    _granted(c, "h")
    _granted(c, "g")
    c.on_coordinator(False, 1.0)
    offer = c.offer("h", "alice", 1.0)
    assert c.on_reply(offer, [], 1.5).status is ClaimStatus.OFFERED  # nobody answered
    c.offer("g", "alice", 1.0)
    c.withdraw("g", 2.0)
    assert c.due(10.0) == []  # nothing is sent while it is away
    back = c.on_coordinator(True, 10.5)
    assert sorted((o.kind, o.hologram_id, o.frame.to_agent) for o in back) == [  # type: ignore[union-attr]
        ("offer", "g", ""),
        ("offer", "h", "alice"),
    ]
    # still unanswered: sent again every release_retry_s, until an answer comes
    assert c.due(10.6) == []
    again = [o for o in c.due(10.76) if o.hologram_id == "h"]
    assert len(again) == 1 and c.counters["offers_resent"] >= 3
    v = c.on_reply(again[0], [("k", Reply(Header(), True, "", 4))], 10.8)
    assert v.status is ClaimStatus.OFFERED and v.offered_to == "alice"
    assert [o.hologram_id for o in c.due(20.0)] == ["g"]
    (withdrawal,) = [o for o in back if o.hologram_id == "g"]
    c.on_reply(withdrawal, [("k", Reply(Header(), True, "no_offer", 4))], 20.1)
    assert c.due(30.0) == [] and c.status("g") is ClaimStatus.GRANTED


def test_an_offer_never_answered_is_given_up_and_the_hologram_stays_ours() -> None:
    c = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"), release_retry_s=0.25, release_timeout_s=30.0)
    _granted(c, "h")
    c.offer("h", "alice", 1.0)
    c.on_coordinator(False, 1.5)
    c.due(31.5)
    v = c.view("h")
    assert v.status is ClaimStatus.GRANTED and v.reason == "undelivered" and v.offered_to == ""
    assert c.counters["offers_undelivered"] == 1 and c.due(40.0) == []


def test_a_hand_over_during_the_wait_ends_the_resending() -> None:
    c = ClaimClient(WS, "r1", AgentKind.ROBOT, tok("r1"), release_retry_s=0.25)
    _granted(c, "h")
    c.offer("h", "alice", 1.0)
    c.on_ownership("k", OwnershipGrant(Header(), "h", "alice", 5, tok("alice")), 1.1)
    assert c.status("h") is ClaimStatus.TRANSFERRED and c.due(2.0) == []
