"""Benchmarks of the wire protocol (issue 2). One JSON object per line.

* ``codec_pose_roundtrip_us``: ``encode`` + ``decode`` of a RobotPose frame
  (validated, made into the typed frame). Baseline: the same data as a plain
  dict through ``json.dumps`` + ``json.loads``, with no validation and no
  typed object at all (the cheapest JSON way, so a strict baseline).
* ``codec_cloud_roundtrip_ms``: a 512 x 424 point cloud with colours (217,088
  points). Baseline: the naive way, points and colours as msgpack lists of
  numbers (``tolist`` / ``packb`` / ``unpackb`` / ``np.array``). The ``json``
  figure for the same lists is in the line's ``json_lists_ms``.
* ``bus_latency_p99_us``: publish -> receive across two processes through
  :mod:`sarw_edge.bus.zenoh_bus` with a RobotPose frame: half the ping-pong
  round trip (the responder process decodes, validates, re-encodes and
  publishes back). Baseline: raw zenoh sessions (the bus's own sessions, the
  same direct callbacks) bouncing the same bytes, nothing decoded.

Times are the best of several repeats (``timeit`` style) for the codec
figures and percentiles over all round trips for the bus; the two ways are
measured in the same run, alternating, on the same machine.

Run: ``.venv/bin/python tools/bench/codec.py`` (``--only NAME`` for one,
``--quick`` for fewer repeats).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
import timeit
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgpack
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from sarw_edge.bus.zenoh_bus import ZenohSettings, _direct, open_bus
from sarw_edge.protocol import decode, encode, keys, to_plain
from sarw_edge.protocol.frames import Frame, Header, PointCloud, Pose, RobotPose

PING = keys.key("ping", "robot.pose", robot_id="bot1")
PONG = keys.key("pong", "robot.pose", robot_id="bot1")
RAW_PING = "bench/raw/ping"
RAW_PONG = "bench/raw/pong"


def emit(name: str, value: float, unit: str, baseline: float | None = None, **extra: Any) -> None:
    line: dict[str, Any] = {"name": name, "value": round(value, 3), "unit": unit}
    if baseline is not None:
        line["baseline"] = round(baseline, 3)
        # times: baseline over ours, so above 1 is better
        line["ratio"] = round(baseline / value, 3) if value > 0 else None
    line.update(extra)
    print(json.dumps(line), flush=True)


def best_of(fn: Callable[[], object], number: int, repeat: int) -> float:
    """Seconds per call: the best of ``repeat`` means over ``number`` calls."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def robot_pose(seq: int = 7) -> RobotPose:
    return RobotPose(
        header=Header(stamp=1700000000.25, frame_id="map", source="bot1/localiser", seq=seq),
        robot_id="bot1",
        pose=Pose(position=(1.5, -0.25, 0.0), orientation=(0.0, 0.0, 0.6, 0.8)),
        linear=(0.5, 0.0, 0.0),
        angular=(0.0, 0.0, 0.25),
    )


# --------------------------------------------------------------------------- codec


def bench_pose(quick: bool) -> None:
    frame = robot_pose()
    plain = json.loads(json.dumps(to_plain(frame, as_json=True)))  # lists, as a JSON user has them
    ours = lambda: decode(encode(frame))  # noqa: E731
    naive = lambda: json.loads(json.dumps(plain))  # noqa: E731
    assert ours() == frame and naive() == plain
    number, repeat = (5_000, 5) if quick else (20_000, 9)
    t_ours = t_json = float("inf")
    for _ in range(3):  # alternate, keep each side's best
        t_ours = min(t_ours, best_of(ours, number, repeat))
        t_json = min(t_json, best_of(naive, number, repeat))
    emit(
        "codec_pose_roundtrip_us",
        t_ours * 1e6,
        "us",
        t_json * 1e6,
        encode_us=round(best_of(lambda: encode(frame), number, repeat) * 1e6, 3),
        bytes=len(encode(frame)),
        json_bytes=len(json.dumps(plain)),
    )


def bench_cloud(quick: bool) -> None:
    rng = np.random.default_rng(0)
    n = 512 * 424
    points = (rng.random((n, 3)) * 4.0).astype("<f4")
    colors = rng.integers(0, 256, (n, 3), dtype=np.uint8)
    frame = PointCloud(
        header=Header(stamp=1.0, frame_id="bot1/camera", source="bot1/camera", seq=1),
        robot_id="bot1",
        points=points,
        colors=colors,
    )

    def ours() -> Frame:
        return decode(encode(frame))

    def naive_msgpack() -> tuple[Any, Any]:
        data = msgpack.packb({"robot_id": "bot1", "points": points.tolist(), "colors": colors.tolist()})
        obj = msgpack.unpackb(data)
        return np.array(obj["points"], dtype=np.float32), np.array(obj["colors"], dtype=np.uint8)

    def naive_json() -> tuple[Any, Any]:
        text = json.dumps({"robot_id": "bot1", "points": points.tolist(), "colors": colors.tolist()})
        obj = json.loads(text)
        return np.array(obj["points"], dtype=np.float32), np.array(obj["colors"], dtype=np.uint8)

    back = ours()
    assert np.array_equal(back.points, points) and np.array_equal(back.colors, colors)  # type: ignore[attr-defined]
    assert np.array_equal(naive_msgpack()[0], points)
    repeat = 3 if quick else 7
    t_ours = best_of(ours, 5, repeat)
    t_msgpack = best_of(naive_msgpack, 1, 2 if quick else 3)
    t_json = best_of(naive_json, 1, 1 if quick else 2)
    data = encode(frame)
    t_dec = best_of(lambda: decode(data), 5, repeat)
    emit(
        "codec_cloud_roundtrip_ms",
        t_ours * 1e3,
        "ms",
        t_msgpack * 1e3,
        decode_ms=round(t_dec * 1e3, 3),
        json_lists_ms=round(t_json * 1e3, 1),
        points=n,
        bytes=len(data),
    )


# --------------------------------------------------------------------------- bus


def _settings(port: int, mode: str) -> ZenohSettings:
    ep = f"tcp/127.0.0.1:{port}"
    if mode == "router":
        return ZenohSettings(mode="router", listen=(ep,), connect=(), multicast_scouting=False)
    return ZenohSettings(mode="client", connect=(ep,), listen=(), multicast_scouting=False)


def responder(port: int) -> None:
    """The other process: bounce frames back through the bus, and raw bytes back
    through raw zenoh, until stdin closes."""
    bus = open_bus("pong", _settings(port, "client"))
    try:
        bus.subscribe(PING, lambda key, frame: bus.publish(PONG, frame), RobotPose)
        raw_pub = bus.session.declare_publisher(RAW_PONG)
        raw_sub = bus.session.declare_subscriber(RAW_PING, _direct(lambda s: raw_pub.put(s.payload)))
        stop = threading.Event()
        threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
        print("ready", flush=True)
        while not stop.is_set():
            bus.inbox.drain(timeout=0.05)
        raw_sub.undeclare()
        raw_pub.undeclare()
    finally:
        bus.close()


def _percentiles(half_rtts_ns: list[int]) -> tuple[float, float]:
    arr = np.asarray(half_rtts_ns, dtype=np.float64) / 1e3
    return float(np.percentile(arr, 99)), float(np.percentile(arr, 50))


def bench_bus(quick: bool) -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    bus = open_bus("ping", _settings(port, "router"))
    proc = subprocess.Popen(
        [sys.executable, __file__, "--role", "responder", "--port", str(port)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == b"ready"
        got: list[int] = []
        bus.subscribe(PONG, lambda key, frame: got.append(frame.header.seq), RobotPose)
        raw_got = threading.Event()
        raw_sub = bus.session.declare_subscriber(RAW_PONG, _direct(lambda s: raw_got.set()))
        raw_pub = bus.session.declare_publisher(RAW_PING)

        frames = [robot_pose(seq=i + 1) for i in range(4000)]
        payloads = [encode(f) for f in frames]

        def ours(i: int) -> int:
            t0 = time.perf_counter_ns()
            bus.publish(PING, frames[i])
            while not got:
                bus.inbox.drain(timeout=1.0)
                if not got and time.perf_counter_ns() - t0 > 5e9:
                    raise RuntimeError("no pong through the bus")
            dt = time.perf_counter_ns() - t0
            got.clear()
            return dt // 2

        def raw(i: int) -> int:
            t0 = time.perf_counter_ns()
            raw_pub.put(payloads[i])
            if not raw_got.wait(5.0):
                raise RuntimeError("no pong through raw zenoh")
            dt = time.perf_counter_ns() - t0
            raw_got.clear()
            return dt // 2

        # routes take a moment to exist: ping until both answer
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            bus.publish(PING, frames[0])
            raw_pub.put(payloads[0])
            bus.inbox.drain(timeout=0.1)
            if got and raw_got.is_set():
                break
        time.sleep(0.2)
        bus.inbox.drain(timeout=0.05)
        got.clear()
        raw_got.clear()
        rounds, per = (2, 500) if quick else (4, 1000)
        for i in range(200):  # warm-up
            ours(i)
            raw(i)
        ours_ns: list[int] = []
        raw_ns: list[int] = []
        for r in range(rounds):  # alternate blocks, so drift hits both
            ours_ns += [ours(r * per + i) for i in range(per)]
            raw_ns += [raw(r * per + i) for i in range(per)]
        raw_sub.undeclare()
        raw_pub.undeclare()
        p99, p50 = _percentiles(ours_ns)
        raw_p99, raw_p50 = _percentiles(raw_ns)
        emit(
            "bus_latency_p99_us",
            p99,
            "us",
            raw_p99,
            median_us=round(p50, 1),
            baseline_median_us=round(raw_p50, 1),
            samples=len(ours_ns),
            bytes=len(payloads[0]),
        )
    finally:
        if proc.stdin is not None:
            proc.stdin.close()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        bus.close()


BENCHES: dict[str, Callable[[bool], None]] = {
    "codec_pose_roundtrip_us": bench_pose,
    "codec_cloud_roundtrip_ms": bench_cloud,
    "bus_latency_p99_us": bench_bus,
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="wire protocol benchmarks (JSON lines)")
    ap.add_argument("--only", choices=sorted(BENCHES), action="append")
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--role", choices=["responder"], help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.role == "responder":
        responder(args.port)
        return 0
    for name in args.only or list(BENCHES):
        BENCHES[name](args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
