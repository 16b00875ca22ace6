"""``game-referee``: runs resource-collection games and reports them.

The game is the file ``game`` names (a game file, or a scenario: a name or a
file; :mod:`sarw_edge.workspace.game`), loaded as ``robot-agent`` loads it.
Waits until the coordinator's table holds every hologram of the game (the
coordinator preloads them), then ``start_delay_s`` more (the other nodes
settle), publishes ``GameEvent(kind="start")`` on ``game/events``; then, at
each change of the table, ``collected`` (hologram, agent, seconds since the
start) and finally ``end`` (``detail`` complete or timeout, ``value`` the
completion time, ``humans`` and ``robots`` who played: every human whose
headset reported its head on ``human/<id>/head`` and every robot that
reported its pose on ``robot/<id>/pose`` during the game). Every event names
its game's number (``game``, from 1). With ``print_progress`` it prints each
event and a summary on stdout, and, when it starts and at each game's start,
where a person joins (``join_url``, when given).

``games`` says how many games to play one after another (1 by default; 0:
for ever). After a game ends the table stays as it ended for ``between_s``;
then the referee asks the coordinator to reset it (a ``TableReset`` on
``coord/reset``: every preloaded hologram back at its start pose, every
lease on them ended, one batched state frame) and starts the next game as
soon as its mirror of the table shows the reset (every hologram of the game
at the Reply's ``(epoch, version)`` or later). A reset that is refused or
not answered (the coordinator restarting) is asked again every
``reset_retry_s``. With ``finish: true`` the node finishes ``linger_s``
after the last game's end (the runtime's contract: a node that sets
``finished`` exits 0, and ``stop_device_on_exit: true`` in the device file
then stops the device).

**Journal**: the series is journaled (``db``: an SQLite file, or empty for
a file of the device's run, ``$SARW_RUN_DIR/<node id>.journal.sqlite``, as
the coordinator's; :class:`sarw_edge.store.RefereeJournal`): each game's
number and start time, what lies collected and by whom, who held each
hologram last, who played, and each game's end, committed before the event
that reports it is published. A referee restarted on the same journal
(killed, and restarted by ``sarw-edge up``) goes on with the same game: the
same number in the series, the same start (its elapsed time goes on), the
same collected set, the earlier games' results; ``game/state`` answers from
it. What changed on the table while it was down is seen when it is back
(credited at that time). A journal file that does not read, or one of
another game, is set aside with a warning (``journal_set_aside``) and a
fresh one started; a database of something else is a configuration error.
A write that fails is counted (``journal_failed``), logged, and written
again with the next change; the game goes on.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable
from dataclasses import dataclass

from sarw_edge.errors import ConfigError
from sarw_edge.node.base import Node
from sarw_edge.node.hologram_table import HologramTable
from sarw_edge.node.uses import TABLE, Uses
from sarw_edge.params import file_param
from sarw_edge.protocol.frames import (
    Frame,
    GameEvent,
    GameState,
    HeadPose,
    HologramState,
    Reply,
    RobotPose,
    TableReset,
)
from sarw_edge.store import GameRecord, JournalWriteError, RefereeJournal, check_db_path, journal_path
from sarw_edge.workspace.files import load_game
from sarw_edge.workspace.referee import Collected, Ended, Referee, RefereeEvent, Uncollected

_NO_JOURNAL = (
    "db: ':memory:' keeps no journal, so a restart would lose the game; "
    "leave db empty for a journal of the device's run, or name a file"
)


def _check_db(value: str, p: GameRefereeParams) -> None:
    if os.path.basename(value) == ":memory:":
        raise ConfigError(_NO_JOURNAL, field="db")  # a node process keeps no journal in memory
    check_db_path(value, p.create_db_dir)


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
    #: how many games to play, one after another (0: for ever)
    games: int = 1
    #: after a game ends, how long the table stays as it ended before the reset and the next game
    between_s: float = 10.0
    #: a reset refused or not answered is asked again after this long
    reset_retry_s: float = 2.0
    #: where a person joins the game (a headset app's address), printed at each start
    join_url: str = ""
    #: the series' journal, an SQLite file (in a device file, relative to it);
    #: "": a file of the device's run, as the coordinator's. Its directory must
    #: exist unless ``create_db_dir``.
    db: str = file_param("", _check_db)
    create_db_dir: bool = False


class GameReferee(Node[GameRefereeParams]):
    KIND = "game-referee"
    Params = GameRefereeParams
    USES = TABLE + Uses(
        publishes=("game.events",),
        subscribes=("human.head", "robot.pose"),
        queries=("coord.reset",),
        answers=("game.state",),
    )

    def start(self) -> None:
        p = self.params
        if p.rate_hz <= 0:
            raise ConfigError(f"rate_hz: expected > 0, got {p.rate_hz}", field="rate_hz")
        if p.games < 0:
            raise ConfigError(f"games: expected >= 0 (0: for ever), got {p.games}", field="games")
        for name in ("between_s", "reset_retry_s", "start_delay_s", "linger_s"):
            if getattr(p, name) < 0:
                raise ConfigError(f"{name}: expected >= 0, got {getattr(p, name)}", field=name)
        self.game = load_game(p.game)
        #: the game under way, or the last one (None before the first)
        self.referee: Referee | None = None
        #: how many games have started
        self.played = 0
        #: every game's end, in order
        self.results: list[Ended] = []
        self.ready_at: float | None = None
        self.events: list[RefereeEvent] = []
        self.finished = False
        #: who reported themselves, and when last: human id / robot id -> time
        self.heads_seen: dict[str, float] = {}
        self.robots_seen: dict[str, float] = {}
        #: the reset between two games: asked (waiting for its reply), and the
        #: ``(epoch, version)`` the table must reach before the next start
        self._reset_asked = False
        self._retry_at = 0.0
        self._reset_mark: tuple[int, int] | None = None
        self.resets = 0
        #: who reported themselves during the current game
        self._humans: set[str] = set()
        self._robots: set[str] = set()
        self._open_journal()
        self.table = HologramTable(on_change=self.on_change)
        self.table.attach(self)
        self.subscribe(self.pattern("human.head"), HeadPose, self.on_head, latest=True)
        self.subscribe(self.pattern("robot.pose"), RobotPose, self.on_robot, latest=True)
        # nodes that start or restart mid-game ask where it stands
        self.queryable(self.key("game.state"), self.on_state_query)
        self.tick_hz = p.rate_hz
        if p.join_url:
            self._say(f"game {self.game.name}: open {p.join_url} to play")

    # ------------------------------------------------------------------ the journal

    def _open_journal(self) -> None:
        p = self.params
        if os.path.basename(p.db) == ":memory:" and not self.ctx.simulated:
            raise ConfigError(_NO_JOURNAL, field="db")
        path, self._remove_journal = journal_path(p.db, self.node_id, self.ctx.simulated)
        self.journal = RefereeJournal(path, self.game.name, self.game.hologram_ids, create_dir=p.create_db_dir)
        if self.journal.set_aside:
            self.count("journal_set_aside")
            self.log.warning(
                "journal %s set aside as %s (%s); starting a fresh one",
                path,
                self.journal.set_aside,
                self.journal.set_aside_why,
            )
        games = self.journal.games
        self.log.info("journal %s: %d game(s) of the series", path, len(games))
        if not games:
            return
        last = games[-1]
        self.played = last.number
        self.results = [g.ended for g in games if g.ended is not None]
        self.referee = Referee(
            self.game, last.started_at, p.time_limit_s, dict(last.holders), dict(last.collected), last.ended
        )
        self._humans, self._robots = set(last.humans), set(last.robots)
        self.count("games_resumed")
        which = f"game {self.played}" if self._series else "game"
        n = len(self.game.holograms)
        if last.ended is None:
            t = self.clock.now() - last.started_at
            self._say(f"[{t:7.1f} s] {which} resumed from the journal: {len(last.collected)}/{n} collected")
        else:
            self._say(f"{which} resumed from the journal: ended, {last.ended.reason} in {last.ended.t:.1f} s")

    def _save(self) -> None:
        """Journal the current game as it stands (what changed since the last save)."""
        ref = self.referee
        if ref is None:
            return
        g = GameRecord(self.played, ref.started_at, ref.collected, ref.holders, ref.ended, self._humans, self._robots)
        try:
            self.journal.save(g)
        except JournalWriteError as err:
            self.count("journal_failed")
            self.log.warning("%s (written again with the next change)", err)

    def stop(self) -> None:
        journal = getattr(self, "journal", None)  # None: the start stopped before it
        if journal is not None:
            journal.close(remove=self._remove_journal)

    # ------------------------------------------------------------------ who plays

    def _playing(self) -> bool:
        return self.referee is not None and self.referee.ended is None

    def on_head(self, key: str, frame: HeadPose) -> None:
        if frame.human_id:
            self.heads_seen[frame.human_id] = self.clock.now()
            if frame.human_id not in self._humans and self._playing():
                self._humans.add(frame.human_id)
                self._save()

    def on_robot(self, key: str, frame: RobotPose) -> None:
        if frame.robot_id:
            self.robots_seen[frame.robot_id] = self.clock.now()
            if frame.robot_id not in self._robots and self._playing():
                self._robots.add(frame.robot_id)
                self._save()

    def players(self) -> tuple[list[str], list[str]]:
        """The humans and the robots that reported themselves during the current game."""
        return sorted(self._humans), sorted(self._robots)

    # ------------------------------------------------------------------ reports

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
            game=self.played,
        )

    def on_state_query(self, key: str, payload: Frame | None) -> list[tuple[str, Frame]]:
        self.count("state_queries")
        return [(self.key("game.state"), self.game_state(self.clock.now()))]

    def _say(self, text: str) -> None:
        if self.params.print_progress:
            print(text, file=sys.stdout, flush=True)

    def _event(
        self,
        kind: str,
        now: float,
        hologram_id: str = "",
        agent_id: str = "",
        detail: str = "",
        value: float = 0.0,
        humans: list[str] | None = None,
        robots: list[str] | None = None,
    ) -> None:
        self.publish(
            self.key("game.events"),
            GameEvent(
                self.header("map", stamp=now, stream="game"),
                kind,
                hologram_id,
                agent_id,
                detail,
                value,
                self.played,
                humans or [],
                robots or [],
            ),
        )

    @property
    def _series(self) -> bool:
        """More than one game: the printed lines name each game's number."""
        return self.params.games != 1

    def on_change(self, changed: list[HologramState]) -> None:
        if self.referee is None:
            return
        now = self.clock.now()
        if self.referee.ended is None:
            self._update(changed, now)
        elif self._reset_mark is not None and self._table_reset():
            self._begin(now)

    def _update(self, states: Iterable[HologramState], now: float) -> None:
        """Referee the table's states: journal what changed, then report it."""
        assert self.referee is not None
        events = self.referee.update(states, now)
        self._save()
        for ev in events:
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
            self.results.append(ev)
            humans, robots = self.players()
            self._event("end", now, detail=ev.reason, value=ev.t, humans=humans, robots=robots)
            self._say(self.referee.summary(self.played if self._series else 0, humans, robots))
            if self._more():
                self._say(f"next game in {self.params.between_s:.0f} s")

    # ------------------------------------------------------------------ the games

    def _more(self) -> bool:
        """Whether another game follows the one that ended."""
        return self.params.games == 0 or self.played < self.params.games

    def _begin(self, now: float) -> None:
        self._reset_mark = None
        self.played += 1
        self.referee = Referee(self.game, now, self.params.time_limit_s)
        self._humans, self._robots = set(), set()
        self._save()
        self._event("start", now, detail=self.game.name)
        wanted = self.game.hologram_ids
        which = f"game {self.played}" if self._series else "game"
        self._say(f"[    0.0 s] {which} started: collect {len(wanted)} holograms onto the {self.game.drop_zone.name}")
        if self.params.join_url:
            self._say(f"open {self.params.join_url} to play")

    def _ask_reset(self, now: float) -> None:
        self._reset_asked = True
        self.request(
            self.key("coord.reset"),
            TableReset(self.header(stream="reset"), self.node_id, "reset"),
            self._on_reset,
            timeout=max(self.params.reset_retry_s, 1.0),
        )

    def _on_reset(self, replies: list[tuple[str, Frame]]) -> None:
        self._reset_asked = False
        now = self.clock.now()
        for _key, f in replies:
            if isinstance(f, Reply) and f.ok:
                self.resets += 1
                self.count("resets")
                self._reset_mark = (int(f.epoch), int(f.version))
                if self._table_reset():
                    self._begin(now)
                return
            if isinstance(f, Reply):
                self.log.warning("reset refused by the coordinator: %s", f.reason)
        self.count("resets_failed")
        self._retry_at = now + self.params.reset_retry_s

    def _table_reset(self) -> bool:
        """Whether the table mirror shows the reset asked for."""
        if self._reset_mark is None:
            return False
        epoch, version = self._reset_mark
        mirror = self.table.mirror
        if mirror.epoch > epoch:
            return True  # a new incarnation republished its (reset) table
        if mirror.epoch < epoch:
            return False
        states = self.table.states
        return all(h in states and states[h].version >= version for h in self.game.hologram_ids)

    def tick(self, now: float) -> None:
        wanted = self.game.hologram_ids
        ref = self.referee
        if ref is None:
            if not wanted <= set(self.table.states):
                return
            if self.ready_at is None:
                self.ready_at = now
                self._say(
                    f"game {self.game.name}: {len(wanted)} holograms in place; starting in {self.params.start_delay_s:.0f} s"
                )
            if now - self.ready_at >= self.params.start_delay_s:
                self._begin(now)
            return
        if ref.ended is None:
            self._update(self.table.states.values(), now)
            return
        ended_at = self.started_ended_at(now)
        if not self._more():
            if self.params.finish and now - ended_at >= self.params.linger_s:
                self.finished = True
        elif self._reset_mark is not None:
            if self._table_reset():
                self._begin(now)
        elif not self._reset_asked and now - ended_at >= self.params.between_s and now >= self._retry_at:
            self._ask_reset(now)

    def started_ended_at(self, now: float) -> float:
        assert self.referee is not None and self.referee.ended is not None
        return self.referee.started_at + self.referee.ended.t

    def health_counters(self) -> dict[str, float]:
        return {
            "games": float(self.played),
            "resets": float(self.resets),
            "journal_commits": float(self.journal.commits),
        }

    @property
    def result(self) -> Ended | None:
        """The current game's end (None while it runs, or before the first)."""
        return None if self.referee is None else self.referee.ended


NODE = GameReferee
