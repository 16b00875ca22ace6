"""Open offers are journaled: a coordinator restarted on the same journal (a
SIGKILL: no clean stop) still has them, so the named agent's accept works;
an offer whose holder is not back within the restart grace ends with its
lease. Core and journal, the node under the lockstep driver, and real
processes."""

from __future__ import annotations

import signal
import sqlite3
import time
from pathlib import Path

from sarw_edge.coordinator import (
    Accept,
    Claim,
    ClaimAnswer,
    ClaimResult,
    Coordinator,
    CoordinatorConfig,
    Event,
    ModelAdded,
    Offer,
    OwnershipChanged,
    Spawn,
    Tick,
    TokenSeen,
)
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.node import Lockstep
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    AgentKind,
    Frame,
    Header,
    OwnershipAccept,
    OwnershipClaim,
    OwnershipGrant,
    OwnershipOffer,
    OwnershipRefusal,
    Pose,
    Reply,
)
from sarw_edge.store import Store
from sarw_testkit.procs import (
    free_port,
    kill_all,
    open_test_bus,
    process_log,
    spawn_node,
    stop_process,
    wait_for,
    zenoh_router,
)
from tests.coordinator.test_coordinator_core import MODEL, answer, pose, tok
from tests.coordinator.test_coordinator_node import WS, coordinator_params

GRACE = 1.0


def journaled(db: Path) -> tuple[Coordinator, Store]:
    """r1 holds ``h`` and offers it to h1; every effect journaled as the node does."""
    store = Store(db)
    c = Coordinator(CoordinatorConfig(claim_window_s=0.0, restart_grace_s=GRACE))
    events: list[Event] = [
        ModelAdded(MODEL),
        TokenSeen(tok("r1")),
        Spawn("h", "sys", MODEL, pose(0.0)),
        Spawn("g", "sys", MODEL, pose(5.0)),
        Claim("h", "r1", AgentKind.ROBOT, tok("r1")),
        Claim("g", "r1", AgentKind.ROBOT, tok("r1")),
        Offer("h", "r1", "h1"),
        Offer("g", "r1", "h1"),
        Offer("g", "r1", ""),  # withdrawn: not restored
    ]
    for ev in events:
        store.write(c.handle(ev, 0.0))
    return c, store


def restored(db: Path, now: float) -> Coordinator:
    store = Store(db)
    j = store.load()
    store.close()
    return Coordinator.restore(j.rows, j.reserved, j.models, now, CoordinatorConfig(restart_grace_s=GRACE))


def test_a_restored_offer_is_accepted_by_the_named_agent(tmp_path: Path) -> None:
    db = tmp_path / "c.db"
    before, store = journaled(db)
    assert before.offers() == [("h", "r1", "h1", before.state("h").version)]  # type: ignore[union-attr]
    store.close()  # no flush, no clean stop: what the journal has
    c = restored(db, 10.0)
    assert [(h, holder, to) for h, holder, to, _ in c.offers()] == [("h", "r1", "h1")]
    c.handle(TokenSeen(tok("r1")), 10.1)  # the holder is back: its lease (and its offer) stand
    c.handle(TokenSeen(tok("h1")), 10.1)
    r = answer(c.handle(Tick(), 10.0 + GRACE + 0.5) + c.handle(Accept("h", "h1", AgentKind.HUMAN, tok("h1")), 12.0))
    assert isinstance(r, ClaimAnswer) and r.result is ClaimResult.GRANTED and r.owner == "h1"
    assert c.owner("h") == "h1" and c.offers() == []
    # the withdrawn offer stayed withdrawn
    g = answer(c.handle(Accept("g", "h1", AgentKind.HUMAN, tok("h1")), 12.1))
    assert isinstance(g, ClaimAnswer) and g.result is ClaimResult.REFUSED and g.reason == "not_offered"


def test_an_offer_whose_holder_is_not_back_ends_with_its_lease(tmp_path: Path) -> None:
    db = tmp_path / "c.db"
    _, store = journaled(db)
    store.close()
    c = restored(db, 10.0)
    c.handle(TokenSeen(tok("h1")), 10.1)
    eff = c.handle(Tick(), 10.0 + GRACE + 0.1)  # r1 never seen again: its restored lease ends
    ends = [e for e in eff if isinstance(e, OwnershipChanged) and not e.granted]
    assert {(e.hologram_id, e.reason) for e in ends} == {("h", "lease_unconfirmed"), ("g", "lease_unconfirmed")}
    assert c.offers() == []
    r = answer(c.handle(Accept("h", "h1", AgentKind.HUMAN, tok("h1")), 11.5))
    assert isinstance(r, ClaimAnswer) and r.result is ClaimResult.REFUSED and r.reason == "not_offered"


def test_a_journal_without_the_offer_column_opens_and_gains_it(tmp_path: Path) -> None:
    db = tmp_path / "c.db"
    con = sqlite3.connect(db)
    con.executescript(
        "CREATE TABLE holograms (hologram_id TEXT PRIMARY KEY, model_hash TEXT NOT NULL,"
        " px REAL NOT NULL, py REAL NOT NULL, pz REAL NOT NULL, qx REAL NOT NULL, qy REAL NOT NULL,"
        " qz REAL NOT NULL, qw REAL NOT NULL, version INTEGER NOT NULL, owner TEXT NOT NULL DEFAULT '',"
        " owner_kind TEXT NOT NULL DEFAULT '', token TEXT NOT NULL DEFAULT '');"
        f"INSERT INTO holograms VALUES ('h', '{MODEL}', 1, 2, 3, 0, 0, 0, 1, 7, 'r1', 'robot', '{tok('r1')}');"
    )
    con.close()
    store = Store(db)
    (row,) = store.load().rows
    assert (row.owner, row.offer_to, row.version) == ("r1", "", 7)
    store.close()


def _accept(ls: Lockstep, agent: str, token: str) -> list[Frame]:
    got: list[Frame] = []
    probe = ls.network.endpoint(WS, f"probe-{agent}")
    frame = OwnershipAccept(Header(), "h", agent, AgentKind.HUMAN, token)
    probe.request(
        keys.key(WS, "coord.accept", hologram_id="h", agent_id=agent),
        frame,
        lambda rs: got.extend(f for _, f in rs),
    )
    ls.settle()
    return got


def test_the_restarted_node_has_the_offer_republishes_it_and_grants_the_accept(tmp_path: Path) -> None:
    db = str(tmp_path / "coord.db")
    ls = Lockstep(WS)
    try:
        ls.add(CoordinatorNode, "coord", coordinator_params(db, claim_window_ms=0.0))
        agents = ls.network.endpoint(WS, "agents")
        r1, h1 = (keys.key(WS, "live", device_id="dev", node_id=a, incarnation="i1") for a in ("r1", "h1"))
        agents.declare_token(r1)
        agents.declare_token(h1)
        seen: list[Frame] = []
        agents.subscribe(keys.pattern(WS, "coord.ownership"), lambda k, f: seen.append(f))
        replies: list[Frame] = []

        def ask(stream: str, frame: Frame) -> None:
            agent = getattr(frame, "agent_id", "")
            agents.request(
                keys.key(WS, stream, hologram_id="h", agent_id=agent),
                frame,
                lambda rs: replies.extend(f for _, f in rs),
            )
            ls.settle()

        ask("coord.claim", OwnershipClaim(Header(), "h", "r1", AgentKind.ROBOT, r1))
        ask("coord.offer", OwnershipOffer(Header(), "h", "r1", "h1"))
        assert isinstance(replies[0], OwnershipGrant) and isinstance(replies[1], Reply) and replies[1].ok
        ls.kill("coord")  # as SIGKILL
        seen.clear()
        coord2 = ls.add(CoordinatorNode, "coord", coordinator_params(db, claim_window_ms=0.0))
        ls.settle()
        assert coord2.epoch == 2
        # late joiners learn of the open offer from the new incarnation
        assert [(f.hologram_id, f.agent_id, f.to_agent) for f in seen if isinstance(f, OwnershipOffer)] == [
            ("h", "r1", "h1")
        ]
        ls.run_until(ls.clock.now() + 0.5)
        (grant,) = _accept(ls, "h1", h1)
        assert isinstance(grant, OwnershipGrant) and grant.agent_id == "h1" and grant.epoch == 2
        assert coord2.core.owner("h") == "h1"
    finally:
        ls.close()


def test_an_offer_survives_a_sigkill_of_the_coordinator_process(tmp_path: Path) -> None:
    """Real processes: r1 (a live token on the test's session) holds and
    offers; the coordinator is killed (-9) and started again on its journal;
    h1's accept is granted by the new incarnation."""
    ws = "offj"
    port = free_port()
    params = {
        "db": str(tmp_path / "c.db"),
        "holograms": [{"id": "h", "model": "tomato", "position": [1.0, 0.0, 0.0]}],
        "restart_grace_s": 3.0,
        "claim_window_ms": 0.0,
    }
    with zenoh_router(port, ws), open_test_bus(port, ws) as bus:
        coord = spawn_node("coordinator", "coord", port, params, workspace=ws)
        try:
            r1, h1 = (keys.key(ws, "live", device_id="dev", node_id=a, incarnation="i1") for a in ("r1", "h1"))
            bus.declare_token(r1)
            bus.declare_token(h1)

            def ask(stream: str, frame: Frame, agent: str) -> list[Frame]:
                key = keys.key(ws, stream, hologram_id="h", agent_id=agent)
                return [f for _, f in bus.query(key, frame, timeout=3.0)]

            claim = OwnershipClaim(Header(), "h", "r1", AgentKind.ROBOT, r1)
            assert wait_for(
                lambda: any(isinstance(f, OwnershipGrant) for f in ask("coord.claim", claim, "r1")), 40.0
            ), process_log(coord)
            (ok,) = ask("coord.offer", OwnershipOffer(Header(), "h", "r1", "h1"), "r1")
            assert isinstance(ok, Reply) and ok.ok
            coord.send_signal(signal.SIGKILL)
            coord.wait(10)
            t0 = time.monotonic()
            coord = spawn_node("coordinator", "coord", port, params, workspace=ws)
            accept = OwnershipAccept(Header(), "h", "h1", AgentKind.HUMAN, h1)
            got: list[Frame] = []

            def accepted() -> bool:
                got[:] = ask("coord.accept", accept, "h1")
                return bool(got)

            assert wait_for(accepted, 40.0), process_log(coord)
            (grant,) = got
            assert isinstance(grant, OwnershipGrant), (grant, process_log(coord))
            assert not isinstance(grant, OwnershipRefusal)
            assert grant.agent_id == "h1" and grant.epoch == 2, time.monotonic() - t0
            snap = bus.query(keys.key(ws, "coord.snapshot"), None, timeout=3.0)
            states = {s.hologram_id: s for _, f in snap for s in getattr(f, "states", [])}
            assert states["h"].owner == "h1" and states["h"].pose == Pose((1.0, 0.0, 0.0))
        finally:
            stop_process(coord)
            kill_all()
