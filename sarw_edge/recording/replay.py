"""Replaying recordings onto a workspace, live or under the lockstep driver.

A :class:`Player` reads one or more recordings (split files in order): the
recorded frames to publish, and the recorded query answers it serves while
it plays (a node started against a replay finds the models and the
coordinator's snapshot it asks for). Every frame is checked as a node would
check it (:func:`~sarw_edge.protocol.sample.decode_sample`); one that fails
is counted per cause and skipped, and its bytes are never sent. A frame that
passes goes out as its recorded bytes.

Timing: each frame at its recorded time (the time the recorder received it)
divided by ``rate`` from the start of the replay; ``rate = 0`` sends as fast
as the loop goes. ``loop`` starts over at the end.

Two drivers: :func:`play_live` on any bus with a wall clock (``sarw-edge
replay``), and :class:`LockstepReplay`, which schedules the frames as the
lockstep driver's timers at their recorded times (a recording of a lockstep
run is in simulated seconds), so a node fed a replay is deterministic. Frames
of ``exclude`` keys are the outputs of the nodes under test, which make them
again: a frame recorded after such an output at the same instant is sent
just after that instant's ticks, as it came after the output then.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sarw_edge.bus.base import Bus, Replies
from sarw_edge.errors import ConfigError, ProtocolError, RecordingError
from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import encoding_for
from sarw_edge.protocol.frames import Frame, Header, HologramState, HologramStates
from sarw_edge.protocol.sample import decode_sample
from sarw_edge.recording.reader import Damage, RecordedMessage, Recording
from sarw_edge.recording.writer import ROLE_ANSWER, ROLE_FRAME

log = logging.getLogger("sarw_edge.replay")

#: streams a replay does not send by default: who is alive is not data
DEFAULT_EXCLUDE_STREAMS = ("presence", "live")
#: how long after an instant a frame recorded after an excluded output goes (lockstep)
AFTER_S = 1e-6


@dataclass(frozen=True)
class ReplayOptions:
    rate: float = 1.0
    loop: bool = False
    #: key expressions to send (empty: all)
    keys: tuple[str, ...] = ()
    #: key expressions not to send (besides presence, unless ``presence``)
    exclude: tuple[str, ...] = ()
    presence: bool = False
    #: replay into this workspace (keys renamed; empty: the recorded one)
    workspace: str = ""

    def __post_init__(self) -> None:
        if not self.rate >= 0:
            raise ConfigError(f"--rate: expected a number >= 0 (0: as fast as possible), got {self.rate}", field="rate")
        if self.workspace:
            keys.check_id(self.workspace, "workspace")


@dataclass
class ReplayStats:
    sent: int = 0
    skipped: dict[str, int] = field(default_factory=dict)  # cause -> frames
    answered: int = 0
    loops: int = 0
    lateness_s: list[float] = field(default_factory=list)
    damage: list[tuple[Path, Damage]] = field(default_factory=list)


@dataclass(frozen=True)
class Item:
    key: str
    data: bytes
    encoding: str
    log_s: float  # recorded time, seconds
    excluded: bool
    frame: Frame | None  # decoded (None when excluded)


class Player:
    """The frames and answers of ``files`` (in that order)."""

    def __init__(self, files: list[str | Path], options: ReplayOptions | None = None) -> None:
        if not files:
            raise ConfigError("replay: expected at least one recording", field="file")
        self.options = options or ReplayOptions()
        self.recordings = [Recording(f) for f in files]
        self.stats = ReplayStats()
        self.models: dict[str, bytes] = {}  # reply key -> bytes
        self.snapshots: list[tuple[float, HologramStates]] = []
        self.workspace = ""
        self.first_s: float | None = None
        self.last_s = 0.0
        self.frames = 0
        self._warned: set[str] = set()
        self._table: dict[str, HologramState] = {}
        self._epoch = 0  # the coordinator incarnation the table is from
        self._snap_i = -1
        self._scan()

    # ------------------------------------------------------------------ the first pass: answers and extent

    def _scan(self) -> None:
        for rec in self.recordings:
            for m in rec.messages(roles=(ROLE_ANSWER, ROLE_FRAME)):
                t = m.log_ns / 1e9
                if m.role == ROLE_ANSWER:
                    self._answer(m, t)
                    continue
                if self._wanted(m.topic) is None:
                    continue
                self.frames += 1
                self.first_s = t if self.first_s is None else min(self.first_s, t)
                self.last_s = max(self.last_s, t)
            if not self.workspace:
                self.workspace = rec.metadata.get("workspace", "")
            for d in rec.damage:
                self.stats.damage.append((rec.path, d))
        if not self.workspace:
            for rec in self.recordings:
                for m in rec.messages(roles=(ROLE_FRAME,)):
                    self.workspace = keys.parse(m.topic).workspace if m.topic.startswith("sarw/") else ""
                    break
                if self.workspace:
                    break
        self.snapshots.sort(key=lambda x: x[0])

    def _answer(self, m: RecordedMessage, t: float) -> None:
        try:
            frame: Frame = decode_sample(m.topic, m.data)
        except ProtocolError as err:
            self._skip(m.topic, err)
            return
        if isinstance(frame, HologramStates) and frame.snapshot:
            self.snapshots.append((t, frame))
        else:
            self.models[m.topic] = m.data

    @property
    def target_workspace(self) -> str:
        return self.options.workspace or self.workspace

    def _out(self, key: str) -> str:
        """A recorded key in the workspace replayed into."""
        to = self.options.workspace
        if not to or to == self.workspace:
            return key
        return f"{keys.ROOT}/{to}/" + key.split("/", 2)[2]

    def _in(self, key: str) -> str:
        """A key of the workspace replayed into, in the recording's."""
        to = self.options.workspace
        if not to or to == self.workspace or not key.startswith(f"{keys.ROOT}/{to}/"):
            return key
        return f"{keys.ROOT}/{self.workspace}/" + key.split("/", 2)[2]

    @property
    def duration_s(self) -> float:
        return 0.0 if self.first_s is None else self.last_s - self.first_s

    def _wanted(self, key: str) -> bool | None:
        """True: send; False: excluded (a node under test makes it); None: not in ``keys``."""
        o = self.options
        if o.keys and not any(keys.matches(e, key) for e in o.keys):
            return None
        if any(keys.matches(e, key) for e in o.exclude):
            return False
        if not o.presence:
            try:
                if keys.parse(key).stream in DEFAULT_EXCLUDE_STREAMS:
                    return None
            except ProtocolError:
                pass
        return True

    def _skip(self, key: str, err: ProtocolError) -> None:
        self.stats.skipped[err.cause] = self.stats.skipped.get(err.cause, 0) + 1
        if err.cause not in self._warned:
            self._warned.add(err.cause)
            log.warning("skipped a recorded frame on %s [%s]: %s", key, err.cause, err)

    # ------------------------------------------------------------------ the play pass

    def items(self) -> Iterator[Item]:
        """Every frame to send (and the excluded ones, marked), checked, in
        recorded order; again and again with ``loop``."""
        while True:
            self.stats.damage = []
            for rec in self.recordings:
                for m in rec.messages(roles=(ROLE_FRAME,)):
                    want = self._wanted(m.topic)
                    if want is None:
                        continue
                    t = m.log_ns / 1e9
                    if not want:
                        yield Item(self._out(m.topic), m.data, "", t, True, None)
                        continue
                    try:
                        frame: Frame = decode_sample(m.topic, m.data)
                    except ProtocolError as err:
                        self._skip(m.topic, err)
                        continue
                    yield Item(self._out(m.topic), m.data, encoding_for(frame), t, False, frame)
                for d in rec.damage:
                    self.stats.damage.append((rec.path, d))
            if not self.options.loop or self.frames == 0:
                return
            self.stats.loops += 1
            self._table.clear()
            self._epoch = 0
            self._snap_i = -1

    def sent(self, item: Item) -> None:
        """Account for a sent frame (the snapshot answer follows the table)."""
        self.stats.sent += 1
        self._advance_snapshot(item.log_s)
        if isinstance(item.frame, HologramStates):
            self._apply(item.frame)

    def _apply(self, f: HologramStates) -> None:
        """Merge states by ``(epoch, version)`` (a recorded snapshot too: frames
        sent since it was taken may be newer); a recording that spans a
        restart of the coordinator holds a newer epoch's lower counters."""
        if f.epoch < self._epoch:
            return
        new_epoch = f.epoch > self._epoch
        if new_epoch:
            self._epoch = f.epoch
            if f.snapshot:  # the new incarnation's table replaces the old one's
                self._table.clear()
        for s in f.states:
            old = self._table.get(s.hologram_id)
            if old is not None and s.version < old.version and not new_epoch:
                continue
            if s.removed:
                self._table.pop(s.hologram_id, None)
            else:
                self._table[s.hologram_id] = s

    def _advance_snapshot(self, t: float) -> None:
        """Take in the recorded snapshots due by ``t`` (recorded seconds); the
        first one at any time (a node asks before the recorder did)."""
        if self._snap_i < 0 and self.snapshots:
            self._snap_i = 0
            self._apply(self.snapshots[0][1])
        while self._snap_i + 1 < len(self.snapshots) and self.snapshots[self._snap_i + 1][0] <= t:
            self._snap_i += 1
            self._apply(self.snapshots[self._snap_i][1])

    def answer(self, key: str, position_s: float) -> Replies:
        """The replies to a query on ``key`` at recorded time ``position_s``."""
        key = self._in(key)
        out: Replies = []
        snap_key = keys.key(self.workspace, "coord.snapshot") if self.workspace else ""
        if snap_key and keys.matches(key, snap_key) and self.snapshots:
            self._advance_snapshot(position_s)
            states = [s for _, s in sorted(self._table.items())]
            out.append(
                (
                    snap_key,
                    HologramStates(
                        Header(stamp=position_s, frame_id="map", source="replay"), states, True, epoch=self._epoch
                    ),
                )
            )
        for k, data in self.models.items():
            if keys.matches(key, k) or keys.matches(k, key):
                try:
                    out.append((k, decode_sample(k, data)))
                except ProtocolError:
                    continue
        self.stats.answered += len(out)
        return out

    def answer_keys(self) -> list[str]:
        """The key expressions a replay declares queryables on."""
        ws = self.target_workspace
        if not ws:
            return []
        out = [keys.pattern(ws, "model")] if self.models else []
        if self.snapshots:
            out.append(keys.key(ws, "coord.snapshot"))
        return out


# --------------------------------------------------------------------------- live


def progress_bar(done_s: float, total_s: float, sent: int, width: int = 30) -> str:
    frac = 1.0 if total_s <= 0 else min(1.0, max(0.0, done_s / total_s))
    k = round(width * frac)
    return f"\r[{'#' * k}{'.' * (width - k)}] {frac * 100:5.1f}% {done_s:7.1f}/{total_s:.1f} s {sent} frames"


def play_live(
    bus: Bus,
    player: Player,
    stop: threading.Event,
    progress: Callable[[str], None] | None = None,
) -> ReplayStats:
    """Send ``player``'s frames on ``bus`` with their recorded timing and answer
    the recorded queries, until the end (or ``stop``)."""
    handles = [
        bus.declare_queryable(kx, lambda key, _payload: player.answer(key, _position(player, t0, first)))
        for kx in player.answer_keys()
    ]
    rate = player.options.rate
    first = player.first_s or 0.0
    t0 = time.monotonic()
    shown = 0.0
    loop_base = 0.0
    prev_s = first
    try:
        for item in player.items():
            if stop.is_set():
                break
            if item.excluded:
                continue
            if item.log_s < prev_s:  # a new loop
                loop_base += prev_s - first
            prev_s = item.log_s
            if rate > 0:
                due = t0 + (loop_base + item.log_s - first) / rate
                while True:
                    wait = due - time.monotonic()
                    if wait <= 0 or stop.is_set():
                        break
                    bus.inbox.drain(timeout=min(wait, 0.05))
                player.stats.lateness_s.append(time.monotonic() - due)
            else:
                bus.inbox.drain()
            bus.publish_bytes(item.key, item.data, item.encoding)
            player.sent(item)
            if progress is not None and time.monotonic() - shown >= 0.2:
                shown = time.monotonic()
                progress(progress_bar(item.log_s - first, player.duration_s, player.stats.sent))
        if progress is not None:
            progress(progress_bar(player.duration_s, player.duration_s, player.stats.sent) + "\n")
        # late queries of nodes that start at the end still get an answer
        end = time.monotonic() + 0.2
        while time.monotonic() < end and not stop.is_set():
            bus.inbox.drain(timeout=0.05)
    finally:
        for h in handles:
            h.undeclare()
    return player.stats


def _position(player: Player, t0: float, first: float) -> float:
    rate = player.options.rate or 1.0
    return first + (time.monotonic() - t0) * rate


# --------------------------------------------------------------------------- lockstep


class LockstepReplay:
    """A replay on a lockstep driver's network: frames as timers at their
    recorded times (plus ``offset_s``). Create it before the nodes under test,
    so their first queries find the recorded answers. Looping is for live
    replays only (simulated time does not go back)."""

    def __init__(self, lockstep: Any, player: Player, offset_s: float = 0.0) -> None:
        self.ls = lockstep
        self.player = player
        self.offset_s = offset_s
        self.bus = lockstep.network.endpoint(lockstep.workspace, "replay")
        self.done = False
        self._position = player.first_s or 0.0
        for kx in player.answer_keys():
            self.bus.declare_queryable(kx, lambda key, _payload: player.answer(key, self._position))
        self._items = player.items()
        self._pending: tuple[float, Item] | None = None
        self._after: float | None = None  # the instant of the last excluded output
        self._advance()
        self._schedule()

    def _advance(self) -> None:
        self._pending = None
        for item in self._items:
            if item.excluded:
                self._after = item.log_s
                continue
            due = item.log_s + self.offset_s
            if self._after is not None and item.log_s == self._after:
                due += AFTER_S  # it came after an output of a node under test, in the same instant
            else:
                self._after = None
            self._pending = (due, item)
            return
        self.done = True

    def _schedule(self) -> None:
        if self._pending is not None:
            self.ls.network.schedule(max(self._pending[0], self.ls.clock.now()), self._fire)

    def _fire(self) -> None:
        now = self.ls.clock.now()
        while self._pending is not None and self._pending[0] <= now + 1e-12:
            item = self._pending[1]
            self._position = item.log_s
            self.bus.publish_bytes(item.key, item.data, item.encoding)
            self.player.sent(item)
            self._advance()
        self._schedule()

    @property
    def end_s(self) -> float:
        return self.player.last_s + self.offset_s + AFTER_S


def check_files(files: list[str]) -> list[Path]:
    out = []
    for f in files:
        p = Path(f)
        if not p.is_file():
            raise RecordingError(f"{p}: no such file", field="file")
        out.append(p)
    return out
