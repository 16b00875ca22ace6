"""One live game over real processes, shared: ``sarw-edge up`` of the compact
game with a ``view`` node in the device file, ``sarw-edge record`` beside it
(stopped with Ctrl-C), a test subscriber counting what it sees, and a
Foxglove WebSocket client (``websockets``, the sdk's subprotocol) subscribed
to the scene. Then a replay of the recording into a fresh workspace.

The test subscriber's window lies inside the recorder's: it counts from a
second after the recorder's presence (its subscription is declared before)
and stops a second before the recorder is stopped. Both are clients of the
game's router, each on a link with its own queue; the router waits for room
on a link longer than Zenoh's default before it drops a frame, so every
frame the test counts reached the recorder's link while it was subscribed."""

from __future__ import annotations

import base64
import json
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsonschema
import pytest
import yaml

from sarw_edge.protocol.sample import decode_sample
from sarw_edge.recording.reader import Recording
from sarw_edge.viewer.schemas import SCHEMAS
from sarw_testkit.foxglove import ViewClient, live_game_device, record_command, replay_command
from sarw_testkit.procs import (
    free_port,
    kill_all,
    listening,
    open_test_bus,
    process_log,
    sarw_edge,
    spawn,
    stop_process,
    wait_for,
    zenoh_router,
)


@dataclass
class LiveGame:
    workspace: str
    path: Path
    seen: dict[str, list[bytes]]
    view: ViewClient
    record_log: str


@pytest.fixture(scope="module")
def live_game(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveGame]:
    tmp = tmp_path_factory.mktemp("live")
    port, view_port = free_port(), free_port()
    ws = f"rec{port}"
    dev = live_game_device(port, ws, view_port)
    # Zenoh's routers drop a frame when a link's queue stays full for 1 ms (congestion control
    # `drop`); on a loaded machine that is a matter of which link's thread ran, so one subscriber
    # gets a frame the other does not. This router waits 100 ms for room instead: a frame the
    # test's subscriber sees reached the recorder's link too.
    drop = "transport/link/tx/queue/congestion_control/drop"
    dev["zenoh"]["cfg"] = [f"{drop}/wait_before_drop:100000", f"{drop}/max_wait_before_drop_fragments:1000000"]
    dev_path = tmp / "game.yaml"
    dev_path.write_text(yaml.safe_dump(dev, sort_keys=False))
    out = tmp / "game.mcap"
    seen: dict[str, list[bytes]] = {}
    counting = threading.Event()
    up = spawn([sys.executable, "-m", "sarw_edge", "up", str(dev_path)], "up")
    view = ViewClient(f"ws://127.0.0.1:{view_port}", ("/scene/holograms", "/tf/holograms"))
    try:
        assert wait_for(lambda: listening(port), timeout=60), process_log(up)[-2000:]
        with open_test_bus(port, ws) as bus:
            rec = spawn(record_command(ws, port, out), "record")
            presence = f"sarw/{ws}/presence/cli/record"

            def on_sample(key: str, data: bytes, _enc: str | None) -> None:
                if key == presence:
                    if not counting.is_set():  # its subscription is declared before its presence
                        threading.Timer(1.0, counting.set).start()
                elif counting.is_set():
                    seen.setdefault(key, []).append(data)

            sub = bus.subscribe_raw(f"sarw/{ws}/**", on_sample)
            assert wait_for(counting.is_set, timeout=90, drain=bus), process_log(rec)[-2000:] + process_log(up)[-2000:]
            thread = threading.Thread(target=view.run, daemon=True)
            thread.start()
            started = time.monotonic()
            # a while of the game, a hologram held by someone as the viewer saw it, a region map
            ok = wait_for(
                lambda: (
                    time.monotonic() - started > 8
                    and bool(view.owners())
                    and any(k.endswith("/vpt/regions") for k in seen)
                ),  # the region map comes at 0.5 Hz
                timeout=120,
                drain=bus,
            )
            assert ok, f"view got {len(view.got)} messages, error {view.error!r}\n" + process_log(up)[-3000:]
            sub.undeclare()
            bus.inbox.drain()
            view.stop.set()
            thread.join(5)
            time.sleep(1.0)  # what the test saw last is on its way to the recorder too
            assert stop_process(rec, signal.SIGINT, timeout=30) == 0, process_log(rec)[-3000:]
            record_log = process_log(rec)
        stop_process(up, signal.SIGINT, timeout=30)  # the game is done: the tests below run without it
        yield LiveGame(ws, out, seen, view, record_log)
    finally:
        view.stop.set()
        stop_process(up, signal.SIGINT, timeout=30)
        kill_all()


def test_the_recording_holds_every_frame_a_subscriber_saw(live_game: LiveGame) -> None:
    rec = Recording(live_game.path)
    recorded: dict[str, Counter[bytes]] = {}
    for m in rec.messages(roles=("frame",)):
        frame = decode_sample(m.topic, m.data)
        assert m.schema == f"sarw.{frame.SCHEMA}" and rec.schema_of(m.schema) is not None
        recorded.setdefault(m.topic, Counter())[m.data] += 1
    assert rec.clean and rec.damage == []  # Ctrl-C wrote the summary
    assert rec.unwritten == {}  # its end record: every frame received was written
    assert "recorded" in live_game.record_log and "error" not in live_game.record_log
    assert "; 0 frames received and not written" in live_game.record_log
    seen = live_game.seen
    assert sum(len(v) for v in seen.values()) > 200
    for key, frames in seen.items():
        missing = Counter(frames) - recorded.get(key, Counter())
        at = [i for i, f in enumerate(frames) if f in missing]
        assert not missing, f"{key}: {sum(missing.values())} of {len(frames)} frames seen but not recorded (at {at})"
    # clouds and images too (the camera is on in the live game)
    assert any(k.endswith("/cloud_aug") for k in seen) and any(k.endswith("/color_aug") for k in seen)
    derived: dict[str, dict[str, Any]] = {}
    for m in rec.messages(roles=("derived",)):
        derived.setdefault(m.topic, json.loads(m.data))
    assert {"/scene/holograms", "/cloud_aug/r1", "/color_aug/r1", "/tf/robots", "/regions/h1"} <= set(derived)
    for topic, schema in (
        ("/cloud_aug/r1", "foxglove.PointCloud"),
        ("/color_aug/r1", "foxglove.RawImage"),
        ("/regions/h1", "foxglove.Grid"),
    ):
        jsonschema.validate(derived[topic], SCHEMAS[schema])
    cloud = derived["/cloud_aug/r1"]
    assert cloud["frame_id"] == "r1/camera" and len(base64.b64decode(cloud["data"])) % cloud["point_stride"] == 0


def test_view_streams_the_holograms_with_their_owners(live_game: LiveGame) -> None:
    v = live_game.view
    topics = {ch["topic"]: ch for ch in v.advertised.values()}
    assert topics["/scene/holograms"]["schemaName"] == "foxglove.SceneUpdate"
    assert topics["/scene/holograms"]["encoding"] == "json"
    assert json.loads(topics["/scene/holograms"]["schema"])["title"] == "foxglove.SceneUpdate"
    scenes = [m for _t, topic, m in v.got if topic == "/scene/holograms"]
    # the first message is the scene as it was when we subscribed: every hologram
    assert {e["id"] for e in scenes[0]["entities"]} == {"apple", "bottle", "cabbage", "tomato"}
    owned = [(e["id"], t["text"]) for m in scenes for e in m["entities"] for t in e["texts"] if "[" in t["text"]]
    assert owned and all(text == f"{hid} [{text.split('[')[1][:-1]}]" for hid, text in owned)
    assert v.owners() <= {"h1", "r1"}
    # the holograms' frames are on offer (what arrives when depends on the game's moves and the machine's load)
    assert "/tf/holograms" in topics


def test_a_replay_into_a_fresh_workspace_delivers_the_same_frames_in_order(live_game: LiveGame) -> None:
    """Rate 3: all frames, in recorded order, none lost (the replay publishes
    with Zenoh's ``block`` congestion control: a loaded machine delays frames,
    it does not drop them), paced by the recorded schedule (a replay as fast
    as possible would arrive in a fraction of it).
    Lateness against the schedule is measured by ``tools/bench/record.py``
    (``replay_timing_p99_ms``), not asserted: a loaded machine delays frames."""
    rate = 3.0
    rec = Recording(live_game.path)
    expected = [
        (m.topic.replace(f"sarw/{live_game.workspace}/", "sarw/fresh/"), m.data, m.log_ns / 1e9)
        for m in rec.messages(roles=("frame",))
        if "/presence/" not in m.topic
    ]
    port = free_port()
    got: list[tuple[str, bytes, float]] = []
    with zenoh_router(port, "fresh"), open_test_bus(port, "fresh") as bus:
        bus.subscribe_raw("sarw/fresh/**", lambda k, d, _e: got.append((k, d, time.monotonic())))
        time.sleep(0.5)
        proc = spawn(replay_command(live_game.path, "fresh", port, "--rate", str(rate)), "replay")
        assert wait_for(lambda: proc.poll() is not None, timeout=120, drain=bus), process_log(proc)[-2000:]
        wait_for(lambda: len(got) >= len(expected), timeout=5, drain=bus)
    assert proc.returncode == 0, process_log(proc)[-2000:]
    assert "skipped 0 invalid" in process_log(proc)
    sent, want = [(k, d) for k, d, _ in got], [(k, d) for k, d, _ in expected]
    first_diff = next((i for i, (a, b) in enumerate(zip(sent, want, strict=False)) if a != b), None)
    assert sent == want, (
        f"{len(sent)} got, {len(want)} expected, first difference at {first_diff}\n" + process_log(proc)[-1000:]
    )
    # paced: the arrivals span at least half the recorded span divided by the rate (a late
    # first frame shortens the span; only a replay that ignores the schedule shrinks it far)
    scheduled = (expected[-1][2] - expected[0][2]) / rate
    arrived = got[-1][2] - got[0][2]
    assert scheduled > 1.0 and arrived >= 0.5 * scheduled, (arrived, scheduled)


def test_record_info_summarises_the_live_recording(live_game: LiveGame) -> None:
    proc = sarw_edge("record", "info", str(live_game.path), "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["clean"] and doc["damage"] == [] and doc["compression"] == ["zstd"] and doc["unwritten"] == {}
    roles = Counter(c["role"] for c in doc["channels"])
    assert roles["frame"] > 20 and roles["answer"] >= 5 and roles["derived"] >= 8
    assert doc["metadata"]["workspace"] == live_game.workspace and doc["metadata"]["clock"] == "wall"
    text = sarw_edge("record", "info", str(live_game.path))
    assert "query answers" in text.stdout and "derived (Foxglove)" in text.stdout
    assert "not written: 0 frame(s)" in text.stdout
