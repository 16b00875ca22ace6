"""``game-referee``: runs one resource-collection game and reports it.

The game is the file ``game`` names (a game file, or a scenario: a name or a
file; :mod:`sarw_edge.workspace.game`), loaded as ``robot-agent`` loads it.
Waits until the coordinator's table holds every hologram of the game (the
coordinator preloads them), then ``start_delay_s`` more (the other nodes
settle), publishes ``GameEvent(kind="start")`` on ``game/events``; then, at
each change of the table, ``collected`` (hologram, agent, seconds since the
start) and finally ``end`` (``detail`` complete or timeout, ``value`` the
completion time). With ``print_progress`` it prints each event and a summary
on stdout. With ``finish: true`` the node finishes ``linger_s`` after the end
(the runtime's contract: a node that sets ``finished`` exits 0, and
``stop_device_on_exit: true`` in the device file then stops the device).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from sarw_edge.kinds._hologram_table import HologramTable
from sarw_edge.node.base import Node
from sarw_edge.node.uses import TABLE, Uses
from sarw_edge.params import file_param
from sarw_edge.protocol.frames import Frame, GameEvent, GameState, HologramState
from sarw_edge.workspace.files import load_game
from sarw_edge.workspace.referee import Collected, Ended, Referee, RefereeEvent, Uncollected


@dataclass(frozen=True)
class GameRefereeParams:
    #: a game file or a scenario (a built-in name or a file)
    game: str = file_param("paper-1h1r", lambda v, p: load_game(v), names=True)
    start_delay_s: float = 2.0
    time_limit_s: float = 900.0
    rate_hz: float = 2.0
    print_progress: bool = True
    finish: bool = True
    linger_s: float = 1.0


class GameReferee(Node[GameRefereeParams]):
    KIND = "game-referee"
    Params = GameRefereeParams
    USES = TABLE + Uses(publishes=("game.events",), answers=("game.state",))

    def start(self) -> None:
        p = self.params
        self.game = load_game(p.game)
        self.referee: Referee | None = None
        self.ready_at: float | None = None
        self.events: list[RefereeEvent] = []
        self.finished = False
        self.table = HologramTable(on_change=self.on_change)
        self.table.attach(self)
        # nodes that start or restart mid-game ask where it stands
        self.queryable(self.key("game.state"), self.on_state_query)
        self.tick_hz = p.rate_hz

    def game_state(self, now: float) -> GameState:
        wanted = [h.id for h in self.game.holograms]
        ref = self.referee
        collected = sorted(ref.collected) if ref is not None else []
        ended = ref is not None and ref.ended is not None
        return GameState(
            self.header("map", stamp=now, stream="game_state"),
            self.game.name,
            started=ref is not None,
            ended=ended,
            elapsed_s=0.0 if ref is None else max(0.0, (ref.ended.t if ref.ended else now - ref.started_at)),
            collected=collected,
            remaining=[h for h in wanted if h not in collected],
            result=ref.ended.reason if ref is not None and ref.ended is not None else "",
        )

    def on_state_query(self, key: str, payload: Frame | None) -> list[tuple[str, Frame]]:
        self.count("state_queries")
        return [(self.key("game.state"), self.game_state(self.clock.now()))]

    def _say(self, text: str) -> None:
        if self.params.print_progress:
            print(text, file=sys.stdout, flush=True)

    def _event(
        self, kind: str, now: float, hologram_id: str = "", agent_id: str = "", detail: str = "", value: float = 0.0
    ) -> None:
        self.publish(
            self.key("game.events"),
            GameEvent(self.header("map", stamp=now, stream="game"), kind, hologram_id, agent_id, detail, value),
        )

    def on_change(self, changed: list[HologramState]) -> None:
        if self.referee is None:
            return
        now = self.clock.now()
        for ev in self.referee.update(changed, now):
            self._report(ev, now)

    def _report(self, ev: RefereeEvent, now: float) -> None:
        self.events.append(ev)
        n = len(self.game.holograms)
        assert self.referee is not None
        if isinstance(ev, Collected):
            self._event("collected", now, ev.hologram_id, ev.agent_id, value=ev.t)
            self._say(
                f"[{ev.t:7.1f} s] {ev.hologram_id} collected by {ev.agent_id or '?'} ({len(self.referee.collected)}/{n})"
            )
        elif isinstance(ev, Uncollected):
            self._event("uncollected", now, ev.hologram_id, ev.agent_id, value=ev.t)
            self._say(f"[{ev.t:7.1f} s] {ev.hologram_id} taken off the table by {ev.agent_id or '?'}")
        elif isinstance(ev, Ended):
            self._event("end", now, detail=ev.reason, value=ev.t)
            self._say(self.referee.summary())

    def tick(self, now: float) -> None:
        wanted = self.game.hologram_ids
        if self.referee is None:
            if not wanted <= set(self.table.states):
                return
            if self.ready_at is None:
                self.ready_at = now
                self._say(
                    f"game {self.game.name}: {len(wanted)} holograms in place; starting in {self.params.start_delay_s:.0f} s"
                )
            if now - self.ready_at >= self.params.start_delay_s:
                self.referee = Referee(self.game, now, self.params.time_limit_s)
                self._event("start", now, detail=self.game.name)
                self._say(
                    f"[    0.0 s] game started: collect {len(wanted)} holograms onto the {self.game.drop_zone.name}"
                )
            return
        if self.referee.ended is None:
            for ev in self.referee.update(self.table.states.values(), now):
                self._report(ev, now)
        elif self.params.finish and now - self.started_ended_at(now) >= self.params.linger_s:
            self.finished = True

    def started_ended_at(self, now: float) -> float:
        assert self.referee is not None and self.referee.ended is not None
        return self.referee.started_at + self.referee.ended.t

    @property
    def result(self) -> Ended | None:
        return None if self.referee is None else self.referee.ended


NODE = GameReferee
