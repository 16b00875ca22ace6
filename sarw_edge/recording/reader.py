"""Reading recordings, whole or damaged, through the ``mcap`` package.

:class:`Recording` reads a file record by record (the ``mcap`` stream
reader, chunks broken up here so a bad chunk is known by its offset):

* a file closed cleanly has a summary: its schemas and channels are known
  from the start, so even messages after a corrupted chunk resolve;
* a corrupted chunk (bad CRC, bad compression) is skipped and noted in
  :attr:`Recording.damage` with its offset; reading goes on after it;
* a file cut short (a crash, a full disk) ends at its last complete record:
  everything before is read, and the damage says where it stopped.

A finished file says how many frames its recorder received and could not
write (:attr:`Recording.unwritten`, from the ``sarw.recording.end`` record);
a file without that record (cut short) cannot say.

A file that is not MCAP at all raises :class:`~sarw_edge.errors.RecordingError`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from sarw_edge.errors import RecordingError
from sarw_edge.protocol import keys
from sarw_edge.recording.writer import END_METADATA_NAME, METADATA_NAME, ROLE, ROLE_ANSWER, ROLE_DERIVED, ROLE_FRAME

#: no record of ours is near this; a corrupted length field is caught early
RECORD_LIMIT = 1 << 30
BAD_END_RECORD = f"the end record ({END_METADATA_NAME}) holds values that are not frame counts"


@dataclass(frozen=True)
class RecordedMessage:
    topic: str
    schema: str  # "sarw.head_pose", "foxglove.SceneUpdate", or "" (none)
    role: str  # frame | answer | derived
    encoding: str
    log_ns: int
    publish_ns: int
    sequence: int
    data: bytes

    @property
    def frame_schema(self) -> str:
        return self.schema.removeprefix("sarw.")


@dataclass(frozen=True)
class Damage:
    offset: int
    what: str

    def __str__(self) -> str:
        return f"offset {self.offset}: {self.what}"


@dataclass
class ChannelInfo:
    topic: str
    schema: str
    role: str
    encoding: str
    count: int = 0
    bytes: int = 0
    first_ns: int | None = None
    last_ns: int = 0


@dataclass
class Info:
    path: Path
    size: int
    clean: bool
    messages: int = 0
    chunks: int = 0
    compression: set[str] = field(default_factory=set)
    start_ns: int | None = None
    end_ns: int = 0
    channels: dict[tuple[str, str], ChannelInfo] = field(default_factory=dict)
    metadata: dict[str, str] = field(default_factory=dict)
    damage: list[Damage] = field(default_factory=list)
    #: frames received and not written, per cause (None: the file has no end record)
    unwritten: dict[str, int] | None = None

    @property
    def unwritten_total(self) -> int | None:
        return None if self.unwritten is None else sum(self.unwritten.values())

    @property
    def duration_s(self) -> float:
        return 0.0 if self.start_ns is None else (self.end_ns - self.start_ns) / 1e9


def _describe(err: BaseException) -> str:
    name = type(err).__name__
    text = str(err)
    if name == "EndOfFile" or isinstance(err, EOFError):
        return "the file ends inside a record (cut short)"
    return f"{name}: {text}" if text else name


class Recording:
    """One MCAP file. Iterate :meth:`messages` (once or many times); after a
    pass, :attr:`damage` lists what could not be read."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise RecordingError(f"{self.path}: no such file", field="file")
        self.size = self.path.stat().st_size
        self.damage: list[Damage] = []
        self.clean = False
        self.metadata: dict[str, str] = {}
        #: after a pass: frames the recorder received and did not write, per
        #: cause (None: no end record, the file was not finished)
        self.unwritten: dict[str, int] | None = None
        with self._open() as f:
            head = f.read(8)
        if head != b"\x89MCAP0\r\n":
            raise RecordingError(
                f"{self.path}: not an MCAP file (offset 0: expected the MCAP magic, got {head[:8]!r})",
                field="file",
                cause="not_mcap",
                offset=0,
            )
        # schemas and channels of the summary (a clean file), before any chunk
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._load_summary()

    def _open(self) -> IO[bytes]:
        try:
            return open(self.path, "rb")
        except OSError as err:
            raise RecordingError(f"{self.path}: cannot read: {err.strerror}", field="file") from err

    def _load_summary(self) -> None:
        from mcap.reader import SeekingReader

        try:
            with self._open() as f:
                summary = SeekingReader(f, record_size_limit=RECORD_LIMIT).get_summary()
        except Exception:  # no footer, bad summary: a damaged file is scanned instead
            return
        if summary is None:
            return
        self._schemas.update(summary.schemas)
        self._channels.update(summary.channels)

    # ------------------------------------------------------------------ records

    def _records(self) -> Iterator[tuple[int, Any]]:
        """``(offset, record)`` in file order; chunks broken up (a bad one noted
        and skipped); stops at the first record that cannot be read."""
        self.damage = []
        self.clean = False
        with self._open() as f:
            stream = StreamReader(f, emit_chunks=True, record_size_limit=RECORD_LIMIT)
            it = stream.records
            while True:
                offset = f.tell() if f.tell() >= 8 else 8
                try:
                    rec = next(it)
                except StopIteration:
                    return
                except Exception as err:  # hostile bytes: EndOfFile, bad lengths, bad strings
                    if offset >= self.size:
                        what = "the file ends after its last complete record, without a summary (not closed cleanly)"
                    else:
                        what = _describe(err)
                    self.damage.append(Damage(offset, what))
                    return
                if isinstance(rec, Chunk):
                    try:
                        inner = breakup_chunk(rec, validate_crc=True)
                    except Exception as err:
                        self.damage.append(Damage(offset, f"chunk skipped: {_describe(err)}"))
                        continue
                    for r in inner:
                        yield offset, r
                    continue
                if isinstance(rec, Footer):
                    self.clean = True
                yield offset, rec

    def messages(
        self, roles: Iterable[str] | None = None, keyexprs: Iterable[str] | None = None
    ) -> Iterator[RecordedMessage]:
        """Messages in file order (as recorded), of the given roles and with a
        topic in one of ``keyexprs`` (zenoh semantics; all when ``None``)."""
        want_roles = set(roles) if roles is not None else None
        exprs = list(keyexprs) if keyexprs is not None else None
        topic_ok: dict[int, bool] = {}
        for offset, rec in self._records():
            if isinstance(rec, Schema):
                self._schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                self._channels[rec.id] = rec
            elif isinstance(rec, Metadata) and rec.name == METADATA_NAME:
                self.metadata = dict(rec.metadata)
            elif isinstance(rec, Metadata) and rec.name == END_METADATA_NAME:
                self.unwritten = _unwritten(rec.metadata)
                if self.unwritten is None:
                    self.damage.append(Damage(offset, BAD_END_RECORD))
            elif isinstance(rec, Message):
                ch = self._channels.get(rec.channel_id)
                if ch is None:
                    self.damage.append(Damage(offset, f"a message of unknown channel {rec.channel_id} skipped"))
                    continue
                role = ch.metadata.get(ROLE, ROLE_FRAME)
                if want_roles is not None and role not in want_roles:
                    continue
                ok = topic_ok.get(ch.id)
                if ok is None:
                    ok = topic_ok[ch.id] = exprs is None or any(keys.matches(e, ch.topic) for e in exprs)
                if not ok:
                    continue
                sc = self._schemas.get(ch.schema_id)
                yield RecordedMessage(
                    ch.topic,
                    sc.name if sc is not None else "",
                    role,
                    ch.message_encoding,
                    rec.log_time,
                    rec.publish_time,
                    rec.sequence,
                    rec.data,
                )

    def schema_of(self, name: str) -> Schema | None:
        for s in self._schemas.values():
            if s.name == name:
                return s
        return None

    # ------------------------------------------------------------------ info

    def info(self) -> Info:
        """Counts, times and sizes per channel, from one pass over the file."""
        out = Info(self.path, self.size, False)
        for offset, rec in self._records():
            if isinstance(rec, Schema):
                self._schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                self._channels[rec.id] = rec
            elif isinstance(rec, Metadata) and rec.name == METADATA_NAME:
                out.metadata = dict(rec.metadata)
            elif isinstance(rec, Metadata) and rec.name == END_METADATA_NAME:
                out.unwritten = _unwritten(rec.metadata)
                if out.unwritten is None:
                    self.damage.append(Damage(offset, BAD_END_RECORD))
            elif isinstance(rec, Message):
                ch = self._channels.get(rec.channel_id)
                if ch is None:
                    continue
                sc = self._schemas.get(ch.schema_id)
                ci = out.channels.get((ch.topic, sc.name if sc else ""))
                if ci is None:
                    ci = out.channels[(ch.topic, sc.name if sc else "")] = ChannelInfo(
                        ch.topic, sc.name if sc else "", ch.metadata.get(ROLE, ROLE_FRAME), ch.message_encoding
                    )
                ci.count += 1
                ci.bytes += len(rec.data)
                ci.first_ns = rec.log_time if ci.first_ns is None else min(ci.first_ns, rec.log_time)
                ci.last_ns = max(ci.last_ns, rec.log_time)
                out.messages += 1
                out.start_ns = rec.log_time if out.start_ns is None else min(out.start_ns, rec.log_time)
                out.end_ns = max(out.end_ns, rec.log_time)
        with self._open() as f:
            for _offset, rec in _chunks(f):
                out.chunks += 1
                out.compression.add(rec or "none")
        out.clean = self.clean
        out.damage = list(self.damage)
        self.metadata = out.metadata or self.metadata
        self.unwritten = out.unwritten
        return out


def _unwritten(meta: dict[str, str]) -> dict[str, int] | None:
    """The per-cause counts of an end record (``unwritten.<cause>``, causes
    with none left out); None when a value is not a count."""
    out: dict[str, int] = {}
    try:
        total = int(meta.get("unwritten", "0"))
        for k, v in meta.items():
            if k.startswith("unwritten.") and int(v):
                out[k.removeprefix("unwritten.")] = int(v)
    except ValueError:
        return None
    if total < 0 or any(n < 0 for n in out.values()) or total < sum(out.values()):
        return None
    if total > sum(out.values()):  # a total without its causes
        out["unknown"] = total - sum(out.values())
    return out


def _chunks(f: IO[bytes]) -> Iterator[tuple[int, str]]:
    """(offset, compression) of every chunk that can be reached."""
    stream = StreamReader(f, emit_chunks=True, record_size_limit=RECORD_LIMIT)
    try:
        for rec in stream.records:
            if isinstance(rec, Chunk):
                yield f.tell(), rec.compression
    except Exception:
        return


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.1f} GiB"


def format_info(info: Info) -> str:
    """A summary like ``ros2 bag info``."""
    lines = [
        f"file:        {info.path}",
        f"size:        {_size(info.size)}" + ("" if info.clean else "  (not closed cleanly: no summary)"),
        f"duration:    {info.duration_s:.3f} s",
        f"messages:    {info.messages}",
        f"chunks:      {info.chunks} ({', '.join(sorted(info.compression)) or '-'})",
    ]
    if info.metadata:
        meta = ", ".join(f"{k}={v}" for k, v in sorted(info.metadata.items()))
        lines.append(f"recording:   {meta}")
    rows = sorted(info.channels.values(), key=lambda c: (c.role != ROLE_FRAME, c.role, c.topic, c.schema))
    by_role = {ROLE_FRAME: "frames", ROLE_ANSWER: "query answers", ROLE_DERIVED: "derived (Foxglove)"}
    dur = max(info.duration_s, 1e-9)
    for role in (ROLE_FRAME, ROLE_ANSWER, ROLE_DERIVED):
        chans = [c for c in rows if c.role == role]
        if not chans:
            continue
        lines.append(f"{by_role[role]}: {len(chans)} channel(s), {sum(c.count for c in chans)} message(s)")
        width = max(len(c.topic) for c in chans)
        for c in chans:
            rate = f"{c.count / dur:8.2f} Hz" if role != ROLE_ANSWER else " " * 11
            lines.append(
                f"  {c.topic:<{width}}  {c.count:>7}  {rate}  {_size(c.bytes):>10}  {c.schema or '(no schema)'}"
            )
    lines.insert(5, f"not written: {_unwritten_line(info)}")
    for d in info.damage:
        lines.append(f"damage:      {d}")
    return "\n".join(lines)


def _unwritten_line(info: Info) -> str:
    """How many frames the recorder received and could not write."""
    if info.unwritten is None:
        return "unknown (the file has no end record: a recorder that did not finish it)"
    causes = ", ".join(f"{c} {n}" for c, n in sorted(info.unwritten.items()))
    return f"{info.unwritten_total} frame(s)" + (f" ({causes})" if causes else "")
