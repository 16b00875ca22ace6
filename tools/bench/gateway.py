"""Benchmark of the HoloLens gateway, with plain websockets clients as load.

    .venv/bin/python tools/bench/gateway.py [--seconds 4]

Starts a zenoh router in this process and node processes
(``python -m sarw_edge node ...``): two gateways and a coordinator. Prints
one JSON object per line:

* ``gateway_pose_p99_ms``: a PoseStamped (200 Hz) from a client of gateway A
  through zenoh and gateway B to a client of B, one way (clients in this
  process, one clock). Baseline: the reference rosbridge server's p99 of
  1.6 ms through one server (measured once with the same client on a machine
  with ROS 1; not re-measured here: no ROS on this machine), or with
  ``--baseline-tree DIR`` the gateway of that checkout, run the same way in
  the same run (``--rounds N``: each in turn, N times).
* ``gateway_msgs_per_s``: PoseStamped messages delivered per second, in
  aggregate, with 8 publishing clients (a separate process) and 8 subscribing
  clients, pairwise on 8 topics, through one gateway (which also carries each
  message over zenoh). Baseline: the reference server's 2,800 msgs/s with
  16 clients (measured as above), or the baseline tree's; target 10,000. ``gateway_cpu_us_per_msg`` is the
  gateway process's CPU time per delivered message (a figure that a loaded
  machine does not distort the way it distorts the rate).
* ``e2e_move_p99_ms``: a hologram moved by a robot (a zenoh session in this
  process, holding it through the coordinator) at 100 Hz until a headset
  client of gateway A sees the new state. Budget (the README's table): 2 ms.
* ``gateway_known_type_publish_us``: the hub's cost per PoseStamped from a
  publisher to a subscriber (in this process, no sockets) when the type is
  known (checked and filled, :mod:`sarw_edge.gateway.rostypes`), against the
  same message as a type nobody knows (passed as it came): the cost of filling.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from websockets.asyncio.client import ClientConnection, connect  # noqa: E402

from sarw_edge.bus.zenoh_bus import ZenohSettings, open_bus  # noqa: E402
from sarw_edge.protocol import keys  # noqa: E402
from sarw_edge.protocol.frames import AgentKind, Header, HologramMove, OwnershipClaim, OwnershipGrant, Pose  # noqa: E402
from sarw_edge.protocol.sample import decode_sample  # noqa: E402
from tests.support.procs import client_settings, node_command  # noqa: E402

WS = "bench"
#: latencies of the same moves seen on zenoh directly (robot -> coordinator -> here)
ZENOH_ONLY: list[float] = []


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_port(port: int, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise SystemExit(f"port {port} did not open")


#: how node processes (and the bench's robot session) join the router: "peer"
#: as ``sarw-edge up`` starts them by default, or "client"
NODE_MODE = "peer"


#: the checkout whose nodes run (this one, or ``--baseline-tree``)
TREE = REPO


def spawn_node(kind: str, node_id: str, zport: int, params: dict[str, Any]) -> subprocess.Popen[bytes]:
    cmd = node_command(kind, node_id, zport, params, workspace=WS, mode=NODE_MODE)
    env = {**os.environ, "PYTHONPATH": str(TREE)}
    return subprocess.Popen(cmd, cwd=TREE, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def pose_stamped(t: float, seq: int) -> dict[str, Any]:
    secs = int(t)
    return {
        "header": {"seq": seq, "stamp": {"secs": secs, "nsecs": int((t - secs) * 1e9)}, "frame_id": "Unity"},
        "pose": {
            "position": {"x": 1.25, "y": -0.5, "z": 1.6},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.38268343, "w": 0.92387953},
        },
    }


def stamp_of(msg: dict[str, Any]) -> float:
    s = msg["header"]["stamp"]
    return float(s["secs"]) + float(s["nsecs"]) * 1e-9


async def ws(port: int) -> ClientConnection:
    return await connect(f"ws://127.0.0.1:{port}", compression=None, max_queue=None)


# --------------------------------------------------------------------------- pose latency


async def pose_latency(port_a: int, port_b: int, seconds: float) -> list[float]:
    pub, sub = await ws(port_a), await ws(port_b)
    await sub.send(json.dumps({"op": "subscribe", "topic": "/bench/pose", "type": "geometry_msgs/PoseStamped"}))
    await pub.send(json.dumps({"op": "advertise", "topic": "/bench/pose", "type": "geometry_msgs/PoseStamped"}))
    await asyncio.sleep(0.5)
    lat: list[float] = []

    async def reader() -> None:
        async for m in sub:
            lat.append(time.time() - stamp_of(json.loads(m)["msg"]))

    task = asyncio.create_task(reader())
    n = int(seconds * 200)
    t0 = time.perf_counter()
    for i in range(n):
        await pub.send(json.dumps({"op": "publish", "topic": "/bench/pose", "msg": pose_stamped(time.time(), i)}))
        await asyncio.sleep(max(0.0, t0 + (i + 1) / 200 - time.perf_counter()))
    await asyncio.sleep(0.5)
    task.cancel()
    await pub.close()
    await sub.close()
    return lat[int(0.1 * len(lat)) :]  # drop the warm-up tenth


# --------------------------------------------------------------------------- throughput


async def publishers(port: int, rate: float, seconds: float) -> None:
    """8 clients, client i publishing on /load/i at ``rate`` each."""
    conns = [await ws(port) for _ in range(8)]
    for i, c in enumerate(conns):
        await c.send(json.dumps({"op": "advertise", "topic": f"/load/{i}", "type": "geometry_msgs/PoseStamped"}))
    await asyncio.sleep(1.0)
    texts = [
        json.dumps({"op": "publish", "topic": f"/load/{i}", "msg": pose_stamped(1.0, 0)}) for i in range(len(conns))
    ]
    t0 = time.perf_counter()
    k = 0
    batch = 10
    while time.perf_counter() - t0 < seconds:
        for c, text in zip(conns, texts, strict=True):
            for _ in range(batch):
                await c.send(text)
        k += batch
        await asyncio.sleep(max(0.0, t0 + k / rate - time.perf_counter()))
    for c in conns:
        await c.close()


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def subscribers(port: int, seconds: float, pub_cmd: list[str], gw_pid: int) -> tuple[float, float]:
    conns = [await ws(port) for _ in range(8)]
    for i, c in enumerate(conns):
        await c.send(json.dumps({"op": "subscribe", "topic": f"/load/{i}", "type": "geometry_msgs/PoseStamped"}))
    counts = [0] * 8
    stamps: list[float] = []

    async def reader(i: int, c: ClientConnection) -> None:
        async for _ in c:
            counts[i] += 1

    tasks = [asyncio.create_task(reader(i, c)) for i, c in enumerate(conns)]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(pub_cmd, cwd=REPO, env=env)
    try:
        # measure over the middle of the run: from 1.5 s after the publishers start
        await asyncio.sleep(2.5)
        c0, t0, cpu0 = sum(counts), time.perf_counter(), cpu_seconds(gw_pid)
        await asyncio.sleep(seconds - 1.0)
        c1, t1, cpu1 = sum(counts), time.perf_counter(), cpu_seconds(gw_pid)
        stamps.append(t1 - t0)
    finally:
        await asyncio.get_running_loop().run_in_executor(None, proc.wait)
    for t in tasks:
        t.cancel()
    for c in conns:
        await c.close()
    return (c1 - c0) / (t1 - t0), (cpu1 - cpu0) / max(1, c1 - c0) * 1e6


# --------------------------------------------------------------------------- e2e move


async def e2e_move(port_a: int, zport: int, seconds: float) -> list[float]:
    bus = open_bus(WS, client_settings(zport, NODE_MODE))
    try:
        token = keys.key(WS, "live", device_id="bench", node_id="robot1", incarnation="b1")
        bus.declare_token(token)
        await asyncio.sleep(0.3)
        claim = OwnershipClaim(Header(), "h1", "robot1", AgentKind.ROBOT, token)
        for _ in range(100):
            if any(
                isinstance(f, OwnershipGrant)
                for _, f in bus.query(keys.key(WS, "coord.claim", hologram_id="h1", agent_id="robot1"), claim)
            ):
                break
            await asyncio.sleep(0.05)
        else:
            raise SystemExit("robot claim not granted")
        client = await ws(port_a)
        await client.send(json.dumps({"op": "subscribe", "topic": "/alice/hologram/h1"}))
        await asyncio.sleep(0.5)
        sent: dict[float, float] = {}
        lat: list[float] = []

        async def reader() -> None:
            async for m in client:
                x = round(json.loads(m)["msg"]["pose"]["position"]["x"], 6)
                t = sent.pop(x, None)
                if t is not None:
                    lat.append(time.perf_counter() - t)

        task = asyncio.create_task(reader())
        sent_z: dict[float, float] = {}
        lat_z: list[float] = []

        def on_state(k: str, f: Any) -> None:  # runs on zenoh's thread: the same state without the gateway
            for st in f.states:
                t = sent_z.pop(round(st.pose.position[0], 6), None)
                if t is not None:
                    lat_z.append(time.perf_counter() - t)

        # the zenoh-only leg, timed in zenoh's callback thread (no inbox hop)
        zsub = bus.session.declare_subscriber(
            keys.key(WS, "holograms.state"),
            lambda sample: on_state(
                str(sample.key_expr), decode_sample(str(sample.key_expr), sample.payload.to_bytes())
            ),
        )
        key = keys.key(WS, "hologram.move", hologram_id="h1", agent_id="robot1")
        n = int(seconds * 100)
        t0 = time.perf_counter()
        for i in range(n):
            x = round(1.0 + i * 1e-3, 6)
            sent[x] = sent_z[x] = time.perf_counter()
            bus.publish(key, HologramMove(Header(), "h1", "robot1", Pose((x, 0.5, 0.8))))
            await asyncio.sleep(max(0.0, t0 + (i + 1) / 100 - time.perf_counter()))
        await asyncio.sleep(0.5)
        task.cancel()
        await client.close()
        zsub.undeclare()
        ZENOH_ONLY.extend(lat_z[int(0.1 * len(lat_z)) :])
        return lat[int(0.1 * len(lat)) :]
    finally:
        bus.close()


# --------------------------------------------------------------------------- main


def line(name: str, value: float, unit: str, **extra: Any) -> None:
    print(
        json.dumps({"name": name, "value": round(value, 4), "unit": unit, **extra, "node_mode": NODE_MODE}), flush=True
    )


def known_type_publish(n: int = 20000) -> tuple[float, float]:
    """Per-message cost (us) of a PoseStamped published through the hub to one
    subscriber: of a known type (checked and filled, as the reference does),
    and the same message as a type nobody knows (passed as it came)."""
    from sarw_edge.gateway.hub import Hub
    from sarw_edge.gateway.rostypes import types

    def cost(type_name: str) -> float:
        hub = Hub(types=types())
        pub, sub = hub.open_client(), hub.open_client()
        pub.receive_text(json.dumps({"op": "advertise", "topic": "/p", "type": type_name}), 0.0)
        sub.receive_text(json.dumps({"op": "subscribe", "topic": "/p"}), 0.0)
        text = json.dumps({"op": "publish", "topic": "/p", "msg": pose_stamped(1.0, 3)})
        best = float("inf")
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(n // 5):
                pub.receive_text(text, 0.0)
                sub.data_to_send()
                hub.take_events()
            best = min(best, (time.perf_counter() - t0) / (n // 5) * 1e6)
        return best

    return cost("geometry_msgs/PoseStamped"), cost("bench_msgs/PoseStamped")


def run_tree(tree: Path, args: argparse.Namespace) -> dict[str, Any]:
    """The process benchmarks against the gateway and coordinator of ``tree``."""
    global TREE
    TREE = tree
    zport = free_port()
    port_a, port_b = free_port(), free_port()
    router = open_bus(WS, ZenohSettings(mode="router", listen=(f"tcp/127.0.0.1:{zport}",), multicast_scouting=False))
    procs: list[subprocess.Popen[bytes]] = []
    out: dict[str, Any] = {}
    try:
        headsets = [{"human_id": "alice"}]
        procs.append(
            spawn_node(
                "coordinator", "coord", zport, {"holograms": [{"id": "h1", "model": "tomato"}], "keepalive_hz": 1}
            )
        )
        procs.append(spawn_node("gateway", "gwa", zport, {"port": port_a, "headsets": headsets, "queue_limit": 20000}))
        procs.append(spawn_node("gateway", "gwb", zport, {"port": port_b, "headsets": headsets}))
        wait_port(port_a)
        wait_port(port_b)
        time.sleep(1.0)
        out["pose"] = np.array(asyncio.run(pose_latency(port_a, port_b, args.seconds))) * 1e3
        if not args.skip_move:
            ZENOH_ONLY.clear()
            out["move"] = np.array(asyncio.run(e2e_move(port_a, zport, args.seconds))) * 1e3
            out["zenoh"] = np.array(ZENOH_ONLY) * 1e3
        pub_cmd = [
            sys.executable,
            __file__,
            "--role",
            "pub",
            "--port",
            str(port_a),
            "--rate",
            str(args.rate),
            "--seconds",
            str(args.seconds + 2),
        ]
        out["rate"], out["cpu_us"] = asyncio.run(subscribers(port_a, args.seconds + 1.0, pub_cmd, procs[1].pid))
        return out
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        router.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else "")
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--rate", type=float, default=2000.0, help="messages/s per publishing client")
    ap.add_argument("--role", default="main", choices=["main", "pub"])
    ap.add_argument("--port", type=int, default=0)
    ap.add_argument(
        "--node-mode",
        default="peer",
        choices=["peer", "client"],
        help="how the nodes join the router (peer: as `sarw-edge up` starts them)",
    )
    ap.add_argument(
        "--baseline-tree",
        type=Path,
        default=None,
        help="a checkout of an earlier commit (a git worktree of main): its gateway runs the same, in this run",
    )
    ap.add_argument(
        "--rounds", type=int, default=1, help="with --baseline-tree: ours and the baseline in turn, N times"
    )
    ap.add_argument("--skip-move", action="store_true", help="leave out e2e_move_p99_ms")
    args = ap.parse_args()
    global NODE_MODE
    NODE_MODE = args.node_mode
    if args.role == "pub":
        asyncio.run(publishers(args.port, args.rate, args.seconds))
        return

    known, unknown = known_type_publish()
    line(
        "gateway_known_type_publish_us",
        known,
        "us",
        baseline=round(unknown, 3),
        ratio=round(unknown / known, 3),
        baseline_source="the same PoseStamped as a type nobody knows (passed as it came), same hub",
    )
    ours: list[dict[str, Any]] = []
    base: list[dict[str, Any]] = []
    for _ in range(args.rounds if args.baseline_tree is not None else 1):
        ours.append(run_tree(REPO, args))
        if args.baseline_tree is not None:
            base.append(run_tree(args.baseline_tree.resolve(), args))
    pose = np.concatenate([r["pose"] for r in ours])
    p99 = float(np.percentile(pose, 99))
    extra: dict[str, Any] = {"baseline": 1.6, "ratio": round(1.6 / p99, 3)}
    extra["baseline_source"] = "reference rosbridge 0.11.17 one server, measured with the same client"
    if base:
        b99 = float(np.percentile(np.concatenate([r["pose"] for r in base]), 99))
        bp = np.concatenate([r["pose"] for r in base])
        extra = {
            "baseline": round(b99, 4),
            "ratio": round(b99 / p99, 3),
            "baseline_p50_ms": round(float(np.median(bp)), 4),
            "baseline_source": str(args.baseline_tree),
        }
    line("gateway_pose_p99_ms", p99, "ms", p50_ms=round(float(np.median(pose)), 4), n=len(pose), **extra)
    if not args.skip_move:
        mv = np.concatenate([r["move"] for r in ours])
        z = np.concatenate([r["zenoh"] for r in ours])
        line(
            "e2e_move_p99_ms",
            float(np.percentile(mv, 99)),
            "ms",
            budget=2.0,
            p50_ms=round(float(np.median(mv)), 4),
            n=len(mv),
            zenoh_only_p50_ms=round(float(np.median(z)), 4) if len(z) else None,
            zenoh_only_p99_ms=round(float(np.percentile(z, 99)), 4) if len(z) else None,
        )
    rate = float(np.median([r["rate"] for r in ours]))
    cpu = float(np.median([r["cpu_us"] for r in ours]))
    extra = {"baseline": 2800.0, "ratio": round(rate / 2800.0, 3)}
    extra["baseline_source"] = "reference rosbridge 0.11.17, 16 clients"
    if base:
        b_rate = float(np.median([r["rate"] for r in base]))
        b_cpu = float(np.median([r["cpu_us"] for r in base]))
        extra = {
            "baseline": round(b_rate, 1),
            "ratio": round(rate / b_rate, 3),
            "baseline_cpu_us_per_msg": round(b_cpu, 1),
            "baseline_source": str(args.baseline_tree),
        }
    line(
        "gateway_msgs_per_s",
        rate,
        "msgs/s",
        target=10000,
        offered=8 * args.rate,
        gateway_cpu_us_per_msg=round(cpu, 1),
        **extra,
    )


if __name__ == "__main__":
    main()
