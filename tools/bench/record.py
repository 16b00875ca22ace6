"""Recording, replay and the live view, measured (one JSON object per line).

* ``record_frames_per_s`` / ``record_mb_per_s``: ``sarw-edge record`` on a
  live game (the compact scenario over real processes, augmented clouds and
  images on, the view off) for ``--seconds``; the baseline is what the
  workspace offered in the same run, counted by a plain subscriber (ratio 1.0:
  nothing lost; ``lost`` counts frames the subscriber saw that the file lacks).
  ``record_cpu_us_per_frame``: the recorder process's CPU time per frame, with
  the derived Foxglove channels and without (``--no-derived``) in the same run.
* ``replay_timing_p99_ms``: the recording replayed at rate 1 into a fresh
  router; how late each frame reaches a subscriber against its recorded
  schedule (the offset all frames share taken out), p99 and p50.
* ``view_latency_p99_ms``: a hologram's new state published on the bus until
  a Foxglove WebSocket client has the transform (``/tf/holograms``) at the new
  position, through a ``view`` node process.

Usage: ``.venv/bin/python tools/bench/record.py [--seconds 20] [--moves 200]``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import yaml

from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import encode
from sarw_edge.protocol.frames import Header, HologramState, HologramStates, Pose
from sarw_edge.recording.reader import Recording
from sarw_testkit.foxglove import ViewClient, live_game_device, record_command, replay_command
from sarw_testkit.procs import (
    free_port,
    kill_all,
    listening,
    node_command,
    open_test_bus,
    process_log,
    spawn,
    stop_process,
    wait_for,
    zenoh_router,
)


def emit(
    name: str, value: float, unit: str, baseline: float | None = None, lower_is_better: bool = False, **extra: Any
) -> None:
    """One line; ``ratio`` oriented so that above 1 is better."""
    line: dict[str, Any] = {"name": name, "value": round(value, 4), "unit": unit}
    if baseline is not None:
        line["baseline"] = round(baseline, 4)
        r = (baseline / value if value else None) if lower_is_better else (value / baseline if baseline else None)
        line["ratio"] = round(r, 4) if r is not None else None
    line.update(extra)
    print(json.dumps(line), flush=True)


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / 100.0  # utime + stime, clock ticks


def bench_record(seconds: float, tmp: Path) -> Path:
    port = free_port()
    ws = f"bench{port}"
    dev = tmp / "game.yaml"
    dev.write_text(yaml.safe_dump(live_game_device(port, ws), sort_keys=False))
    up = spawn([sys.executable, "-m", "sarw_edge", "up", str(dev)], "up")
    out, plain = tmp / "game.mcap", tmp / "plain.mcap"
    try:
        assert wait_for(lambda: listening(port), timeout=60), process_log(up)[-2000:]
        with open_test_bus(port, ws) as bus:
            rec = spawn(record_command(ws, port, out), "record")
            rec_plain = spawn(record_command(ws, port, plain, "--no-derived"), "record-plain")
            ready = {f"sarw/{ws}/presence/cli/record": False}
            seen: dict[str, list[bytes]] = {}
            counting = threading.Event()

            def on_sample(key: str, data: bytes, _e: str | None) -> None:
                if key in ready and not counting.is_set():
                    threading.Timer(1.0, counting.set).start()
                elif counting.is_set():
                    seen.setdefault(key, []).append(data)

            sub = bus.subscribe_raw(f"sarw/{ws}/**", on_sample)
            assert wait_for(counting.is_set, timeout=90, drain=bus)
            cpu0 = (_cpu_s(rec.pid), _cpu_s(rec_plain.pid))
            t0 = time.monotonic()
            wait_for(lambda: time.monotonic() - t0 >= seconds, timeout=seconds + 5, drain=bus)
            span = time.monotonic() - t0
            cpu1 = (_cpu_s(rec.pid), _cpu_s(rec_plain.pid))
            sub.undeclare()
            bus.inbox.drain()
            assert stop_process(rec, signal.SIGINT, 30) == 0, process_log(rec)[-2000:]
            assert stop_process(rec_plain, signal.SIGINT, 30) == 0, process_log(rec_plain)[-2000:]
    finally:
        stop_process(up, signal.SIGINT, 30)
        kill_all()
    recorded: dict[str, Counter[bytes]] = {}
    total_frames = 0
    for m in Recording(out).messages(roles=("frame",)):
        recorded.setdefault(m.topic, Counter())[m.data] += 1
        total_frames += 1
    offered = sum(len(v) for v in seen.values())
    offered_mb = sum(len(d) for v in seen.values() for d in v) / 1e6
    lost = sum(sum((Counter(v) - recorded.get(k, Counter())).values()) for k, v in seen.items())
    got = offered - lost
    got_mb = (
        offered_mb
        - sum(len(d) * n for k, v in seen.items() for d, n in (Counter(v) - recorded.get(k, Counter())).items()) / 1e6
    )
    emit("record_frames_per_s", got / span, "frames/s", offered / span, lost=lost, seconds=round(span, 1))
    emit("record_mb_per_s", got_mb / span, "MB/s", offered_mb / span, file_mb=round(out.stat().st_size / 1e6, 2))
    frames_in_window = offered  # both recorders saw the same frames in the window
    emit(
        "record_cpu_us_per_frame",
        (cpu1[0] - cpu0[0]) / max(frames_in_window, 1) * 1e6,
        "us",
        (cpu1[1] - cpu0[1]) / max(frames_in_window, 1) * 1e6,
        lower_is_better=True,
        note="the whole process (idle loop included) per frame; baseline: the same recorder without the derived "
        "Foxglove channels (--no-derived), so 1 - ratio is their share",
        cpu_share=round((cpu1[0] - cpu0[0]) / span, 3),
        total_frames=total_frames,
    )
    return out


def bench_replay(path: Path) -> None:
    rec = Recording(path)
    expected = [(m.topic.split("/", 2)[2], m.log_ns / 1e9) for m in rec.messages(roles=("frame",))]
    expected = [e for e in expected if not e[0].startswith("presence/")]
    port = free_port()
    arrivals: list[tuple[str, float]] = []
    with zenoh_router(port, "fresh"), open_test_bus(port, "fresh") as bus:
        bus.subscribe_raw("sarw/fresh/**", lambda k, _d, _e: arrivals.append((k.split("/", 2)[2], time.monotonic())))
        time.sleep(0.5)
        proc = spawn(replay_command(path, "fresh", port), "replay")
        wait_for(lambda: proc.poll() is not None, timeout=600, drain=bus)
        wait_for(lambda: len(arrivals) >= len(expected), timeout=5, drain=bus)
    n = min(len(arrivals), len(expected))
    offsets = sorted(arrivals[i][1] - expected[i][1] for i in range(n))
    base = offsets[len(offsets) // 2]
    late = sorted(abs(x - base) for x in offsets)
    emit(
        "replay_timing_p99_ms",
        late[int(0.99 * (n - 1))] * 1e3,
        "ms",
        p50_ms=round(late[n // 2] * 1e3, 3),
        frames=n,
        in_order=[k for k, _ in arrivals[:n]] == [k for k, _ in expected[:n]],
        replay_log=process_log(proc).strip().splitlines()[-2:],
    )


def bench_view(moves: int) -> None:
    port, view_port = free_port(), free_port()
    ws = "viewbench"
    lat: list[float] = []
    with zenoh_router(port, ws), open_test_bus(port, ws) as bus:
        view = spawn(node_command("view", "view", port, {"port": view_port}, workspace=ws), "view")
        try:
            assert wait_for(lambda: listening(view_port), timeout=60), process_log(view)[-2000:]
            client = ViewClient(f"ws://127.0.0.1:{view_port}", ("/tf/holograms",))
            th = threading.Thread(target=client.run, daemon=True)
            th.start()
            key = keys.key(ws, "holograms.state")

            def send(i: int) -> None:
                st = HologramState("cube", "ab" * 32, Pose((0.001 * i, 0.0, 0.0)), version=i + 1)
                bus.publish_bytes(key, encode(HologramStates(Header(float(i), "map", "bench/b", i), [st])))

            def has(x: float) -> bool:
                for _t, _topic, m in reversed(client.got[-5:]):
                    for t in m["transforms"]:
                        if abs(t["translation"]["x"] - x) < 1e-9:
                            return True
                return False

            send(0)
            assert wait_for(lambda: has(0.0), timeout=30), (client.error, process_log(view)[-2000:])
            for i in range(1, moves + 1):
                t0 = time.monotonic()
                send(i)
                if wait_for(lambda i=i: has(0.001 * i), timeout=5, interval=0.0005):
                    lat.append(time.monotonic() - t0)
                time.sleep(0.01)
            client.stop.set()
        finally:
            stop_process(view, signal.SIGINT)
    lat.sort()
    emit(
        "view_latency_p99_ms",
        lat[int(0.99 * (len(lat) - 1))] * 1e3,
        "ms",
        p50_ms=round(lat[len(lat) // 2] * 1e3, 3),
        received=f"{len(lat)}/{moves}",
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0, help="how long to record the live game")
    ap.add_argument("--moves", type=int, default=200)
    ns = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        path = bench_record(ns.seconds, Path(d))
        bench_replay(path)
    bench_view(ns.moves)


if __name__ == "__main__":
    main()
