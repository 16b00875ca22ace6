"""The game referee's durable state: one SQLite file in WAL mode.

Tables::

    referee_meta(key PK, value)              "format" (FORMAT), "game" (the game's name),
                                             "holograms" (its hologram ids, sorted, comma-separated)
    referee_games(game PK, started_at, reason, ended_t)
                                             one row per game of the series that started;
                                             ``reason`` "" while it runs
    referee_collected(game, hologram_id, agent_id, t)
                                             what lies collected (PK game, hologram_id)
    referee_holders(game, hologram_id, agent_id)
                                             the last holder of each hologram (the one credited)
    referee_players(game, kind, agent_id)    who reported themselves during the game
                                             (kind "human" or "robot")

:meth:`RefereeJournal.save` writes the difference between a game's state and
what the journal holds of it in one transaction, committed before it
returns, so the referee reports only what a restart restores. Times are the
referee's clock (epoch seconds in a process), so a restarted referee's
elapsed time goes on from the same start.

A file that is not an SQLite database, or whose pages do not check, is
*set aside* (renamed ``<file>.set-aside``, ``.set-aside.2``, ..., with its
``-wal`` and ``-shm``), and so is a referee journal of another game; the
referee starts a fresh one and says so (:attr:`RefereeJournal.set_aside`).
A database that holds other tables (another program's, a coordinator's
journal) is left as it is: a :class:`~sarw_edge.errors.ConfigError`.
"""

from __future__ import annotations

import contextlib
import math
import os
import sqlite3
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from sarw_edge.errors import ConfigError, SarwError
from sarw_edge.store.sqlite import check_db_path, in_transaction
from sarw_edge.workspace.referee import Collected, Ended

FORMAT = "sarw-game-referee 1"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS referee_meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS referee_games (
    game INTEGER PRIMARY KEY,
    started_at REAL NOT NULL,
    reason TEXT NOT NULL DEFAULT '',
    ended_t REAL NOT NULL DEFAULT 0
);
CREATE TABLE IF NOT EXISTS referee_collected (
    game INTEGER NOT NULL, hologram_id TEXT NOT NULL, agent_id TEXT NOT NULL, t REAL NOT NULL,
    PRIMARY KEY (game, hologram_id)
);
CREATE TABLE IF NOT EXISTS referee_holders (
    game INTEGER NOT NULL, hologram_id TEXT NOT NULL, agent_id TEXT NOT NULL,
    PRIMARY KEY (game, hologram_id)
);
CREATE TABLE IF NOT EXISTS referee_players (
    game INTEGER NOT NULL, kind TEXT NOT NULL, agent_id TEXT NOT NULL,
    PRIMARY KEY (game, kind, agent_id)
);
"""

#: SQLite's answers for a file that is not a database or whose pages are broken
_CORRUPT = {"SQLITE_NOTADB", "SQLITE_CORRUPT"}


class JournalWriteError(SarwError):
    """A referee journal could not be written (the game goes on in memory)."""

    cause = "journal"


class _SetAside(Exception):
    """The file is to be set aside: ``why`` says why."""

    def __init__(self, why: str) -> None:
        super().__init__(why)
        self.why = why


@dataclass
class GameRecord:
    """One game of the series as the journal holds it."""

    number: int
    started_at: float
    collected: dict[str, Collected] = field(default_factory=dict)
    holders: dict[str, str] = field(default_factory=dict)
    ended: Ended | None = None
    humans: set[str] = field(default_factory=set)
    robots: set[str] = field(default_factory=set)

    def copy(self) -> GameRecord:
        return GameRecord(
            self.number,
            self.started_at,
            dict(self.collected),
            dict(self.holders),
            self.ended,
            set(self.humans),
            set(self.robots),
        )


def _finite(value: object, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _SetAside(f"{what}: expected a finite number, got {value!r}")
    return float(value)


def _text(value: object, what: str) -> str:
    if not isinstance(value, str):
        raise _SetAside(f"{what}: expected text, got {value!r}")
    return value


class RefereeJournal:
    """The journal of one referee's series of games. ``path`` ``":memory:"`` keeps nothing."""

    def __init__(
        self,
        path: str | Path,
        game: str,
        hologram_ids: Iterable[str],
        synchronous: str = "normal",
        create_dir: bool = False,
    ) -> None:
        sync = synchronous.upper()
        if sync not in ("NORMAL", "FULL"):
            raise ConfigError(f"synchronous: expected 'normal' or 'full', got {synchronous!r}", field="synchronous")
        self.path = str(path)
        self.game = game
        self.holograms = ",".join(sorted(hologram_ids))
        self._sync = sync
        #: where a corrupt journal, or one of another game, was moved ("" none), and why
        self.set_aside = ""
        self.set_aside_why = ""
        check_db_path(self.path, create_dir)
        if self.path != ":memory:" and create_dir:
            try:
                Path(self.path).parent.mkdir(parents=True, exist_ok=True)
            except OSError as err:
                raise ConfigError(
                    f"db: {self.path!r}: cannot create its directory: {err.strerror}", field="db"
                ) from None
        try:
            self._db, self.games = self._open()
        except _SetAside as err:
            self.set_aside_why = err.why
            self.set_aside = self._move_aside()
            try:
                self._db, self.games = self._open()
            except _SetAside as again:
                raise ConfigError(f"db {self.path!r}: cannot start a fresh journal: {again.why}", field="db") from None
        #: what the journal holds of each game (the last save's or the load's)
        self._saved: dict[int, GameRecord] = {g.number: g.copy() for g in self.games}
        self.commits = 0

    # ------------------------------------------------------------------ open and load

    def _open(self) -> tuple[sqlite3.Connection, list[GameRecord]]:
        try:
            db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
        except sqlite3.Error as err:
            raise ConfigError(f"db {self.path!r}: cannot open: {err}", field="db") from err
        try:
            games = self._check_and_load(db)
        except sqlite3.Error as err:
            with contextlib.suppress(sqlite3.Error):
                db.close()
            if getattr(err, "sqlite_errorname", "") in _CORRUPT:
                raise _SetAside(f"not a readable SQLite database ({err})") from None
            raise ConfigError(f"db {self.path!r}: cannot open: {err}", field="db") from err
        except BaseException:
            with contextlib.suppress(sqlite3.Error):
                db.close()
            raise
        return db, games

    def _check_and_load(self, db: sqlite3.Connection) -> list[GameRecord]:
        db.execute("PRAGMA journal_mode=WAL")
        db.execute(f"PRAGMA synchronous={self._sync}")
        problems = [str(r[0]) for r in db.execute("PRAGMA quick_check")]
        if problems != ["ok"]:
            raise _SetAside(f"its pages do not check ({'; '.join(problems[:3])})")
        tables = sorted(str(n) for (n,) in db.execute("SELECT name FROM sqlite_master WHERE type='table'"))
        if tables and "referee_meta" not in tables:
            raise ConfigError(
                f"db {self.path!r}: not a game referee's journal (its tables: {', '.join(tables)}); "
                "name another file, or leave db empty",
                field="db",
            )
        db.executescript(_SCHEMA)
        meta = {str(k): v for k, v in db.execute("SELECT key, value FROM referee_meta")}
        if not meta:
            rows = [("format", FORMAT), ("game", self.game), ("holograms", self.holograms)]
            db.execute("BEGIN IMMEDIATE")
            db.executemany("INSERT INTO referee_meta (key, value) VALUES (?, ?)", rows)
            db.execute("COMMIT")
            return []
        if meta.get("format") != FORMAT:
            raise ConfigError(
                f"db {self.path!r}: a referee journal of format {meta.get('format')!r}, "
                f"this referee writes {FORMAT!r}; name another file",
                field="db",
            )
        if meta.get("game") != self.game or meta.get("holograms") != self.holograms:
            raise _SetAside(f"the journal of game {meta.get('game')!r}, not of {self.game!r}")
        return self._load(db)

    def _load(self, db: sqlite3.Connection) -> list[GameRecord]:
        games: dict[int, GameRecord] = {}
        for n, started_at, reason, ended_t in db.execute(
            "SELECT game, started_at, reason, ended_t FROM referee_games ORDER BY game"
        ):
            if not isinstance(n, int) or n < 1:
                raise _SetAside(f"a game numbered {n!r}")
            g = GameRecord(n, _finite(started_at, f"game {n}: started_at"))
            if _text(reason, f"game {n}: reason"):
                g.ended = Ended(reason, _finite(ended_t, f"game {n}: ended_t"))
            games[n] = g
        if list(games) != list(range(1, len(games) + 1)):
            raise _SetAside(f"games numbered {sorted(games)} (expected 1, 2, ...)")
        for n, hid, agent, t in db.execute("SELECT game, hologram_id, agent_id, t FROM referee_collected"):
            hologram_id = _text(hid, "hologram_id")
            self._of(games, n).collected[hologram_id] = Collected(
                hologram_id, _text(agent, "agent_id"), _finite(t, "t")
            )
        for n, hid, agent in db.execute("SELECT game, hologram_id, agent_id FROM referee_holders"):
            self._of(games, n).holders[_text(hid, "hologram_id")] = _text(agent, "agent_id")
        for n, kind, agent in db.execute("SELECT game, kind, agent_id FROM referee_players"):
            g = self._of(games, n)
            if kind == "human":
                g.humans.add(_text(agent, "agent_id"))
            elif kind == "robot":
                g.robots.add(_text(agent, "agent_id"))
            else:
                raise _SetAside(f"a player of kind {kind!r}")
        return [games[n] for n in sorted(games)]

    @staticmethod
    def _of(games: dict[int, GameRecord], n: object) -> GameRecord:
        g = games.get(n) if isinstance(n, int) else None
        if g is None:
            raise _SetAside(f"a row of game {n!r}, which never started")
        return g

    def _move_aside(self) -> str:
        """Rename the journal's files out of the way; the new name of the main one."""
        base = f"{self.path}.set-aside"
        target, n = base, 1
        while os.path.exists(target):
            n += 1
            target = f"{base}.{n}"
        try:
            os.replace(self.path, target)
            for suffix in ("-wal", "-shm"):
                if os.path.exists(self.path + suffix):
                    os.replace(self.path + suffix, target + suffix)
        except OSError as err:
            raise ConfigError(
                f"db {self.path!r}: {self.set_aside_why}, and it cannot be set aside: {err.strerror}", field="db"
            ) from None
        return target

    # ------------------------------------------------------------------ writes

    def save(self, g: GameRecord) -> bool:
        """Write what changed in game ``g`` since the journal last held it (one
        transaction, committed on return); False when nothing had changed.
        A failed write raises :class:`JournalWriteError` and leaves the journal
        as it was, so the next save writes the difference again."""
        old = self._saved.get(g.number)
        ops: list[tuple[str, tuple[object, ...]]] = []
        n = g.number
        if old is None:
            ops.append(("INSERT OR REPLACE INTO referee_games (game, started_at) VALUES (?, ?)", (n, g.started_at)))
            for table in ("referee_collected", "referee_holders", "referee_players"):
                ops.append((f"DELETE FROM {table} WHERE game=?", (n,)))
            old = GameRecord(n, g.started_at)
        if g.ended != old.ended:
            reason, t = (g.ended.reason, g.ended.t) if g.ended is not None else ("", 0.0)
            ops.append(("UPDATE referee_games SET reason=?, ended_t=? WHERE game=?", (reason, t, n)))
        for hid in old.collected.keys() - g.collected.keys():
            ops.append(("DELETE FROM referee_collected WHERE game=? AND hologram_id=?", (n, hid)))
        for hid, c in g.collected.items():
            if old.collected.get(hid) != c:
                ops.append(
                    (
                        "INSERT OR REPLACE INTO referee_collected (game, hologram_id, agent_id, t) VALUES (?, ?, ?, ?)",
                        (n, hid, c.agent_id, c.t),
                    )
                )
        for hid, agent in g.holders.items():
            if old.holders.get(hid) != agent:
                ops.append(
                    (
                        "INSERT OR REPLACE INTO referee_holders (game, hologram_id, agent_id) VALUES (?, ?, ?)",
                        (n, hid, agent),
                    )
                )
        for kind, now, before in (("human", g.humans, old.humans), ("robot", g.robots, old.robots)):
            for agent in sorted(now - before):
                ops.append(
                    ("INSERT OR IGNORE INTO referee_players (game, kind, agent_id) VALUES (?, ?, ?)", (n, kind, agent))
                )
        if not ops:
            return False

        def apply(db: sqlite3.Connection) -> None:
            for sql, args in ops:
                db.execute(sql, args)

        self._run(apply)
        self._saved[n] = g.copy()
        return True

    def _run(self, fn: Callable[[sqlite3.Connection], object]) -> None:
        try:
            in_transaction(self._db, fn)
        except sqlite3.Error as err:
            raise JournalWriteError(f"journal {self.path!r}: write failed: {err}", field="db") from err
        self.commits += 1

    def close(self, remove: bool = False) -> None:
        """Close the journal; ``remove`` deletes its files too (a temporary journal)."""
        with contextlib.suppress(sqlite3.Error):
            self._db.close()
        if remove and self.path != ":memory:":
            for suffix in ("", "-wal", "-shm"):
                with contextlib.suppress(OSError):
                    os.unlink(self.path + suffix)
