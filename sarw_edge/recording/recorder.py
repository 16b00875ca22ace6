"""What a recording holds, given the frames of a workspace: the frames'
own bytes on their channels, the recorded query answers, and the derived
Foxglove channels the scene view draws (transport-agnostic: the ``record``
node kind feeds it from any bus).

A frame's channel is its key and type: the type is read from the frame's
msgpack header without decoding the rest (clouds and images stay bytes);
only the frames of the streams the scene view draws are decoded, and one
that does not decode is still recorded (as it came: a replay counts and
skips it) and counted as rejected here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import msgpack

from sarw_edge.errors import DecodeError, ProtocolError
from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import encode
from sarw_edge.protocol.frames import REGISTRY, Frame, HologramStates, ModelBlob
from sarw_edge.protocol.sample import decode_sample
from sarw_edge.recording.writer import McapSink
from sarw_edge.sceneview import STREAMS as DRAWN
from sarw_edge.sceneview import Output, SceneView, ViewConfig
from sarw_edge.viewer.render import encode as encode_json
from sarw_edge.viewer.render import render


@dataclass(frozen=True)
class Peek:
    schema: str | None
    stamp: float
    seq: int


def peek_header(data: bytes) -> Peek:
    """The schema, stamp and seq of a frame from its msgpack header alone
    (the encoder writes ``header`` first); ``schema`` None when it has none."""
    u = msgpack.Unpacker(raw=False, max_buffer_size=max(len(data), 1 << 16), strict_map_key=False)
    try:
        u.feed(data)
        for _ in range(min(u.read_map_header(), 64)):
            name = u.unpack()
            if name != "header":
                u.skip()
                continue
            h = u.unpack()
            if type(h) is not dict:
                break
            schema = h.get("schema")
            stamp = h.get("stamp", 0.0)
            seq = h.get("seq", 0)
            return Peek(
                schema if type(schema) is str and schema in REGISTRY else None,
                float(stamp) if type(stamp) in (int, float) else 0.0,
                seq if type(seq) is int and seq >= 0 else 0,
            )
    except Exception:  # not msgpack, not a map: recorded without a schema
        pass
    return Peek(None, 0.0, 0)


def _ns(t: float) -> int:
    return max(0, round(t * 1e9))


class Recorder:
    """Write frames, answers and derived channels into ``sink``. ``draw``:
    also the derived channels. Rejected frames are counted in
    :attr:`rejected` per cause (and recorded all the same)."""

    def __init__(self, sink: McapSink, draw: bool = True, view: ViewConfig | None = None) -> None:
        self.sink = sink
        self.draw = draw
        self.view = SceneView(view)
        self.rejected: dict[str, int] = {}
        self.rejected_total = 0
        self.last_error: ProtocolError | None = None
        #: reply key -> (schema, bytes) of the latest answer of each query
        self.answers: dict[str, tuple[str, bytes, int]] = {}
        sink.on_new_file = self._restate

    def _reject(self, err: ProtocolError) -> None:
        self.rejected[err.cause] = self.rejected.get(err.cause, 0) + 1
        self.rejected_total += 1
        self.last_error = err

    def frame(self, key: str, data: bytes, log_ns: int) -> list[Output]:
        """A published frame's bytes as they came on ``key``; returns what the
        scene view drew of it."""
        p = peek_header(data)
        if p.schema is None:
            self._reject(DecodeError(f"{key}: no frame header", field="header", cause="record:no_header"))
        self.sink.write_frame(key, p.schema, data, log_ns, _ns(p.stamp), p.seq)
        if not self.draw or p.schema is None:
            return []
        try:
            parsed = keys.parse(key)
        except ProtocolError as err:
            self._reject(err)
            return []
        if parsed.stream not in DRAWN:
            return []
        try:
            frame: Frame = decode_sample(key, data)
        except ProtocolError as err:
            self._reject(err)
            return []
        outs = self.view.ingest(parsed, frame)
        self._derive(outs, log_ns)
        return outs

    def answer(self, key: str, frame: Frame, log_ns: int) -> list[Output]:
        """A query's answer (a model's bytes, the coordinator's snapshot)."""
        data = encode(frame)
        self.answers[key] = (frame.SCHEMA, data, log_ns)
        self.sink.write_answer(key, frame.SCHEMA, data, log_ns, _ns(frame.header.stamp))
        if not self.draw:
            return []
        if isinstance(frame, ModelBlob):
            outs = self.view.add_model(frame)
        elif isinstance(frame, HologramStates):
            outs = self.view.ingest(key, frame)
        else:
            outs = []
        self._derive(outs, log_ns)
        return outs

    def _derive(self, outs: list[Output], log_ns: int) -> None:
        for out in outs:
            schema, msg = render(out)
            self.sink.write_derived(out.topic, schema, encode_json(msg), log_ns)

    def _restate(self, sink: McapSink, log_ns: int) -> None:
        """A new split file: the answers and the scene so far, so it stands alone."""
        for key, (schema, data, _t) in sorted(self.answers.items()):
            sink.write_answer(key, schema, data, log_ns)
        if self.draw:
            self._derive(self.view.snapshot(), log_ns)

    def wanted_models(self) -> list[str]:
        return self.view.wanted_models()

    def close(self) -> None:
        self.sink.close()

    def figures(self) -> dict[str, Any]:
        st = self.sink.stats
        return {
            "frames": st.frames,
            "derived": st.derived,
            "answers": st.answers,
            "payload_bytes": st.payload_bytes,
            "bytes_written": st.bytes_written,
            "files": len(st.files),
        }
