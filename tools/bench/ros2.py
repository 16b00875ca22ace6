"""ROS 2 bridge benchmarks (one JSON object per line).

* ``ros2_bootstrap_ms``: what the ROS wheels' ``.pth`` bootstrapper (it sets
  LD_LIBRARY_PATH and re-executes every interpreter of the venv once) adds to
  ``python -c pass``, against the same start with the bootstrap already done;
* ``ros2_pose_p99_ms``: a peer's PoseStamped at 100 Hz to a sarw subscriber of
  ``robot.pose`` through the bridge, against an rclpy subscriber of the same
  messages in the same run (ratio = direct / bridge);
* ``ros2_cloud_hz``: 217,088-point xyz+rgb clouds in at ``--cloud-hz``,
  augmented (augment-cloud with a hologram in view) and out as PointCloud2,
  the rate received and whether every cloud came, against a plain rclpy relay
  of the same clouds in the same run (ratio = bridge / relay).

DDS stays on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, a domain of
its own); large data over Fast DDS's LARGE_DATA builtin transports.

    .venv/bin/python tools/bench/ros2.py [--poses 1000] [--cloud-hz 30] [--cloud-s 10]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Header, Pose, RobotPose
from sarw_testkit.procs import free_port, node_command, open_test_bus, spawn, stop_process, wait_for, zenoh_router

ROOT = Path(__file__).resolve().parents[2]

PEER = [sys.executable, str(ROOT / "tools" / "bench" / "ros2_peer.py")]
WS = "bench-ros2"


def emit(name: str, value: float, unit: str, **extra: Any) -> None:
    print(json.dumps({"name": name, "value": round(value, 3), "unit": unit, **extra}), flush=True)


def ros_env() -> dict[str, str]:
    return {
        "ROS_DOMAIN_ID": str(random.randint(110, 160))
        if "ROS_DOMAIN_ID" not in os.environ
        else os.environ["ROS_DOMAIN_ID"],
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "FASTDDS_BUILTIN_TRANSPORTS": "LARGE_DATA",
    }


def bench_bootstrap(n: int = 15) -> None:
    def start(env: dict[str, str]) -> float:
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], env=env, check=True)
        return (time.perf_counter() - t) * 1000

    fresh = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    done = {**os.environ, "_ROS_WHEELS_BOOTSTRAP_COMPLETE": "1"}
    a = statistics.median(start(fresh) for _ in range(n))
    b = statistics.median(start(done) for _ in range(n))
    emit(
        "ros2_bootstrap_ms",
        a - b,
        "ms",
        baseline=round(b, 2),
        detail=f"python -c pass: {a:.1f} ms with the re-exec, {b:.1f} ms without",
    )


def p99(xs: list[float]) -> float:
    return float(np.percentile(np.asarray(xs), 99)) if xs else float("nan")


def bench_pose(n: int) -> None:
    port = free_port()
    tmp = tempfile.mkdtemp(prefix="sarw-bench-ros2-")
    os.environ.update(ros_env())
    params = {
        "robot_id": "r1",
        "base": "none",
        "scene_hz": 0.0,
        "topics": {k: "" for k in TOPICS_OFF} | {"pose": "bench/pose"},
    }
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:
        lat: list[float] = []
        bus.subscribe(keys.key(WS, "robot.pose", robot_id="r1"), lambda k, f: lat.append(time.time() - f.header.stamp))
        bridge = spawn(node_command("ros2-bridge", "ros", port, params, WS, mode="peer"), "bridge")
        direct = spawn([*PEER, "sub-pose", "--topic", "bench/pose", "--out", f"{tmp}/direct.txt"], "direct")
        time.sleep(4.0)
        pub = spawn([*PEER, "pub-pose", "--topic", "bench/pose", "--hz", "100", "--n", str(n)], "pub")
        wait_for(lambda: pub.poll() is not None, n / 100 + 30, drain=bus)
        wait_for(lambda: False, 1.0, drain=bus)
        for p in (bridge, direct, pub):
            stop_process(p)
    d = [float(x) for x in Path(f"{tmp}/direct.txt").read_text().split()] if Path(f"{tmp}/direct.txt").exists() else []
    ours, base = p99(lat) * 1000, p99(d) * 1000
    emit(
        "ros2_pose_p99_ms",
        ours,
        "ms",
        baseline=round(base, 3),
        ratio=round(base / ours, 3) if ours else None,
        detail=f"{len(lat)}/{n} through the bridge (p50 {np.median(lat) * 1000:.2f} ms), {len(d)}/{n} direct (p50 {np.median(d) * 1000 if d else float('nan'):.2f} ms)",
    )


TOPICS_OFF = (
    "color",
    "depth",
    "camera_info",
    "cloud",
    "odom",
    "localisation",
    "pose",
    "map",
    "goal",
    "cmd_vel",
    "cloud_aug",
    "image_aug",
    "cloud_labels",
    "holograms",
    "humans",
    "costs",
)


#: lossless needs a reliable subscription (best effort drops fragments of 3.5 MB samples under load)
QOS_RELIABLE = {"sensor": {"reliability": "reliable", "durability": "volatile", "depth": 5}}


def _clouds(path: str) -> tuple[int, list[float]]:
    if not Path(path).exists():
        return 0, []
    rows = [ln.split() for ln in Path(path).read_text().splitlines() if ln.strip()]
    seqs = {r[0] for r in rows}
    return len(seqs), [float(r[1]) for r in rows]


def bench_cloud(hz: float, seconds: float) -> None:
    port = free_port()
    tmp = tempfile.mkdtemp(prefix="sarw-bench-ros2-")
    os.environ.update(ros_env())
    mount = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
    topics = {k: "" for k in TOPICS_OFF} | {"cloud": "bench/cloud_in", "cloud_aug": "bench/cloud_out"}
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:
        health: dict[str, dict[str, float]] = {}
        bus.subscribe(
            keys.pattern(WS, "health"), lambda k, f: health.__setitem__(f.node_id, {**f.counters, **f.rejected})
        )
        procs = [
            spawn(
                node_command(
                    "coordinator",
                    "coord",
                    port,
                    {"holograms": [{"id": "t1", "model": "tomato", "position": [2.0, 0.0, 0.46]}]},
                    WS,
                    mode="peer",
                ),
                "coord",
            ),
            spawn(
                node_command(
                    "augment-cloud",
                    "aug",
                    port,
                    {"robot_id": "r1", "camera_mount": mount, "sample_count": 4096},
                    WS,
                    mode="peer",
                ),
                "aug",
            ),
            spawn(
                node_command(
                    "ros2-bridge",
                    "ros",
                    port,
                    {
                        "robot_id": "r1",
                        "base": "none",
                        "scene_hz": 0.0,
                        "camera_mount": mount,
                        "topics": topics,
                        "qos": QOS_RELIABLE,
                    },
                    WS,
                    mode="peer",
                ),
                "bridge",
            ),
            spawn([*PEER, "relay", "--topic", "bench/cloud_in", "--to", "bench/relay_out"], "relay"),
            spawn([*PEER, "sub-cloud", "--topic", "bench/cloud_out", "--out", f"{tmp}/bridge.txt"], "sub-bridge"),
            spawn([*PEER, "sub-cloud", "--topic", "bench/relay_out", "--out", f"{tmp}/relay.txt"], "sub-relay"),
        ]

        def pose_for(s: float) -> None:
            end = time.time() + s
            while time.time() < end:
                bus.publish(
                    keys.key(WS, "robot.pose", robot_id="r1"), RobotPose(Header(stamp=time.time()), "r1", Pose())
                )
                bus.inbox.drain(timeout=0.02)

        pose_for(6.0)  # discovery, the model, the pose buffer
        pub = spawn(
            [
                *PEER,
                "pub-cloud",
                "--topic",
                "bench/cloud_in",
                "--hz",
                str(hz),
                "--seconds",
                str(seconds),
                "--wait",
                "1",
            ],
            "pub",
        )
        while pub.poll() is None:
            pose_for(0.5)
        pose_for(2.0)
        for p in procs:
            stop_process(p)
    sent = int(hz * seconds)
    got, lat = _clouds(f"{tmp}/bridge.txt")
    rgot, rlat = _clouds(f"{tmp}/relay.txt")
    ours, base = got / seconds, rgot / seconds
    emit(
        "ros2_cloud_hz",
        ours,
        "Hz",
        baseline=round(base, 2),
        ratio=round(ours / base, 3) if base else None,
        detail=f"offered {hz:g} Hz x {seconds:g} s = {sent}; bridge+augment {got}/{sent} (p50 {np.median(lat) * 1000 if lat else float('nan'):.1f} ms, p99 {p99(lat) * 1000:.1f} ms), "
        f"plain relay {rgot}/{sent} (p50 {np.median(rlat) * 1000 if rlat else float('nan'):.1f} ms, p99 {p99(rlat) * 1000:.1f} ms)",
        lossless=got == sent,
    )
    if os.environ.get("SARW_BENCH_VERBOSE"):
        print(json.dumps(health), file=sys.stderr)


def bench_convert(points: int = 217088, n: int = 20) -> None:
    """CPU per cloud in the bridge's own process (no transport): ROS bytes in to a
    sarw frame on the wire and back out as ROS bytes, against what a plain rclpy
    relay does (deserialize, serialize)."""
    from array import array

    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import PointCloud2, PointField

    from sarw_edge.protocol.codec import decode, encode
    from sarw_edge.ros2 import convert

    rec = np.zeros(
        points,
        np.dtype({"names": ["xyz", "rgb"], "formats": [("<f4", (3,)), "<u4"], "offsets": [0, 12], "itemsize": 16}),
    )
    rec["xyz"] = np.random.default_rng(0).uniform(0.5, 4.0, (points, 3))
    fields = [PointField(name=c, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, c in enumerate("xyz")]
    fields.append(PointField(name="rgb", offset=12, datatype=PointField.FLOAT32, count=1))
    raw = serialize_message(
        PointCloud2(
            height=1, width=points, fields=fields, point_step=16, row_step=16 * points, data=array("B", rec.tobytes())
        )
    )

    def bridge() -> None:
        msg = deserialize_message(raw, PointCloud2)
        frame = decode(encode(convert.cloud_in(msg, "r1", Header(stamp=1.0))))
        serialize_message(convert.cloud_out(frame, "cam", 1.0))  # type: ignore[arg-type]

    def relay() -> None:
        serialize_message(deserialize_message(raw, PointCloud2))

    def ms(fn: Any) -> float:
        fn()
        t = time.perf_counter()
        for _ in range(n):
            fn()
        return (time.perf_counter() - t) / n * 1000

    ours, base = ms(bridge), ms(relay)
    emit(
        "ros2_cloud_convert_ms",
        ours,
        "ms",
        baseline=round(base, 2),
        ratio=round(base / ours, 3),
        detail=f"{points} points, one process, per cloud",
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=1000)
    ap.add_argument("--cloud-hz", type=float, default=30.0)
    ap.add_argument("--cloud-s", type=float, default=10.0)
    ap.add_argument("--only", choices=["bootstrap", "convert", "pose", "cloud"], default=None)
    a = ap.parse_args()
    if a.only in (None, "bootstrap"):
        bench_bootstrap()
    if a.only in (None, "convert"):
        bench_convert()
    if a.only in (None, "pose"):
        bench_pose(a.poses)
    if a.only in (None, "cloud"):
        bench_cloud(a.cloud_hz, a.cloud_s)


if __name__ == "__main__":
    main()
