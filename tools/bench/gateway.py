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
* ``e2e_move_p99_ms``: a hologram moved by a headset app (a client of
  gateway A, whose gateway claims it for its human) at 100 Hz until every
  subscriber has it, a headset app on gateway B and a zenoh subscriber of
  the coordinator's states (the later of the two per move). Budget (the
  docs/benchmarks.md): 2 ms. Its ``robot_p99_ms``: a hologram moved by a robot
  (a zenoh session in this process, holding it through the coordinator)
  until a headset client of gateway A sees the new state.
  Its ``floor_p99_ms``: what the machine allows for that topology, measured
  after ours in each round: raw zenoh sessions in the same processes and
  hops (this process as router, headset apps and subscriber; three relay
  processes for gateway A, the coordinator and gateway B, gateway A also
  receiving the states; the two WebSocket hops made zenoh hops too), whose
  callbacks only pass the bytes on, at the same 100 Hz. Without a baseline
  tree it is the baseline.
* ``gateway_saturation_msgs_per_s``: the offered rate of 8 + 8 clients (two
  sending processes of four, started together) doubles from 2,000 msgs/s
  until delivery falls behind (under 90% of what was sent); the saturation
  throughput is the most delivered, then the latency (the publisher's stamp
  to the subscriber, one clock, on one of the eight topics) at 50% and 90%
  of it. Baseline: the reference server, which saturates one core at about
  2,800 msgs/s with 8 + 8 clients and, sent more, buffers without bound
  (latency of seconds); at 200 Hz its latency is p50 1.1 ms, p99 1.6 ms.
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
from websockets.asyncio.client import ClientConnection, connect

from sarw_edge.bus.zenoh_bus import ZenohSettings, _direct, open_bus
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import AgentKind, Header, HologramMove, OwnershipClaim, OwnershipGrant, Pose
from sarw_edge.protocol.sample import decode_sample
from sarw_testkit.procs import client_settings, node_command, stop_process

REPO = Path(__file__).resolve().parents[2]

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
#: more environment for the node processes (``trace_move.py``: its trace points)
NODE_ENV: dict[str, str] = {}


def spawn_node(kind: str, node_id: str, zport: int, params: dict[str, Any]) -> subprocess.Popen[bytes]:
    cmd = node_command(kind, node_id, zport, params, workspace=WS, mode=NODE_MODE)
    env = {**os.environ, "PYTHONPATH": str(TREE), **NODE_ENV}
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


async def load_publishers(
    port: int, rate: float, seconds: float, stamped: bool, first: int = 0, count: int = 8
) -> None:
    """``count`` clients, client i publishing on /load/<first + i>, ``rate`` in
    all; prints ``sent N S`` (messages, seconds of sending) when done.
    ``stamped``: the messages on /load/0 carry their send time (latency is
    timed on that topic only, so that the clients' own JSON work stays small)."""
    conns = [await ws(port) for _ in range(count)]
    topics = [f"/load/{first + i}" for i in range(count)]
    for t, c in zip(topics, conns, strict=True):
        await c.send(json.dumps({"op": "advertise", "topic": t, "type": "geometry_msgs/PoseStamped"}))
    await asyncio.sleep(1.0)
    texts = [json.dumps({"op": "publish", "topic": t, "msg": pose_stamped(1.0, 0)}) for t in topics]
    print("ready", flush=True)
    # every sending process starts when the parent says (a loaded machine starts processes unevenly)
    await asyncio.get_running_loop().run_in_executor(None, sys.stdin.readline)
    per = rate / len(conns)
    batch = max(1, min(10, int(per / 200)))  # at low rates, one at a time: latency is measured
    t0 = time.perf_counter()
    k = 0
    sent = 0
    while time.perf_counter() - t0 < seconds:
        for t, text, c in zip(topics, texts, conns, strict=True):
            for _ in range(batch):
                if stamped and t == "/load/0":
                    text = json.dumps({"op": "publish", "topic": t, "msg": pose_stamped(time.time(), sent)})
                await c.send(text)
                sent += 1
        k += batch
        await asyncio.sleep(max(0.0, t0 + k / per - time.perf_counter()))
    elapsed = time.perf_counter() - t0
    for c in conns:
        await c.close()
    print(f"sent {sent} {elapsed:.4f}", flush=True)


async def load_step(port: int, rate: float, seconds: float, gw_pid: int, stamped: bool) -> dict[str, Any]:
    """One offered rate: delivered msgs/s over the middle of the run, what was
    sent, the gateway's CPU per delivered message, latencies when stamped."""
    conns = [await ws(port) for _ in range(8)]
    for i, c in enumerate(conns):
        await c.send(json.dumps({"op": "subscribe", "topic": f"/load/{i}", "type": "geometry_msgs/PoseStamped"}))
    counts = [0] * 8
    lat: list[float] = []
    window = [float("inf"), float("inf")]

    async def reader(i: int, c: ClientConnection) -> None:
        async for m in c:
            counts[i] += 1
            if stamped and i == 0:
                now = time.time()
                if window[0] <= now <= window[1]:
                    lat.append(now - stamp_of(json.loads(m)["msg"]))

    tasks = [asyncio.create_task(reader(i, c)) for i, c in enumerate(conns)]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    procs = []
    for first in (0, 4):  # two sending processes of four clients: the load has two cores to use
        cmd = [sys.executable, __file__, "--role", "load", "--port", str(port), "--rate", str(rate / 2)]
        cmd += ["--seconds", str(seconds), "--first", str(first), "--count", "4"]
        procs.append(
            subprocess.Popen(
                cmd + (["--stamped"] if stamped else []),
                cwd=REPO,
                env=env,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
            )
        )
    outs: list[str] = []
    loop = asyncio.get_running_loop()
    try:
        for proc in procs:  # a loaded machine starts a process slowly: wait for both
            assert proc.stdout is not None
            line_ = await loop.run_in_executor(None, proc.stdout.readline)
            if line_.strip() != "ready":
                raise SystemExit(f"publisher: {line_!r}")
        for proc in procs:
            assert proc.stdin is not None
            proc.stdin.write("go\n")
            proc.stdin.flush()
        # measure over the middle of the run: from half a second in
        await asyncio.sleep(0.5)
        c0, t0, cpu0 = sum(counts), time.perf_counter(), cpu_seconds(gw_pid)
        window[0], window[1] = time.time(), time.time() + seconds - 1.0
        await asyncio.sleep(seconds - 1.0)
        c1, t1, cpu1 = sum(counts), time.perf_counter(), cpu_seconds(gw_pid)
        for proc in procs:
            out, _ = await loop.run_in_executor(None, proc.communicate)
            outs.append(out or "")
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
    for t in tasks:
        t.cancel()
    for c in conns:
        await c.close()
    sent_rate = 0.0
    for out in outs:
        words = out.split()
        sent_rate += float(words[1]) / float(words[2]) if len(words) == 3 and words[0] == "sent" else float("nan")
    delivered = (c1 - c0) / (t1 - t0)
    return {
        "offered": rate,
        "sent": round(sent_rate, 1),
        "delivered": round(delivered, 1),
        "cpu_us_per_msg": round((cpu1 - cpu0) / max(1, c1 - c0) * 1e6, 1),
        "gateway_cpu_pct": round((cpu1 - cpu0) / (t1 - t0) * 100, 1),
        "latency": lat,
    }


def saturation(port: int, gw_pid: int, seconds: float, start: float = 2000.0, top: float = 128_000.0) -> dict[str, Any]:
    """Double the offered rate until delivery falls behind what was sent;
    then the latency at 50% and 90% of the most delivered."""
    steps: list[dict[str, Any]] = []
    rate = start
    limit = "the load generator"
    while rate <= top:
        st = asyncio.run(load_step(port, rate, seconds, gw_pid, stamped=False))
        steps.append(st)
        time.sleep(1.0)  # what a saturated gateway still holds drains (or drops) first
        if st["delivered"] < 0.9 * st["sent"]:
            limit = "delivery fell behind"
            break
        if st["sent"] < 0.9 * rate:
            break  # the clients cannot offer more: the figure is a lower bound
        rate *= 2
    sat = max(st["delivered"] for st in steps)
    at: dict[str, Any] = {}
    for share in (0.5, 0.9):
        st = asyncio.run(load_step(port, share * sat, seconds, gw_pid, stamped=True))
        time.sleep(1.0)
        lat = np.array(st["latency"]) * 1e3
        at[f"at{int(share * 100)}"] = {
            "offered": round(share * sat),
            "delivered": st["delivered"],
            "p50_ms": round(float(np.median(lat)), 3) if len(lat) else None,
            "p99_ms": round(float(np.percentile(lat, 99)), 3) if len(lat) else None,
        }
    return dict(
        value=sat,
        baseline=2800.0,
        ratio=round(sat / 2800.0, 3),
        limit=limit,
        latency_at_50pct=at["at50"],
        latency_at_90pct=at["at90"],
        steps=[{k: v for k, v in st.items() if k != "latency"} for st in steps],
        baseline_source="reference rosbridge_suite 0.11.17 (ROS 1), 8 + 8 clients, 2 cores: about 2,800 msgs/s "
        "at one core, unbounded buffering beyond; 200 Hz latency p50 1.1 ms, p99 1.6 ms",
    )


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

        # the zenoh-only leg, timed in zenoh's callback thread (no inbox hop, no
        # zenoh-python hand-off thread: the direct callback the bus's subscribers use)
        zsub = bus.session.declare_subscriber(
            keys.key(WS, "holograms.state"),
            _direct(
                lambda sample: on_state(
                    str(sample.key_expr), decode_sample(str(sample.key_expr), sample.payload.to_bytes())
                )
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


def _zenoh_positions(bus: Any, hologram_id: str, into: dict[float, float]) -> Any:
    """Record when each position of ``hologram_id`` first comes in the
    coordinator's states, in zenoh's callback thread (no inbox hop)."""

    def on_sample(sample: Any) -> None:
        f = decode_sample(str(sample.key_expr), sample.payload.to_bytes())
        now = time.perf_counter()
        for st in getattr(f, "states", []):
            if st.hologram_id == hologram_id:
                into.setdefault(round(st.pose.position[0], 6), now)

    # on zenoh's own thread, as the bus's subscribers run (not zenoh-python's extra hand-off thread)
    return bus.session.declare_subscriber(keys.key(WS, "holograms.state"), _direct(on_sample))


async def headset_move(
    port_a: int, port_b: int, zport: int, seconds: float, stamps: dict[str, dict[float, float]] | None = None
) -> dict[str, list[float]]:
    """A headset app on gateway A moves h2 at 100 Hz; a headset app on
    gateway B and a zenoh subscriber watch. -> ms per move: to each, to both.
    ``stamps`` gets the raw ``time.perf_counter`` of each move by its x:
    ``sent``, ``headset`` (at B's app), ``zenoh`` (at the subscriber)."""
    bus = open_bus(WS, client_settings(zport, NODE_MODE))
    try:
        at_z: dict[float, float] = {}
        zsub = _zenoh_positions(bus, "h2", at_z)
        alice, bob = await ws(port_a), await ws(port_b)
        await alice.send(
            json.dumps({"op": "advertise", "topic": "/alice/hologram/h2", "type": "geometry_msgs/PoseStamped"})
        )
        await bob.send(
            json.dumps({"op": "subscribe", "topic": "/bob/hologram/h2", "type": "geometry_msgs/PoseStamped"})
        )
        await asyncio.sleep(0.5)
        sent: dict[float, float] = {}
        at_b: dict[float, float] = {}

        async def reader() -> None:
            async for m in bob:
                x = round(json.loads(m)["msg"]["pose"]["position"]["x"], 6)
                at_b.setdefault(x, time.perf_counter())

        task = asyncio.create_task(reader())

        async def send(i: int) -> float:
            x = round(1.0 + i * 1e-3, 6)
            msg = pose_stamped(time.time(), i)
            msg["pose"]["position"] = {"x": x, "y": 0.5, "z": 0.8}
            sent[x] = time.perf_counter()
            await alice.send(json.dumps({"op": "publish", "topic": "/alice/hologram/h2", "msg": msg}))
            return x

        # until the gateway holds h2 for alice (its claim's moves wait, the newest kept)
        i = 0
        deadline = time.perf_counter() + 20.0
        while not at_b and time.perf_counter() < deadline:
            await send(i)
            i += 1
            await asyncio.sleep(0.01)
        await asyncio.sleep(0.2)
        first = i
        n = int(seconds * 100)
        t0 = time.perf_counter()
        for k in range(n):
            await send(first + k)
            await asyncio.sleep(max(0.0, t0 + (k + 1) / 100 - time.perf_counter()))
        await asyncio.sleep(0.5)
        task.cancel()
        await alice.close()
        await bob.close()
        zsub.undeclare()
        xs = sorted(x for x in sent if x >= round(1.0 + first * 1e-3, 6))
        out: dict[str, list[float]] = {"every": [], "headset": [], "zenoh": []}
        for x in xs:
            tb, tz = at_b.get(x), at_z.get(x)
            if tb is not None:
                out["headset"].append((tb - sent[x]) * 1e3)
            if tz is not None:
                out["zenoh"].append((tz - sent[x]) * 1e3)
            if tb is not None and tz is not None:
                out["every"].append((max(tb, tz) - sent[x]) * 1e3)
        out["missed"] = [float(len(xs) - len(out["every"]))]
        if stamps is not None:
            stamps.update(sent=sent, headset=at_b, zenoh=at_z)
        return out
    finally:
        bus.close()


# --------------------------------------------------------------------------- the floor of a move

#: relay -> (what it hears, what it says): the move's path with no work done
FLOOR_RELAYS = {
    "gwa": ("floor/ws_a", "floor/move"),
    "coord": ("floor/move", "floor/state"),
    "gwb": ("floor/state", "floor/ws_b"),
}


def floor_relay(name: str, zport: int) -> None:
    """One relay process of the floor: pass each sample on, bytes untouched
    (gateway A also hears the states, as the real one does)."""
    bus = open_bus(WS, client_settings(zport, NODE_MODE))
    hears, says = FLOOR_RELAYS[name]
    pub = bus.session.declare_publisher(says, express=True)
    decls = [pub, bus.session.declare_subscriber(hears, _direct(lambda smp: pub.put(smp.payload.to_bytes())))]
    if name == "gwa":
        decls.append(bus.session.declare_subscriber("floor/state", _direct(lambda smp: smp.payload.to_bytes())))
    print("ready", flush=True)
    sys.stdin.read()
    for d in decls:
        d.undeclare()
    bus.close()


def move_floor(seconds: float) -> list[float]:
    """ms per move until both ends have it, through raw zenoh relays (see the
    module's docstring)."""
    zport = free_port()
    router = open_bus(WS, ZenohSettings(mode="router", listen=(f"tcp/127.0.0.1:{zport}",), multicast_scouting=False))
    cmd = [sys.executable, __file__, "--role", "relay", "--port", str(zport), "--node-mode", NODE_MODE]
    procs = [
        subprocess.Popen([*cmd, "--relay", name], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        for name in FLOOR_RELAYS
    ]
    bus = open_bus(WS, client_settings(zport, NODE_MODE))
    try:
        for p in procs:
            assert p.stdout is not None and p.stdout.readline().strip() == b"ready"
        at_z: dict[bytes, float] = {}
        at_b: dict[bytes, float] = {}

        def heard(into: dict[bytes, float]) -> Any:
            return _direct(lambda smp: into.setdefault(smp.payload.to_bytes(), time.perf_counter()))

        decls = [
            bus.session.declare_subscriber("floor/state", heard(at_z)),
            bus.session.declare_subscriber("floor/ws_b", heard(at_b)),
        ]
        pub = bus.session.declare_publisher("floor/ws_a", express=True)
        decls.append(pub)
        sent: dict[bytes, float] = {}
        deadline = time.perf_counter() + 20.0
        k = 0
        while not at_b and time.perf_counter() < deadline:  # until the routes exist
            pub.put(b"warm-%d" % k)
            k += 1
            time.sleep(0.01)
        time.sleep(0.2)
        n = int(seconds * 100)
        t0 = time.perf_counter()
        for k in range(n):
            data = b"%08d" % k + b"x" * 250  # the size of a HologramStates frame
            sent[data] = time.perf_counter()
            pub.put(data)
            time.sleep(max(0.0, t0 + (k + 1) / 100 - time.perf_counter()))
        time.sleep(0.5)
        for d in decls:
            d.undeclare()
        return [(max(at_z[d], at_b[d]) - t) * 1e3 for d, t in sent.items() if d in at_z and d in at_b]
    finally:
        for p in procs:
            stop_process(p)
        bus.close()
        router.close()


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
        holos = [{"id": "h1", "model": "tomato"}, {"id": "h2", "model": "apple"}]
        procs.append(spawn_node("coordinator", "coord", zport, {"holograms": holos, "keepalive_hz": 1}))
        procs.append(spawn_node("gateway", "gwa", zport, {"port": port_a, "headsets": headsets, "queue_limit": 20000}))
        procs.append(
            spawn_node("gateway", "gwb", zport, {"port": port_b, "headsets": [*headsets, {"human_id": "bob"}]})
        )
        wait_port(port_a)
        wait_port(port_b)
        time.sleep(1.0)
        out["pose"] = np.array(asyncio.run(pose_latency(port_a, port_b, args.seconds))) * 1e3
        if not args.skip_move:
            ZENOH_ONLY.clear()
            out["move"] = np.array(asyncio.run(e2e_move(port_a, zport, args.seconds))) * 1e3
            out["zenoh"] = np.array(ZENOH_ONLY) * 1e3
            out["head"] = asyncio.run(headset_move(port_a, port_b, zport, args.seconds))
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
        if args.saturation:
            out["saturation"] = saturation(port_a, procs[1].pid, args.seconds)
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
        "--rounds",
        type=int,
        default=1,
        help="ours and the baselines (the floor, a tree) in turn, N times",
    )
    ap.add_argument("--skip-move", action="store_true", help="leave out e2e_move_p99_ms")
    ap.add_argument(
        "--saturation",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="gateway_saturation_msgs_per_s (ours only)",
    )
    ap.add_argument("--stamped", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--first", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--count", type=int, default=8, help=argparse.SUPPRESS)
    ap.add_argument(
        "--role", dest="role", choices=["main", "pub", "load", "relay"], default="main", help=argparse.SUPPRESS
    )
    ap.add_argument("--relay", choices=sorted(FLOOR_RELAYS), help=argparse.SUPPRESS)
    args = ap.parse_args()
    global NODE_MODE
    NODE_MODE = args.node_mode
    if args.role == "pub":
        asyncio.run(publishers(args.port, args.rate, args.seconds))
        return
    if args.role == "relay":
        floor_relay(args.relay, args.port)
        return
    if args.role == "load":
        asyncio.run(load_publishers(args.port, args.rate, args.seconds, args.stamped, args.first, args.count))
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
    floor: list[float] = []
    quiet = argparse.Namespace(**{**vars(args), "saturation": False})
    for r in range(args.rounds):
        # saturation (ours only) in the last round: its load must not precede a latency figure
        ours.append(run_tree(REPO, args if r == args.rounds - 1 else quiet))
        if not args.skip_move:
            floor += move_floor(args.seconds)
        if args.baseline_tree is not None:
            base.append(run_tree(args.baseline_tree.resolve(), quiet))
    base_name = str(args.baseline_tree)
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
            "baseline_source": base_name,
        }
    line("gateway_pose_p99_ms", p99, "ms", p50_ms=round(float(np.median(pose)), 4), n=len(pose), **extra)
    if not args.skip_move:
        mv = np.concatenate([r["move"] for r in ours])
        z = np.concatenate([r["zenoh"] for r in ours])
        every = [x for r in ours for x in r["head"]["every"]]
        move_extra: dict[str, Any] = {
            "baseline": _p(floor, 99),
            "ratio": round((_p(floor, 99) or 0.0) / (_p(every, 99) or 1.0), 3),
            "baseline_p50_ms": _p(floor, 50),
            "baseline_source": "raw zenoh relays in the same processes and hops, passing bytes on (same run)",
        }
        if base:
            b_every = [x for r in base for x in r["head"]["every"]]
            move_extra = {
                "baseline": _p(b_every, 99),
                "ratio": round((_p(b_every, 99) or 0.0) / (_p(every, 99) or 1.0), 3),
                "baseline_p50_ms": _p(b_every, 50),
                "baseline_robot_p99_ms": _p([x for r in base for x in r["move"]], 99),
                "baseline_source": base_name,
            }
        line(
            "e2e_move_p99_ms",
            _p(every, 99) or float("nan"),
            "ms",
            budget=2.0,
            p50_ms=_p(every, 50),
            n=len(every),
            missed=int(sum(r["head"]["missed"][0] for r in ours)),
            headset_p99_ms=_p([x for r in ours for x in r["head"]["headset"]], 99),
            zenoh_p99_ms=_p([x for r in ours for x in r["head"]["zenoh"]], 99),
            robot_p99_ms=round(float(np.percentile(mv, 99)), 4),
            robot_p50_ms=round(float(np.median(mv)), 4),
            robot_zenoh_only_p50_ms=round(float(np.median(z)), 4) if len(z) else None,
            robot_zenoh_only_p99_ms=round(float(np.percentile(z, 99)), 4) if len(z) else None,
            floor_p99_ms=_p(floor, 99),
            floor_p50_ms=_p(floor, 50),
            load=round(os.getloadavg()[0], 2),
            **move_extra,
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
            "baseline_source": base_name,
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
    if args.saturation:
        sat = dict(ours[-1]["saturation"])
        line("gateway_saturation_msgs_per_s", sat.pop("value"), "msgs/s", **sat)


def _p(values: list[float], q: float) -> float | None:
    return round(float(np.percentile(values, q)), 4) if values else None


if __name__ == "__main__":
    main()
