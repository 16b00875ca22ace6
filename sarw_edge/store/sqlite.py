"""The coordinator's durable state: one SQLite file in WAL mode.

Tables::

    holograms(hologram_id PK, model_hash, px, py, pz, qx, qy, qz, qw, version,
              owner, owner_kind, token, offer_to)
                                               one row per live hologram (map frame),
                                               with its holder's open offer
    models(model_hash PK, format, name, data)  model bytes by content hash
    meta(key PK, value)                        "versions_reserved", "epoch"

``epoch`` counts the coordinator's incarnations on this journal:
:meth:`Store.begin_epoch` raises it by one and commits it before the
coordinator answers anything, so every incarnation's epoch is higher than
every earlier one's (protocols/SPEC.md, Versions). A fresh journal is at
epoch 0.

:meth:`Store.write` takes the journal effects of one coordinator step and
commits them in one transaction before it returns, so the adapter can
acknowledge what they back. WAL with ``synchronous=NORMAL`` (the default) is
durable across a killed process (SIGKILL): committed pages are in the WAL
file, which the next open replays; only a power loss can lose the last
commits. ``synchronous="full"`` syncs the WAL on every commit (power-loss
safe, slower).
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from sarw_edge.coordinator.events import (
    Effect,
    FlushPoses,
    JournalRemove,
    JournalRow,
    JournalVersions,
    Row,
)
from sarw_edge.errors import ConfigError, CoordinatorError
from sarw_edge.protocol.frames import AgentKind, Pose

_SCHEMA = """
CREATE TABLE IF NOT EXISTS holograms (
    hologram_id TEXT PRIMARY KEY,
    model_hash TEXT NOT NULL,
    px REAL NOT NULL, py REAL NOT NULL, pz REAL NOT NULL,
    qx REAL NOT NULL, qy REAL NOT NULL, qz REAL NOT NULL, qw REAL NOT NULL,
    version INTEGER NOT NULL,
    owner TEXT NOT NULL DEFAULT '',
    owner_kind TEXT NOT NULL DEFAULT '',
    token TEXT NOT NULL DEFAULT '',
    offer_to TEXT NOT NULL DEFAULT ''
);
CREATE TABLE IF NOT EXISTS models (
    model_hash TEXT PRIMARY KEY,
    format TEXT NOT NULL,
    name TEXT NOT NULL DEFAULT '',
    data BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value INTEGER NOT NULL);
"""

_UPSERT = (
    "INSERT OR REPLACE INTO holograms "
    "(hologram_id, model_hash, px, py, pz, qx, qy, qz, qw, version, owner, owner_kind, token, offer_to) "
    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"
)
_POSE = "UPDATE holograms SET px=?, py=?, pz=?, qx=?, qy=?, qz=?, qw=?, version=? WHERE hologram_id=?"


@dataclass(frozen=True)
class Journal:
    """What a store holds at open: the table, the version reservation, the model hashes."""

    rows: list[Row]
    reserved: int
    models: list[str]
    #: the epoch of the journal's last incarnation (0: a fresh journal)
    epoch: int = 0


@dataclass(frozen=True)
class StoredModel:
    model_hash: str
    format: str
    name: str
    data: bytes


def _row_values(r: Row) -> tuple[object, ...]:
    p, q = r.pose.position, r.pose.orientation
    kind = r.owner_kind.value if r.owner_kind is not None else ""
    return (r.hologram_id, r.model_hash, *p, *q, r.version, r.owner, kind, r.token, r.offer_to)


def in_transaction(db: sqlite3.Connection, fn: Callable[[sqlite3.Connection], object]) -> None:
    """Run ``fn(db)`` in one immediate transaction: committed whole, or rolled
    back when it raises (``sqlite3.Error`` goes to the caller)."""
    db.execute("BEGIN IMMEDIATE")
    try:
        fn(db)
    except BaseException:
        db.execute("ROLLBACK")
        raise
    db.execute("COMMIT")


def check_db_path(path: str, create_dir: bool) -> None:
    """A journal file's directory exists, or may be created (``create_dir``):
    a typo in a path is an error, not a new directory somewhere."""
    if not path or path == ":memory:":
        return
    parent = Path(path).parent
    if parent.is_dir():
        return
    if parent.exists():
        raise ConfigError(f"db: {path!r}: {str(parent)!r} is not a directory", field="db")
    if not create_dir:
        raise ConfigError(
            f"db: {path!r}: the directory {str(parent)!r} does not exist (create it, or set create_db_dir: true)",
            field="db",
        )


class Store:
    """SQLite journal of one coordinator. ``path`` ``":memory:"`` keeps nothing."""

    def __init__(self, path: str | Path, synchronous: str = "normal", create_dir: bool = False) -> None:
        sync = synchronous.upper()
        if sync not in ("NORMAL", "FULL"):
            raise ConfigError(f"synchronous: expected 'normal' or 'full', got {synchronous!r}", field="synchronous")
        self.path = str(path)
        check_db_path(self.path, create_dir)
        if self.path != ":memory:" and create_dir:
            try:
                Path(self.path).parent.mkdir(parents=True, exist_ok=True)
            except OSError as err:
                raise ConfigError(
                    f"db: {self.path!r}: cannot create its directory: {err.strerror}", field="db"
                ) from None
        try:
            self._db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute(f"PRAGMA synchronous={sync}")
            self._db.executescript(_SCHEMA)
            columns = {c[1] for c in self._db.execute("PRAGMA table_info(holograms)")}
            if "offer_to" not in columns:  # a journal without the column gains it, empty
                self._db.execute("ALTER TABLE holograms ADD COLUMN offer_to TEXT NOT NULL DEFAULT ''")
        except sqlite3.Error as err:
            raise ConfigError(f"db {self.path!r}: cannot open: {err}", field="db") from err
        self.commits = 0

    # ------------------------------------------------------------------ reads

    def load(self) -> Journal:
        rows = []
        for hid, mh, px, py, pz, qx, qy, qz, qw, ver, owner, kind, token, offer_to in self._db.execute(
            "SELECT hologram_id, model_hash, px, py, pz, qx, qy, qz, qw, version, owner, owner_kind, token, offer_to "
            "FROM holograms ORDER BY hologram_id"
        ):
            rows.append(
                Row(
                    hid,
                    mh,
                    Pose((px, py, pz), (qx, qy, qz, qw)),
                    int(ver),
                    owner,
                    AgentKind(kind) if kind else None,
                    token,
                    offer_to,
                )
            )
        models = [m for (m,) in self._db.execute("SELECT model_hash FROM models ORDER BY model_hash")]
        return Journal(rows, self._meta("versions_reserved"), models, self._meta("epoch"))

    def _meta(self, key: str) -> int:
        got = self._db.execute("SELECT value FROM meta WHERE key=?", (key,)).fetchone()
        return int(got[0]) if got else 0

    def begin_epoch(self) -> int:
        """Raise the journal's epoch by one, committed; returns the new epoch."""
        epoch = self._meta("epoch") + 1
        self._run(lambda db: db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('epoch', ?)", (epoch,)))
        return epoch

    def model(self, model_hash: str) -> StoredModel | None:
        got = self._db.execute("SELECT format, name, data FROM models WHERE model_hash=?", (model_hash,)).fetchone()
        if got is None:
            return None
        return StoredModel(model_hash, got[0], got[1], bytes(got[2]))

    # ------------------------------------------------------------------ writes

    def put_model(self, model_hash: str, fmt: str, data: bytes, name: str = "") -> None:
        """Store a model's bytes (committed on return); the caller checked the hash."""
        self._run(
            lambda db: db.execute(
                "INSERT OR IGNORE INTO models (model_hash, format, name, data) VALUES (?, ?, ?, ?)",
                (model_hash, fmt, name, sqlite3.Binary(data)),
            )
        )

    def write(self, effects: Iterable[Effect]) -> int:
        """Commit the journal effects among ``effects`` in one transaction;
        returns how many were written. Others are ignored."""
        ops: list[Effect] = [
            e for e in effects if isinstance(e, (JournalRow, JournalRemove, JournalVersions, FlushPoses))
        ]
        if not ops:
            return 0

        def apply(db: sqlite3.Connection) -> None:
            for e in ops:
                if isinstance(e, JournalRow):
                    db.execute(_UPSERT, _row_values(e.row))
                elif isinstance(e, FlushPoses):
                    db.executemany(_POSE, [(*p.position, *p.orientation, v, h) for h, p, v in e.poses])
                elif isinstance(e, JournalRemove):
                    db.execute("DELETE FROM holograms WHERE hologram_id=?", (e.hologram_id,))
                elif isinstance(e, JournalVersions):
                    db.execute(
                        "INSERT OR REPLACE INTO meta (key, value) VALUES ('versions_reserved', ?)", (e.reserved,)
                    )

        self._run(apply)
        return len(ops)

    def _run(self, fn: Callable[[sqlite3.Connection], object]) -> None:
        try:
            in_transaction(self._db, fn)
        except sqlite3.Error as err:
            raise CoordinatorError(f"journal {self.path!r}: write failed: {err}", field="db", cause="journal") from err
        self.commits += 1

    def close(self, remove: bool = False) -> None:
        """Close the journal; ``remove`` deletes its files too (a temporary journal)."""
        with contextlib.suppress(sqlite3.Error):
            self._db.close()
        if remove and self.path != ":memory:":
            for suffix in ("", "-wal", "-shm"):
                with contextlib.suppress(OSError):
                    os.unlink(self.path + suffix)


#: set by ``sarw-edge up`` in its nodes: a directory that lives as long as the
#: device runs (its nodes' restarts included), removed when the device stops
ENV_RUN_DIR = "SARW_RUN_DIR"


def journal_path(db: str, name: str, simulated: bool = False) -> tuple[str, bool]:
    """Where a coordinator journals, and whether to remove the file at a clean
    stop (a temporary file of this process only).

    ``db`` names a file (kept), or is ``""``: a temporary journal in the
    device's run directory (``$SARW_RUN_DIR``, so it outlives a restart of the
    node and goes with the device), or without one a fresh temporary file of
    this process. Under the lockstep driver ``""`` and ``":memory:"`` keep the
    journal in memory; a process refuses ``":memory:"`` (a restart would lose
    the table and the epoch)."""
    if db == ":memory:" or (not db and simulated):
        if not simulated:
            raise ConfigError(
                "db: ':memory:' keeps no journal, so a restart would lose the table and its epoch; "
                "leave db empty for a temporary journal of the device's run, or name a file",
                field="db",
            )
        return ":memory:", False
    if db:
        return db, False
    run_dir = os.environ.get(ENV_RUN_DIR, "")
    if run_dir and Path(run_dir).is_dir():
        return str(Path(run_dir) / f"{name}.journal.sqlite"), False
    fd, path = tempfile.mkstemp(prefix=f"sarw-{name}-", suffix=".journal.sqlite")
    os.close(fd)
    os.unlink(path)  # sqlite makes it (an empty file would do too; WAL needs the directory)
    return path, True
