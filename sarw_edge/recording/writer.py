"""Writing recordings: MCAP files through the ``mcap`` package.

A :class:`McapSink` is one recording, maybe split into several files
(``--split-size`` / ``--split-time``: ``run.mcap`` becomes ``run_000.mcap``,
``run_001.mcap``, ...). Channels (``mcap`` wants them registered before their
first message) are registered lazily per file; a new split file starts with
what the sink's ``on_new_file`` hook gives it again (the recorded query
answers and the latest derived scene), so every file replays and draws alone.

Crash safety: a chunk in progress is finished at least every ``flush_s``
seconds, so a process killed mid-recording leaves a file readable up to
its last chunk (without the summary a clean stop writes). The file is
written through :class:`_File`, which knows the offset of the last complete
write: when the file system refuses bytes (full disk, ``RLIMIT_FSIZE``), the
file is cut back to that record boundary and :class:`RecordingError` says so.

What the recorder received and could not write (:meth:`McapSink.unwritten`)
is counted per cause and, when a file is finished, stored in its
``sarw.recording.end`` metadata record (``unwritten`` and
``unwritten.<cause>``, the frames of that file's time): a file with that
record and ``unwritten=0`` holds every frame its recorder received.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mcap.writer import CompressionType, Writer

from sarw_edge.errors import ConfigError, RecordingError
from sarw_edge.recording import jsonschema
from sarw_edge.viewer import schemas as fox_schemas

COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}

#: channel metadata: what a channel carries
ROLE = "sarw.role"
ROLE_FRAME = "frame"  # a published frame, its own msgpack bytes
ROLE_ANSWER = "answer"  # a recorded query answer (model bytes, the coordinator's snapshot)
ROLE_DERIVED = "derived"  # a Foxglove channel drawn by the scene view
PROFILE = "sarw"
METADATA_NAME = "sarw.recording"
#: written when a file is finished: what the recorder received and could not write
END_METADATA_NAME = "sarw.recording.end"


@dataclass(frozen=True)
class WriterOptions:
    compression: str = "zstd"
    chunk_size: int = 1 << 20
    #: finish a chunk at least this often (seconds of log time): what a crash may lose
    flush_s: float = 1.0
    #: start a new file past this many bytes (0: never)
    split_bytes: int = 0
    #: start a new file past this many seconds of log time (0: never)
    split_s: float = 0.0

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            raise ConfigError(
                f"compression: expected one of {sorted(COMPRESSIONS)}, got {self.compression!r}", field="compression"
            )
        if self.chunk_size < 1024:
            raise ConfigError(f"chunk_size: expected at least 1024 bytes, got {self.chunk_size}", field="chunk_size")
        if self.split_bytes < 0 or self.split_s < 0 or self.flush_s <= 0:
            raise ConfigError("split_bytes, split_s: expected >= 0; flush_s: > 0", field="split")


class _File:
    """A binary file that remembers where its last complete write ended and
    turns a refused write into :class:`RecordingError` after cutting the file
    back there (the ``mcap`` writer hands it whole records)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._f = open(path, "wb", buffering=0)  # noqa: SIM115 - closed by close()
        self.good = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        done = 0
        try:
            while done < len(view):
                n = self._f.write(view[done:])
                if not n:
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                done += n
        except OSError as err:
            self._cut()
            raise RecordingError(
                f"{self.path}: the file system refused more bytes ({errno.errorcode.get(err.errno or 0, '?')}: "
                f"{err.strerror}) at {self.good} bytes; the file is cut back there and is readable up to its "
                "last complete chunk",
                field="file",
                cause="disk_full" if err.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT) else "write",
                offset=self.good,
            ) from err
        self.good += done
        return done

    def _cut(self) -> None:
        try:
            self._f.truncate(self.good)
            self._f.seek(self.good)
        except OSError:
            pass

    def tell(self) -> int:
        return self.good

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._f.close()


@dataclass
class FileStats:
    path: Path
    frames: int = 0
    bytes: int = 0
    first_ns: int | None = None
    last_ns: int = 0
    closed_cleanly: bool = False
    #: frames received while this file was the current one and not written, per cause
    unwritten: dict[str, int] = field(default_factory=dict)


@dataclass
class SinkStats:
    frames: int = 0  # raw frames written (all files)
    derived: int = 0  # derived messages written
    answers: int = 0  # recorded query answers
    payload_bytes: int = 0  # bytes of raw frames
    per_key: dict[str, int] = field(default_factory=dict)
    files: list[FileStats] = field(default_factory=list)
    #: frames received and not written (all files), per cause
    unwritten: dict[str, int] = field(default_factory=dict)

    @property
    def bytes_written(self) -> int:
        return sum(f.bytes for f in self.files)

    @property
    def unwritten_total(self) -> int:
        return sum(self.unwritten.values())


class McapSink:
    """One recording. ``metadata`` goes into every file's ``sarw.recording``
    metadata record; ``on_new_file(sink, log_ns)`` runs when a split file
    starts (not for the first one) to write the state a file needs to stand
    alone, stamped ``log_ns`` (the time of the message that split)."""

    def __init__(self, path: str | Path, options: WriterOptions | None = None, metadata: dict[str, str] | None = None):
        self.base = Path(path)
        self.options = options or WriterOptions()
        self.metadata = dict(metadata or {})
        self.stats = SinkStats()
        self.on_new_file: Callable[[McapSink, int], None] | None = None
        self._writer: Writer | None = None
        self._file: _File | None = None
        self._channels: dict[tuple[str, str], int] = {}
        self._schemas: dict[str, int] = {}
        self._last_flush_ns = 0
        self._index = 0
        self.failed: RecordingError | None = None
        if self.base.suffix != ".mcap":
            self.base = (
                self.base.with_suffix(self.base.suffix + ".mcap")
                if self.base.suffix
                else self.base.with_suffix(".mcap")
            )
        try:
            self.base.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ConfigError(f"{self.base.parent}: cannot make the folder: {err.strerror}", field="output") from err

    # ------------------------------------------------------------------ files

    @property
    def split(self) -> bool:
        return bool(self.options.split_bytes or self.options.split_s)

    def _path(self) -> Path:
        if not self.split:
            return self.base
        return self.base.with_name(f"{self.base.stem}_{self._index:03d}.mcap")

    def _open(self) -> Writer:
        path = self._path()
        try:
            self._file = _File(path)
        except OSError as err:
            raise RecordingError(f"{path}: cannot create: {err.strerror}", field="output") from err
        w = Writer(
            self._file,  # type: ignore[arg-type]
            chunk_size=self.options.chunk_size,
            compression=COMPRESSIONS[self.options.compression],
        )
        self._writer = w
        self._channels.clear()
        self._schemas.clear()
        # what was not written before the first file opened belongs to it
        self.stats.files.append(FileStats(path, unwritten={} if self.stats.files else dict(self.stats.unwritten)))
        w.start(profile=PROFILE, library="sarw-edge")
        w.add_metadata(METADATA_NAME, {**self.metadata, "file_index": str(self._index)})
        return w

    def _current(self, log_ns: int) -> Writer:
        w = self._writer
        if w is None:
            w = self._open()
            return w
        st = self.stats.files[-1]
        o = self.options
        over_size = o.split_bytes and self._file is not None and self._file.good >= o.split_bytes
        over_time = o.split_s and st.first_ns is not None and log_ns - st.first_ns >= o.split_s * 1e9
        if over_size or over_time:
            self._finish_file()
            self._index += 1
            w = self._open()
            if self.on_new_file is not None:
                self.on_new_file(self, log_ns)
        return w

    def _finish_file(self) -> None:
        w, f = self._writer, self._file
        self._writer = None
        if w is None or f is None:
            return
        try:
            lost = self.stats.files[-1].unwritten
            w.add_metadata(
                END_METADATA_NAME,
                {"unwritten": str(sum(lost.values())), **{f"unwritten.{c}": str(n) for c, n in sorted(lost.items())}},
            )
            w.finish()  # type: ignore[no-untyped-call]
            self.stats.files[-1].closed_cleanly = True
        finally:
            self.stats.files[-1].bytes = f.good
            f.close()
            self._file = None

    # ------------------------------------------------------------------ writing

    def _channel(self, w: Writer, topic: str, schema: str, encoding: str, role: str) -> int:
        ck = (topic, schema)
        cid = self._channels.get(ck)
        if cid is not None:
            return cid
        sid = self._schemas.get(schema)
        if sid is None:
            if not schema:
                sid = 0
            elif role == ROLE_DERIVED:
                sid = w.register_schema(schema, fox_schemas.SCHEMA_ENCODING, fox_schemas.schema_bytes(schema))
            else:
                frame_schema = schema.removeprefix("sarw.")
                sid = w.register_schema(schema, jsonschema.SCHEMA_ENCODING, jsonschema.frame_schema_bytes(frame_schema))
            self._schemas[schema] = sid
        cid = w.register_channel(topic, encoding, sid, {ROLE: role})
        self._channels[ck] = cid
        return cid

    def _write(
        self, topic: str, schema: str, encoding: str, role: str, data: bytes, log_ns: int, publish_ns: int, seq: int
    ) -> None:
        if self.failed is not None:
            raise self.failed
        try:
            w = self._current(log_ns)
            cid = self._channel(w, topic, schema, encoding, role)
            w.add_message(cid, log_ns, data, max(0, publish_ns), seq & 0xFFFFFFFF)
            st = self.stats.files[-1]
            if st.first_ns is None:
                st.first_ns = log_ns
            st.last_ns = max(st.last_ns, log_ns)
            st.frames += 1
            if log_ns - self._last_flush_ns >= self.options.flush_s * 1e9:
                w.flush()  # type: ignore[no-untyped-call]  # finish the chunk: a crash loses at most flush_s
                self._last_flush_ns = log_ns
            if self._file is not None:
                st.bytes = self._file.good
        except RecordingError as err:
            self.failed = err
            self._abandon()
            raise

    def write_frame(
        self, key: str, frame_schema: str | None, data: bytes, log_ns: int, publish_ns: int = 0, seq: int = 0
    ) -> None:
        """A published frame's bytes on the channel of ``key`` and its type
        (no schema when its header did not say one: replay rejects it)."""
        schema = jsonschema.schema_name(frame_schema) if frame_schema else ""
        self._write(key, schema, jsonschema.MESSAGE_ENCODING, ROLE_FRAME, data, log_ns, publish_ns, seq)
        self.stats.frames += 1
        self.stats.payload_bytes += len(data)
        self.stats.per_key[key] = self.stats.per_key.get(key, 0) + 1

    def write_answer(self, key: str, frame_schema: str, data: bytes, log_ns: int, publish_ns: int = 0) -> None:
        """A query's answer (reply key and bytes), served again by replay."""
        self._write(
            key,
            jsonschema.schema_name(frame_schema),
            jsonschema.MESSAGE_ENCODING,
            ROLE_ANSWER,
            data,
            log_ns,
            publish_ns,
            0,
        )
        self.stats.answers += 1

    def write_derived(self, topic: str, schema: str, data: bytes, log_ns: int) -> None:
        """A Foxglove JSON message (schema: a well-known name, ``foxglove.SceneUpdate``)."""
        self._write(topic, schema, fox_schemas.MESSAGE_ENCODING, ROLE_DERIVED, data, log_ns, log_ns, 0)
        self.stats.derived += 1

    def unwritten(self, cause: str, n: int = 1) -> None:
        """Count ``n`` frames received and not written (``queue_full``, or the
        cause of the write failure that stopped the recording): the current
        file's end record says so."""
        self.stats.unwritten[cause] = self.stats.unwritten.get(cause, 0) + n
        if self.stats.files:
            lost = self.stats.files[-1].unwritten
            lost[cause] = lost.get(cause, 0) + n

    def close(self) -> None:
        """Finish the current file (chunk, indexes, summary, footer)."""
        if self.failed is not None:
            return
        try:
            if self._writer is None and not self.stats.files and self.stats.unwritten:
                self._open()  # nothing written, frames lost: the file says so
            self._finish_file()
        except RecordingError as err:
            self.failed = err
            raise

    def _abandon(self) -> None:
        """After a refused write: the file stays as cut back, without a summary."""
        if self._file is not None:
            self.stats.files[-1].bytes = self._file.good
            self._file.close()
        self._file = None
        self._writer = None

    @property
    def paths(self) -> list[Path]:
        return [f.path for f in self.stats.files]
