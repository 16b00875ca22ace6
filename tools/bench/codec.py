"""Benchmarks of the wire protocol. One JSON object per line.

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
  publishes back), the handlers run as a node process runs them (inline on
  zenoh's thread when the node is idle). Baseline: raw zenoh sessions (the
  bus's own sessions, the same direct callbacks) bouncing the same bytes,
  nothing decoded. ``queued_p99_us``: the same through sessions whose every
  sample waits for the node's thread (the queued receive path).
  ``msgpack_p99_us``: raw zenoh with the least a user of it must do to read
  a field, ``msgpack.unpackb`` on receipt and ``packb`` to answer, nothing
  checked and no typed frame: how much of the gap to raw is decoding at all.

Times are the best of several repeats (``timeit`` style) for the codec
figures and percentiles over all round trips for the bus; the ways are
measured in the same run, interleaved round by round, on the same machine.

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
from typing import Any

import msgpack
import numpy as np

from sarw_edge.bus.zenoh_bus import ZenohSettings, _direct, open_bus
from sarw_edge.protocol import decode, encode, keys, to_plain
from sarw_edge.protocol.frames import Frame, Header, PointCloud, Pose, RobotPose

PING = keys.key("ping", "robot.pose", robot_id="bot1")
PONG = keys.key("pong", "robot.pose", robot_id="bot1")
PING_Q = keys.key("pingq", "robot.pose", robot_id="bot1")
PONG_Q = keys.key("pongq", "robot.pose", robot_id="bot1")
RAW_PING = "bench/raw/ping"
RAW_PONG = "bench/raw/pong"
MP_PING = "bench/msgpack/ping"
MP_PONG = "bench/msgpack/pong"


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
    """The other process: bounce frames back through the bus (one session
    handling inline, as a node process does, one queueing every sample for
    its thread, the queued receive path), and raw bytes back through raw zenoh, until
    stdin closes."""
    inline = open_bus("pong", _settings(port, "client"))
    queued = open_bus("pong", _settings(port, "client"))
    try:
        inline.subscribe(PING, lambda key, frame: inline.publish(PONG, frame), RobotPose)
        inline.inbox.inline = True
        queued.subscribe(PING_Q, lambda key, frame: queued.publish(PONG_Q, frame), RobotPose)
        raw_pub = inline.session.declare_publisher(RAW_PONG)
        raw_sub = inline.session.declare_subscriber(RAW_PING, _direct(lambda s: raw_pub.put(s.payload)))
        mp_pub = inline.session.declare_publisher(MP_PONG)
        mp_sub = inline.session.declare_subscriber(
            MP_PING, _direct(lambda s: mp_pub.put(msgpack.packb(msgpack.unpackb(s.payload.to_bytes()))))
        )
        stop = threading.Event()

        def node_thread(bus: Any) -> None:  # each bus's own, as each node process has
            while not stop.is_set():
                bus.inbox.drain(timeout=0.05)

        threads = [threading.Thread(target=node_thread, args=(b,), daemon=True) for b in (inline, queued)]
        for t in threads:
            t.start()
        print("ready", flush=True)
        sys.stdin.read()
        stop.set()
        for t in threads:
            t.join(5)
        raw_sub.undeclare()
        raw_pub.undeclare()
        mp_sub.undeclare()
        mp_pub.undeclare()
    finally:
        queued.close()
        inline.close()


def _percentiles(half_rtts_ns: list[int]) -> tuple[float, float]:
    arr = np.asarray(half_rtts_ns, dtype=np.float64) / 1e3
    return float(np.percentile(arr, 99)), float(np.percentile(arr, 50))


def bench_bus(quick: bool) -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    bus = open_bus("ping", _settings(port, "router"))
    queued = open_bus("ping", _settings(port, "client"))
    proc = subprocess.Popen(
        [sys.executable, __file__, "--role", "responder", "--port", str(port)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == b"ready"
        # inline: the handler runs on zenoh's thread when the node is idle (as
        # in a node process); it wakes the waiting thread as raw zenoh's does
        got = threading.Event()
        bus.subscribe(PONG, lambda key, frame: got.set(), RobotPose)
        bus.inbox.inline = True
        got_q: list[int] = []
        queued.subscribe(PONG_Q, lambda key, frame: got_q.append(frame.header.seq), RobotPose)
        raw_got = threading.Event()
        raw_sub = bus.session.declare_subscriber(RAW_PONG, _direct(lambda s: raw_got.set()))
        raw_pub = bus.session.declare_publisher(RAW_PING)
        mp_got = threading.Event()
        mp_sub = bus.session.declare_subscriber(
            MP_PONG, _direct(lambda s: (msgpack.unpackb(s.payload.to_bytes()), mp_got.set()))
        )
        mp_pub = bus.session.declare_publisher(MP_PING)

        frames = [robot_pose(seq=i + 1) for i in range(4000)]
        payloads = [encode(f) for f in frames]
        plains = [msgpack.unpackb(p) for p in payloads]

        def ours(i: int) -> int:
            t0 = time.perf_counter_ns()
            bus.publish(PING, frames[i])
            if not got.wait(5.0):
                raise RuntimeError("no pong through the bus")
            dt = time.perf_counter_ns() - t0
            got.clear()
            return dt // 2

        def ours_queued(i: int) -> int:
            t0 = time.perf_counter_ns()
            queued.publish(PING_Q, frames[i])
            while not got_q:
                queued.inbox.drain(timeout=1.0)
                if not got_q and time.perf_counter_ns() - t0 > 5e9:
                    raise RuntimeError("no pong through the queued bus")
            dt = time.perf_counter_ns() - t0
            got_q.clear()
            return dt // 2

        def raw(i: int) -> int:
            t0 = time.perf_counter_ns()
            raw_pub.put(payloads[i])
            if not raw_got.wait(5.0):
                raise RuntimeError("no pong through raw zenoh")
            dt = time.perf_counter_ns() - t0
            raw_got.clear()
            return dt // 2

        def raw_msgpack(i: int) -> int:
            t0 = time.perf_counter_ns()
            mp_pub.put(msgpack.packb(plains[i]))
            if not mp_got.wait(5.0):
                raise RuntimeError("no pong through raw zenoh with msgpack")
            dt = time.perf_counter_ns() - t0
            mp_got.clear()
            return dt // 2

        # routes take a moment to exist: ping until all three answer
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            bus.publish(PING, frames[0])
            queued.publish(PING_Q, frames[0])
            raw_pub.put(payloads[0])
            mp_pub.put(payloads[0])
            queued.inbox.drain(timeout=0.1)
            if got.is_set() and got_q and raw_got.is_set() and mp_got.is_set():
                break
        time.sleep(0.2)
        queued.inbox.drain(timeout=0.05)
        got.clear()
        got_q.clear()
        raw_got.clear()
        mp_got.clear()
        n = 1000 if quick else 4000
        ways = {"ours": ours, "queued": ours_queued, "raw": raw, "msgpack": raw_msgpack}
        for i in range(200):  # warm-up
            for way in ways.values():
                way(i)
        took: dict[str, list[int]] = {w: [] for w in ways}
        rng = np.random.default_rng(0)
        for i in range(n):  # interleaved round by round, in a shuffled order: a
            # burst of someone else's work on the machine hits all four alike
            for w in rng.permutation(list(ways)):
                took[str(w)].append(ways[str(w)](i))
        ours_ns, queued_ns, raw_ns = took["ours"], took["queued"], took["raw"]
        raw_sub.undeclare()
        raw_pub.undeclare()
        mp_sub.undeclare()
        mp_pub.undeclare()
        p99, p50 = _percentiles(ours_ns)
        mp99, mp50 = _percentiles(took["msgpack"])
        q99, q50 = _percentiles(queued_ns)
        raw_p99, raw_p50 = _percentiles(raw_ns)
        emit(
            "bus_latency_p99_us",
            p99,
            "us",
            raw_p99,
            median_us=round(p50, 1),
            baseline_median_us=round(raw_p50, 1),
            queued_p99_us=round(q99, 1),
            queued_median_us=round(q50, 1),
            msgpack_p99_us=round(mp99, 1),
            msgpack_median_us=round(mp50, 1),
            samples=len(ours_ns),
            bytes=len(payloads[0]),
            load=round(os.getloadavg()[0], 2),
        )
    finally:
        if proc.stdin is not None:
            proc.stdin.close()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        queued.close()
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
