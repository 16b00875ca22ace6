"""``record``: every frame of a workspace into an MCAP recording.

Subscribes, undecoded, to ``keys`` (default: everything of the workspace,
``sarw/<ws>/**``: no key list to keep up to date) and writes each frame's own
bytes on the channel of its key and type, with the type's JSON Schema; asks
the queries a node needs at start (the coordinator's snapshot, every
``snapshot_s``, and the bytes of every model a hologram shows) and records
their answers; and, with ``derived``, writes the Foxglove channels the scene
view draws (:mod:`sarw_edge.recording.recorder`). ``sarw-edge record`` runs
this node alone; a device file may start it with the game.

In a device file ``output`` is relative to the device file, and ``sarw-edge
check`` refuses it when its folder does not exist or cannot be written
(:func:`check_output`); run alone (``sarw-edge record -o``) the node makes
the folder.

Receiving never waits for this process. The subscription's samples go into
a queue Zenoh holds (its receiving thread runs no Python and needs no
interpreter lock), a thread of the bus moves them into the node's own queue
(at most ``queue_mb``), and the node's thread writes that queue in ticks,
query answers in the same order. A recorder that stops reading its link,
for as long as it draws a large frame, compresses a chunk or collects its
garbage, lets the link's buffers fill, and the router drops what no longer
fits (Zenoh's default congestion control for publishers is ``drop``), which
a subscriber of the same keys beside it still gets. Live, on stop, the queue
is written out before the file is finished. Under the lockstep driver frames
are written as they come.

What the node received and could not write is counted per cause, never
lost silently: ``queue_full`` (the queue was at ``queue_mb``) and, after a
write failure, that failure's cause. The count is in the node's health
counters (``unwritten``), the file's end record (``sarw-edge record info``:
``not written``) and the summary line of ``sarw-edge record``.

With ``progress`` it prints a line on stderr once a second (frames, bytes,
the busiest streams' rates). When the file system refuses bytes (a full
disk) the node stops recording, keeps the file readable up to its last
chunk, logs why and finishes (``failed`` holds the error).
"""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from sarw_edge.bus.base import Handle
from sarw_edge.errors import ConfigError, RecordingError
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.params import check_output_folder, file_param
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame
from sarw_edge.recording.recorder import Recorder
from sarw_edge.recording.writer import McapSink, WriterOptions

#: samples the transport holds for the node's receiving thread (:meth:`Bus.subscribe_raw`)
RECEIVE_QUEUE = 100_000


def check_output(value: str, p: RecordParams) -> None:
    """The recording's folder exists and can be written (the file itself is
    made, or overwritten, when the node starts)."""
    check_output_folder(value, "output")


@dataclass(frozen=True)
class RecordParams:
    #: the MCAP file (split files get _000, _001, ... before the suffix)
    output: str = file_param("recording.mcap", check_output)
    #: key expressions to record (empty: the whole workspace)
    keys: list[str] = field(default_factory=list)
    #: chunk compression: zstd, lz4 or none
    compression: str = "zstd"
    chunk_kb: int = 1024
    #: finish a chunk at least this often (what a crash may lose), seconds
    flush_s: float = 1.0
    #: start a new file past this size (MB) or this duration (s); 0: never
    split_mb: float = 0.0
    split_s: float = 0.0
    #: also the Foxglove channels (scene, transforms, grids, clouds, images, logs)
    derived: bool = True
    #: ask the coordinator's snapshot this often (0: once at start)
    snapshot_s: float = 5.0
    answer_timeout_s: float = 2.0
    #: print progress on stderr once a second
    progress: bool = False
    #: more text pairs for the file's ``sarw.recording`` metadata (a study's trial, seed, group)
    metadata: dict[str, str] = field(default_factory=dict)
    #: frames received and not yet written wait in memory up to this many MB;
    #: past it a frame is counted (``unwritten``, ``queue_full``), not recorded
    queue_mb: float = 512.0


class RecordNode(Node[RecordParams]):
    KIND = "record"
    Params = RecordParams
    USES = Uses(subscribes=("**",), queries=("coord.snapshot", "model"))

    def start(self) -> None:
        p = self.params
        exprs = p.keys or [keys.workspace_pattern(self.workspace)]
        for e in exprs:
            if not isinstance(e, str) or not e.startswith(f"{keys.ROOT}/"):
                raise ConfigError(f"keys: expected key expressions under {keys.ROOT}/, got {e!r}", field="keys")
        options = WriterOptions(
            compression=p.compression,
            chunk_size=int(p.chunk_kb) * 1024,
            flush_s=p.flush_s,
            split_bytes=int(p.split_mb * 1e6),
            split_s=p.split_s,
        )
        meta = {
            "workspace": self.workspace,
            "keys": " ".join(exprs),
            "clock": "simulated" if self.ctx.simulated else "wall",
            "recorder": self.source,
            **{str(k): str(v) for k, v in p.metadata.items()},
        }
        if not self.ctx.simulated:
            # a file-size limit (RLIMIT_FSIZE) must fail the write, not kill the process
            with contextlib.suppress(ValueError, AttributeError):
                signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        if not p.queue_mb > 0:
            raise ConfigError(f"queue_mb: expected a number > 0, got {p.queue_mb}", field="queue_mb")
        self.recorder = Recorder(McapSink(p.output, options, meta), draw=p.derived)
        self.failed: RecordingError | None = None
        self.finished = False
        self._asked: set[str] = set()
        #: received, not yet written: (key, bytes, log_ns) of a frame, or (key, answer, log_ns)
        self._queue: deque[tuple[str, bytes | Frame, int]] = deque()
        self._queued_bytes = 0
        self._queue_limit = int(p.queue_mb * 1e6)
        #: the most bytes that waited at once
        self.queue_peak = 0
        #: how long a tick writes before the inbox has its turn again (seconds)
        self.write_slice_s = 0.05
        self._raw: list[Handle] = [self.bus.subscribe_raw(e, self._on_sample, RECEIVE_QUEUE) for e in exprs]
        self._next_snapshot = self.clock.now()
        self._window: dict[str, int] = {}
        self._shown = 0.0
        self._t0 = time.monotonic()
        self.tick_hz = 10.0

    def _now_ns(self) -> int:
        return round(self.clock.now() * 1e9)

    def _guarded(self, fn: Any, *args: Any) -> None:
        if self.failed is not None:
            return
        try:
            fn(*args)
        except RecordingError as err:
            self.failed = err
            self.finished = True
            self.log.error("recording stopped: %s", err)
            self._stop_subscriptions()

    def _on_sample(self, key: str, data: bytes, _encoding: str | None) -> None:
        if self.failed is not None:
            self.recorder.sink.unwritten(self.failed.cause)
        elif self.ctx.simulated:  # the lockstep driver: written as it comes, deterministic
            self._write_frame(key, data, self._now_ns())
        elif self._queued_bytes + len(data) > self._queue_limit:
            self.recorder.sink.unwritten("queue_full")
        else:
            self._queue.append((key, data, self._now_ns()))
            self._queued_bytes += len(data)
            self.queue_peak = max(self.queue_peak, self._queued_bytes)
            if len(self._queue) == 1:
                self.tick_soon(self.clock.now())

    def _write_queued(self, slice_s: float) -> None:
        """Write what waits, for ``slice_s`` seconds at most (one item at least)."""
        end = time.monotonic() + slice_s
        while self._queue:
            key, item, log_ns = self._queue.popleft()
            if isinstance(item, bytes):
                self._queued_bytes -= len(item)
                if self.failed is not None:
                    self.recorder.sink.unwritten(self.failed.cause)
                else:  # one item's bug is counted and the rest still written
                    self.guarded("record", key, self._write_frame, key, item, log_ns)
            else:
                self.guarded("answer", key, self._guarded, self.recorder.answer, key, item, log_ns)
            if time.monotonic() >= end:
                break
        if self._queue:  # more after the inbox had its turn
            self.tick_soon(self.clock.now())

    def _write_frame(self, key: str, data: bytes, log_ns: int) -> None:
        st = self.recorder.sink.stats
        written = st.frames
        self._guarded(self._record, key, data, log_ns)
        if st.frames == written and self.failed is not None:  # the write that failed was this frame's
            self.recorder.sink.unwritten(self.failed.cause)

    def _record(self, key: str, data: bytes, log_ns: int) -> None:
        before = self.recorder.rejected_total
        self.recorder.frame(key, data, log_ns)
        if self.recorder.rejected_total != before and self.recorder.last_error is not None:
            self.rejections.record(key, self.recorder.last_error, self.clock.now())
        if self.params.progress:
            with contextlib.suppress(Exception):
                stream = keys.parse(key).stream
                self._window[stream] = self._window.get(stream, 0) + 1
        self._ask_models()

    def _ask_models(self) -> None:
        for h in self.recorder.wanted_models():
            if h not in self._asked:
                self._asked.add(h)
                self.request(self.key("model", model_hash=h), None, self._on_answers, self.params.answer_timeout_s)

    def _on_answers(self, replies: list[tuple[str, Frame]]) -> None:
        for key, frame in replies:
            if self.ctx.simulated:
                self._guarded(self.recorder.answer, key, frame, self._now_ns())
            else:  # after the frames that came before it
                self._queue.append((key, frame, self._now_ns()))
                if len(self._queue) == 1:
                    self.tick_soon(self.clock.now())
        self._guarded(self._ask_models)

    def tick(self, now: float) -> None:
        self._write_queued(self.write_slice_s)
        if self.failed is not None:
            return
        if now >= self._next_snapshot:
            self.request(self.key("coord.snapshot"), None, self._on_answers, self.params.answer_timeout_s)
            self._next_snapshot = now + self.params.snapshot_s if self.params.snapshot_s > 0 else float("inf")
        if self.params.progress:
            wall = time.monotonic()
            if wall - self._shown >= 1.0:
                span = wall - self._shown if self._shown else 1.0
                self._shown = wall
                sys.stderr.write("\r" + self.progress_line(span) + "\x1b[K")
                sys.stderr.flush()
                self._window.clear()

    def progress_line(self, span: float = 1.0) -> str:
        st = self.recorder.sink.stats
        top = sorted(self._window.items(), key=lambda kv: -kv[1])[:4]
        rates = ", ".join(f"{s} {n / span:.0f}/s" for s, n in top)
        return (
            f"recording {time.monotonic() - self._t0:6.1f} s: {st.frames} frames, "
            f"{st.bytes_written / 1e6:.1f} MB in {len(st.files)} file(s), {st.derived} derived"
            + (f" | {rates}" if rates else "")
        )

    def _stop_subscriptions(self) -> None:
        for h in self._raw:
            h.undeclare()
        self._raw = []

    def stop(self) -> None:
        self._stop_subscriptions()
        if self.params.progress:
            sys.stderr.write("\n")
        self._write_queued(math.inf)  # what was received is written before the file is finished
        if self.failed is None:
            try:
                self.recorder.close()
            except RecordingError as err:
                self.failed = err
                self.log.error("recording stopped: %s", err)
        st = self.recorder.sink.stats
        if st.unwritten:
            causes = ", ".join(f"{c} {n}" for c, n in sorted(st.unwritten.items()))
            self.log.warning("%d frames received and not written (%s)", st.unwritten_total, causes)

    def health_counters(self) -> dict[str, float]:
        return {
            **{k: float(v) for k, v in self.recorder.figures().items()},
            "unwritten": float(self.recorder.sink.stats.unwritten_total),
            "queued": float(len(self._queue)),
            "queued_bytes": float(self._queued_bytes),
            "queue_peak_bytes": float(self.queue_peak),
        }


NODE = RecordNode
