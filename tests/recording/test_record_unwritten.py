"""The record node's queue between receiving and writing, on the in-memory
bus with a wall clock (as a node process runs it): frames wait in order and
are written in ticks, a frame past ``queue_mb`` is counted, never lost
silently, and the count is in the file's end record, which ``sarw-edge
record info`` shows."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from mcap.writer import Writer

from sarw_edge.bus.memory import MemoryNetwork
from sarw_edge.cli import main
from sarw_edge.kinds.record import RecordNode
from sarw_edge.protocol.codec import encode
from sarw_edge.protocol.frames import Header as H
from sarw_edge.protocol.frames import HeadPose, Pose
from sarw_edge.recording.reader import Recording
from sarw_edge.recording.writer import END_METADATA_NAME
from sarw_edge.runtime.node_proc import NodeSpecArgs, build_node


def _record_node(out: Path, net: MemoryNetwork, queue_mb: float) -> RecordNode:
    params = {"output": str(out), "queue_mb": queue_mb, "derived": False, "snapshot_s": 0}
    node = build_node(NodeSpecArgs("record", "rec", "t", "dev", params), net.endpoint("t", "rec"))
    assert isinstance(node, RecordNode)
    node.open()
    node.serve_inbox()  # its own presence
    node.step(time.monotonic())
    return node


def test_a_frame_past_the_queue_is_counted_in_the_file_and_record_info_shows_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    net = MemoryNetwork()
    out = tmp_path / "q.mcap"
    node = _record_node(out, net, queue_mb=0.004)
    pub = net.endpoint("t", "pub")
    small = [encode(HeadPose(H(1.0, "map", "d/n", i), "h1", Pose())) for i in (1, 2, 3)]
    big = encode(HeadPose(H(1.0, "map", "d/n", 9), "h1" + "x" * 5000, Pose()))
    for data in (small[0], small[1], big, small[2]):  # all before the node writes: the big one does not fit
        pub.publish_bytes("sarw/t/human/h1/head", data)
    node.serve_inbox()
    assert node.health_counters()["queued"] == 3 and node.recorder.sink.stats.frames == 1
    node.step(time.monotonic())
    assert node.health_counters()["queued"] == 0 and node.health_counters()["unwritten"] == 1
    pub.publish_bytes("sarw/t/human/h1/head", small[0])  # queued, written on stop
    node.serve_inbox()
    node.close()

    rec = Recording(out)
    heads = [m.data for m in rec.messages(roles=("frame",)) if m.topic.endswith("/head")]
    assert heads == [small[0], small[1], small[2], small[0]]  # in the order they came
    assert rec.unwritten == {"queue_full": 1} and rec.clean
    assert main(["record", "info", str(out)]) == 0
    assert "not written: 1 frame(s) (queue_full 1)" in capsys.readouterr().out
    assert main(["record", "info", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["unwritten"] == {"queue_full": 1}


def test_a_file_without_an_end_record_cannot_say_and_a_bad_one_is_damage(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for name, end in (("none", None), ("bad", {"unwritten": "many"})):
        path = tmp_path / f"{name}.mcap"
        with path.open("wb") as f:
            w = Writer(f)
            w.start(profile="sarw", library="test")
            if end is not None:
                w.add_metadata(END_METADATA_NAME, end)
            w.finish()
        info = Recording(path).info()
        assert info.unwritten is None
        code = main(["record", "info", str(path)])
        out = capsys.readouterr()
        assert "not written: unknown" in out.out
        if end is None:
            assert code == 0
        else:
            assert code == 1 and "holds values that are not frame counts" in out.err
