"""The referee's journal: a referee killed and started again on the same
journal goes on with the same game (its number, its start, what lies
collected, the earlier games' results) and answers ``game/state`` with it; a
journal that does not read, or one of another game, is set aside; a
database of something else is refused. The journal on its own, the referee
under the lockstep driver, and real processes killed with SIGKILL."""

from __future__ import annotations

import signal
import sqlite3
import time
from pathlib import Path
from typing import Any

import pytest

from sarw_edge.bus.memory import MemoryNetwork
from sarw_edge.errors import ConfigError
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.kinds.game_referee import GameReferee, GameRefereeParams
from sarw_edge.manipulation import ClaimLink, ClaimStatus, ClaimView
from sarw_edge.node import Lockstep, Node, NoParams
from sarw_edge.node.base import NodeContext
from sarw_edge.node.clock import WallClock
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    AgentKind,
    GameEvent,
    GameState,
    Header,
    OwnershipClaim,
    OwnershipGrant,
    OwnershipRelease,
    Pose,
    Reply,
)
from sarw_edge.store import GameRecord, RefereeJournal, Store
from sarw_edge.workspace.files import load_game
from sarw_edge.workspace.referee import Collected, Ended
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

SCENARIO = "compact-1h1r"
GAME = load_game(SCENARIO)
IDS = sorted(GAME.hologram_ids)


def slot(i: int) -> Pose:
    x, y, z = (float(v) for v in GAME.drop_zone.slot(i % 4, 4))
    return Pose((x, y, z))


# --------------------------------------------------------------------------- the journal on its own


def test_the_journal_keeps_each_game_and_writes_only_what_changed(tmp_path: Path) -> None:
    db = tmp_path / "r.sqlite"
    j = RefereeJournal(db, GAME.name, IDS)
    assert j.games == [] and not j.set_aside
    g1 = GameRecord(1, 1000.0, {"apple": Collected("apple", "r1", 3.0)}, {"apple": "r1"}, Ended("complete", 9.5))
    g1.robots.add("r1")
    assert j.save(g1) and not j.save(g1)  # nothing changed: no commit
    g2 = GameRecord(2, 1020.0, {"tomato": Collected("tomato", "p1", 1.0)}, {"tomato": "p1", "apple": "r1"})
    g2.humans.add("p1")
    assert j.save(g2)
    del g2.collected["tomato"]  # taken off the table again
    g2.holders["tomato"] = "r1"
    assert j.save(g2)
    commits = j.commits
    j.close()  # as after a SIGKILL: every save was committed on return

    again = RefereeJournal(db, GAME.name, IDS)
    assert [g.number for g in again.games] == [1, 2] and commits == 3
    one, two = again.games
    assert one.ended == Ended("complete", 9.5) and one.collected == g1.collected and one.robots == {"r1"}
    assert two.started_at == 1020.0 and two.ended is None and two.collected == {}
    assert two.holders == {"tomato": "r1", "apple": "r1"} and two.humans == {"p1"}
    again.close()


def test_a_file_that_does_not_read_is_set_aside_and_a_fresh_journal_started(tmp_path: Path) -> None:
    db = tmp_path / "r.sqlite"
    db.write_bytes(b"not a database at all, " * 200)
    j = RefereeJournal(db, GAME.name, IDS)
    assert j.set_aside == f"{db}.set-aside" and "not a readable SQLite database" in j.set_aside_why
    assert Path(j.set_aside).read_bytes().startswith(b"not a database")
    assert j.games == [] and j.save(GameRecord(1, 5.0))
    j.close()
    # a row that does not make sense (a start that is not a number) sets it aside too
    con = sqlite3.connect(db)
    con.execute("UPDATE referee_games SET started_at='soon' WHERE game=1")
    con.commit()
    con.close()
    k = RefereeJournal(db, GAME.name, IDS)
    assert k.set_aside == f"{db}.set-aside.2" and "started_at" in k.set_aside_why and k.games == []
    k.close()


def test_a_journal_of_another_game_is_set_aside(tmp_path: Path) -> None:
    db = tmp_path / "r.sqlite"
    j = RefereeJournal(db, "another", ["x", "y"])
    j.save(GameRecord(1, 5.0))
    j.close()
    k = RefereeJournal(db, GAME.name, IDS)
    assert k.set_aside and "the journal of game 'another'" in k.set_aside_why and k.games == []
    k.close()


def test_another_programs_database_is_refused_and_left_as_it_is(tmp_path: Path) -> None:
    db = tmp_path / "coordinator.sqlite"
    Store(db).close()  # a coordinator's journal
    before = db.read_bytes()
    with pytest.raises(ConfigError, match="not a game referee's journal"):
        RefereeJournal(db, GAME.name, IDS)
    assert db.read_bytes() == before and not Path(f"{db}.set-aside").exists()


def test_a_process_referee_keeps_no_journal_in_memory() -> None:
    bus = MemoryNetwork().endpoint("w", "referee")
    ctx = NodeContext("w", "dev", "referee", GameReferee.KIND, bus, WallClock())  # a process's: not simulated
    node = GameReferee(ctx, GameRefereeParams(game=SCENARIO, db=":memory:"))
    with pytest.raises(ConfigError, match="keeps no journal"):
        node.start()


# --------------------------------------------------------------------------- lockstep


class Hand(Node[NoParams]):
    """A player, scripted: ``deliver(hid)`` claims it (as human ``p1``) and,
    once granted, puts it down on the table."""

    KIND = "test-hand"
    Params = NoParams

    def start(self) -> None:
        self.link = ClaimLink(self, AgentKind.HUMAN, agent_id="p1", on_change=self.on_claim)
        self.todo: list[str] = []
        self.done = 0
        self.tick_hz = 20.0

    def deliver(self, hid: str) -> None:
        self.todo.append(hid)
        self.link.claim(hid)

    def on_claim(self, view: ClaimView) -> None:
        if view.status is ClaimStatus.GRANTED and view.hologram_id in self.todo:
            self.todo.remove(view.hologram_id)
            self.link.release(view.hologram_id, slot(self.done))
            self.done += 1

    def tick(self, now: float) -> None:
        self.link.tick(now)


def _state(ls: Lockstep) -> GameState:
    got: list[GameState] = []
    probe = ls.network.endpoint(ls.workspace, f"probe-{len(ls.slots)}-{ls.clock.now()}")
    probe.request(keys.key(ls.workspace, "game.state"), None, lambda rs: got.extend(f for _, f in rs))  # type: ignore[misc]
    ls.settle()
    (state,) = got
    return state


def test_a_referee_killed_mid_series_goes_on_with_the_same_game(tmp_path: Path) -> None:
    ls = Lockstep(workspace="refj", seed=0, health=False)
    try:
        events: list[GameEvent] = []
        tap = ls.network.endpoint("refj", "tap")
        tap.subscribe(keys.pattern("refj", "game.events"), lambda k, f: events.append(f), GameEvent)
        ls.add(CoordinatorNode, "coordinator", {"game": SCENARIO, "tick_hz": 20.0})
        hand = ls.add(Hand, "hand")
        params: dict[str, Any] = {
            "game": SCENARIO,
            "db": str(tmp_path / "referee.sqlite"),
            "games": 2,
            "between_s": 1.0,
            "start_delay_s": 0.5,
            "time_limit_s": 100.0,
            "print_progress": False,
            "linger_s": 0.5,
        }
        ref = ls.add(GameReferee, "referee", params)
        ls.run_until(until=lambda: ref.played == 1, t_end=20.0)
        for hid in IDS:
            hand.deliver(hid)
        ls.run_until(until=lambda: ref.played == 2, t_end=60.0)
        assert [r.reason for r in ref.results] == ["complete"]
        hand.deliver("apple")
        hand.deliver("bottle")
        game2 = ref.referee
        assert game2 is not None
        ls.run_until(until=lambda: len(game2.collected) == 2, t_end=80.0)
        ls.run_until(ls.clock.now() + 3.0)
        started = game2.started_at
        before = _state(ls)
        assert (before.game, before.started, before.ended, sorted(before.collected)) == (2, True, False, IDS[:2])

        ls.kill("referee")  # as SIGKILL
        hand.deliver("cabbage")  # while the referee is down
        ls.run_until(ls.clock.now() + 4.0)
        events.clear()
        ref2 = ls.add(GameReferee, "referee", params)
        assert ref2.played == 2 and ref2.referee is not None and ref2.referee.started_at == started
        assert ref2.results == ref.results and ref2.counters["games_resumed"] == 1
        ls.settle()
        after = _state(ls)
        assert (after.game, after.started, after.ended) == (2, True, False)
        assert sorted(after.collected) == ["apple", "bottle", "cabbage"] and after.remaining == ["tomato"]
        assert after.elapsed_s >= before.elapsed_s + 4.0  # the clock of the same start
        hand.deliver("tomato")
        ls.run_until(until=lambda: ref2.finished, t_end=200.0)
        assert ref2.finished and [r.reason for r in ref2.results] == ["complete", "complete"]
        assert [(e.kind, e.game) for e in events if e.kind in ("start", "end")] == [("end", 2)]
        collected = [(e.hologram_id, e.game) for e in events if e.kind == "collected"]
        assert collected == [("cabbage", 2), ("tomato", 2)]  # what lay collected before is not reported again
        (end,) = [e for e in events if e.kind == "end"]
        assert end.humans == [] and end.value == pytest.approx(ref2.results[1].t)
        assert end.value > after.elapsed_s
    finally:
        ls.close()


def test_a_referee_on_a_journal_that_does_not_read_warns_and_plays(tmp_path: Path) -> None:
    db = tmp_path / "referee.sqlite"
    db.write_bytes(bytes(range(256)) * 16)
    ls = Lockstep(workspace="refc", seed=0, health=False)
    try:
        ls.add(CoordinatorNode, "coordinator", {"game": SCENARIO, "tick_hz": 20.0})
        params = {"game": SCENARIO, "db": str(db), "start_delay_s": 0.5, "print_progress": False}
        ref = ls.add(GameReferee, "referee", params)
        assert ref.counters["journal_set_aside"] == 1 and Path(f"{db}.set-aside").exists()
        ls.run_until(until=lambda: ref.played == 1, t_end=20.0)
        assert ref.played == 1 and RefereeJournal(db, GAME.name, IDS).games[0].number == 1
    finally:
        ls.close()


# --------------------------------------------------------------------------- real processes


def test_a_referee_process_killed_with_sigkill_continues_its_game(tmp_path: Path) -> None:
    """The coordinator and the referee as processes; the test's session plays
    (claims as p1 and puts holograms down on the table). The referee is
    killed (-9) with two collected, a third is put down while it is down;
    started again on the same journal it answers ``game/state`` with the same
    game and start, and the game completes."""
    ws = "refp"
    port = free_port()
    ref_params = {
        "game": SCENARIO,
        "db": str(tmp_path / "referee.sqlite"),
        "start_delay_s": 0.2,
        "rate_hz": 10.0,
        "print_progress": True,
        "linger_s": 0.2,
    }
    with zenoh_router(port, ws), open_test_bus(port, ws) as bus:
        coord = spawn_node(
            "coordinator", "coordinator", port, {"game": SCENARIO, "db": str(tmp_path / "c.sqlite")}, workspace=ws
        )
        ref = spawn_node("game-referee", "referee", port, ref_params, workspace=ws)
        try:
            events: list[GameEvent] = []
            bus.subscribe(keys.pattern(ws, "game.events"), lambda k, f: events.append(f), GameEvent)
            token = keys.key(ws, "live", device_id="dev", node_id="p1", incarnation="i1")
            bus.declare_token(token)

            def state() -> GameState | None:
                for _, f in bus.query(keys.key(ws, "game.state"), None, timeout=2.0):
                    if isinstance(f, GameState):
                        return f
                return None

            def deliver(hid: str, i: int) -> None:
                claim = OwnershipClaim(Header(), hid, "p1", AgentKind.HUMAN, token)
                ckey = keys.key(ws, "coord.claim", hologram_id=hid, agent_id="p1")
                assert wait_for(
                    lambda: any(isinstance(f, OwnershipGrant) for _, f in bus.query(ckey, claim, timeout=3.0)), 20.0
                ), process_log(coord)
                rkey = keys.key(ws, "coord.release", hologram_id=hid, agent_id="p1")
                ((_, ok),) = bus.query(rkey, OwnershipRelease(Header(), hid, "p1", slot(i)), timeout=3.0)
                assert isinstance(ok, Reply) and ok.ok, ok

            assert wait_for(lambda: (s := state()) is not None and s.started, 60.0, drain=bus), process_log(ref)
            deliver(IDS[0], 0)
            deliver(IDS[1], 1)
            assert wait_for(lambda: (s := state()) is not None and len(s.collected) == 2, 20.0, drain=bus)
            before = state()
            assert before is not None and before.game == 1
            assert wait_for(lambda: len(events) >= 3, 10.0, drain=bus)
            assert [e.kind for e in events] == ["start", "collected", "collected"]
            ref.send_signal(signal.SIGKILL)
            ref.wait(10)
            killed_at = time.monotonic()
            events.clear()
            deliver(IDS[2], 2)
            ref = spawn_node("game-referee", "referee", port, ref_params, workspace=ws)
            assert wait_for(lambda: state() is not None, 60.0, drain=bus), process_log(ref)
            assert wait_for(lambda: (s := state()) is not None and len(s.collected) == 3, 20.0, drain=bus)
            asked_at = time.monotonic()
            after = state()
            assert after is not None, process_log(ref)
            assert (after.game, after.started, after.ended) == (1, True, False)
            assert sorted(after.collected) == IDS[:3]
            assert after.elapsed_s >= before.elapsed_s + (asked_at - killed_at)  # the same start
            assert "resumed from the journal: 2/4 collected" in process_log(ref)
            deliver(IDS[3], 3)
            assert wait_for(lambda: any(e.kind == "end" for e in events), 20.0, drain=bus), process_log(ref)
            assert ref.wait(20) == 0  # finished
            bus.inbox.drain(timeout=0.2)
            (end,) = [e for e in events if e.kind == "end"]
            assert end.detail == "complete" and end.game == 1 and end.value > after.elapsed_s
            # no second start (the same game), and what lay collected is not reported again (the
            # event of the one put down meanwhile may go out before this session's interest reaches
            # the new process: game/state is how a late listener learns it)
            seen = [(e.kind, e.hologram_id) for e in events]
            assert seen in (
                [("collected", IDS[2]), ("collected", IDS[3]), ("end", "")],
                [("collected", IDS[3]), ("end", "")],
            ), seen
        finally:
            stop_process(ref)
            stop_process(coord)
            kill_all()
