"""Benchmarks of the coordinator. One JSON object per line.

* ``claims_per_s``: the core alone, claim + refused claim + release cycles
  over a 200-hologram table; baseline: the same rules as a naive pure
  ``step(table, event) -> table`` that deep-copies the table per event.
* ``claims_per_s_journaled``: the core with its SQLite journal (commit before
  each ack); baseline: one ``synchronous=FULL`` commit per claim, as a user
  who journals every event durably would.
* ``claim_rtt_p99_ms``: claim -> grant across processes over zenoh (claim
  window 0), the coordinator in its own process.
* ``release_on_kill_ms``: a holder process SIGKILLed -> the release event
  received (median of 3).
* ``fanout_1000_p99_ms``: 1,000 held holograms moved at 30 Hz by one agent
  process, the coordinator in another, states received by a subscriber in
  the first: from a move's send to its state's arrival.

Run: ``.venv/bin/python tools/bench/coordinator.py`` (``--only NAME`` for one).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from sarw_edge.bus.zenoh_bus import ZenohBus, ZenohSettings, open_bus
from sarw_edge.coordinator import (
    Claim,
    Coordinator,
    CoordinatorConfig,
    ModelAdded,
    Release,
    Spawn,
    TokenSeen,
)
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    AgentKind,
    Frame,
    Header,
    HologramMove,
    HologramMoves,
    HologramPose,
    HologramStates,
    OwnershipClaim,
    OwnershipGrant,
    OwnershipRelease,
    Pose,
)
from sarw_edge.store import Store

REPO = Path(__file__).resolve().parents[2]

WS = "bench"
MODEL = "ab" * 32


def emit(
    name: str, value: float, unit: str, baseline: float | None = None, ratio: float | None = None, **extra: Any
) -> None:
    out: dict[str, Any] = {"name": name, "value": round(value, 4), "unit": unit}
    if baseline is not None:
        out["baseline"] = round(baseline, 4)
    if ratio is not None:
        out["ratio"] = round(ratio, 3)
    out.update(extra)
    print(json.dumps(out), flush=True)


def tok(agent: str) -> str:
    return f"sarw/{WS}/live/dev/{agent}/i1"


# --------------------------------------------------------------------------- core


def _table(n: int, config: CoordinatorConfig) -> Coordinator:
    c = Coordinator(config)
    c.handle(ModelAdded(MODEL), 0.0)
    for a in ("a", "b"):
        c.handle(TokenSeen(tok(a)), 0.0)
    for i in range(n):
        c.handle(Spawn(f"h{i}", "sys", MODEL, Pose((float(i), 0.0, 0.0))), 0.0)
    return c


def _naive_step(table: dict[str, dict[str, Any]], ev: Any) -> tuple[dict[str, dict[str, Any]], str]:
    """The rules as a naive pure function: copy the table, change it, return it."""
    t = copy.deepcopy(table)
    row = t.get(ev.hologram_id)
    if row is None:
        return t, "unknown"
    if isinstance(ev, Claim):
        if row["owner"] and row["owner"] != ev.agent_id:
            return t, "refused"
        row["owner"], row["token"] = ev.agent_id, ev.token
        row["version"] += 1
        return t, "granted"
    if isinstance(ev, Release) and row["owner"] == ev.agent_id:
        row["owner"], row["token"] = "", ""
        row["version"] += 1
        return t, "ok"
    return t, "refused"


def claim_cycles(n_holo: int, cycles: int) -> list[Claim | Release]:
    """``cycles`` rounds over ``n_holo`` holograms: a grant, a refusal, a release."""
    evs: list[Claim | Release] = []
    for i in range(cycles):
        h = f"h{i % n_holo}"
        evs += [Claim(h, "a", AgentKind.ROBOT, tok("a")), Claim(h, "b", AgentKind.ROBOT, tok("b")), Release(h, "a")]
    return evs


def bench_claims(n_holo: int = 200, cycles: int = 20_000) -> None:
    c = _table(n_holo, CoordinatorConfig(claim_window_s=0.0))
    evs = claim_cycles(n_holo, cycles)
    t0 = time.perf_counter()
    for ev in evs:
        c.handle(ev, 1.0)
    ours = 2 * cycles / (time.perf_counter() - t0)

    table = {
        f"h{i}": {"model": MODEL, "pose": [float(i), 0.0, 0.0, 0, 0, 0, 1], "owner": "", "token": "", "version": 1}
        for i in range(n_holo)
    }
    n_naive = 600
    t0 = time.perf_counter()
    for ev in evs[: 3 * (n_naive // 2)]:
        table, _ = _naive_step(table, ev)
    naive = 2 * (n_naive // 2) / (time.perf_counter() - t0)
    emit("claims_per_s", ours, "claims/s", naive, ours / naive, holograms=n_holo, target=20000)


def bench_claims_journaled(n_holo: int = 200, cycles: int = 2_000) -> None:
    with tempfile.TemporaryDirectory() as d:
        store = Store(Path(d) / "ours.db")
        c = _table(n_holo, CoordinatorConfig(claim_window_s=0.0))
        evs = claim_cycles(n_holo, cycles)
        t0 = time.perf_counter()
        for ev in evs:
            store.write(c.handle(ev, 1.0))
        ours = 2 * cycles / (time.perf_counter() - t0)
        store.close()

        import sqlite3

        db = sqlite3.connect(str(Path(d) / "naive.db"), isolation_level=None)
        db.execute("PRAGMA synchronous=FULL")
        db.execute("CREATE TABLE events (id INTEGER PRIMARY KEY, body TEXT)")
        c2 = _table(n_holo, CoordinatorConfig(claim_window_s=0.0))
        n_naive = min(len(evs), 600)
        t0 = time.perf_counter()
        for ev in evs[:n_naive]:
            c2.handle(ev, 1.0)
            db.execute("BEGIN")
            db.execute("INSERT INTO events (body) VALUES (?)", (repr(ev),))
            db.execute("COMMIT")
        naive = (2 * n_naive / 3) / (time.perf_counter() - t0)
        db.close()
    emit("claims_per_s_journaled", ours, "claims/s", naive, ours / naive, holograms=n_holo)


# --------------------------------------------------------------------------- processes


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def client(port: int) -> ZenohBus:
    return open_bus(WS, ZenohSettings(mode="client", connect=(f"tcp/127.0.0.1:{port}",), multicast_scouting=False))


def node(kind: str, node_id: str, port: int, params: dict[str, Any]) -> subprocess.Popen[bytes]:
    cmd = [
        sys.executable, "-m", "sarw_edge", "node", kind, "--id", node_id, "--workspace", WS,
        "--params", json.dumps(params), "--mode", "client", "--connect", f"tcp/127.0.0.1:{port}",
        "--no-multicast-scouting",
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def stop(p: subprocess.Popen[bytes]) -> None:
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


def wait(pred: Callable[[], bool], timeout: float, bus: ZenohBus | None = None) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        if bus is not None:
            bus.inbox.drain(timeout=0.01)
        else:
            time.sleep(0.01)
    return pred()


@contextlib.contextmanager
def network() -> Iterator[tuple[int, ZenohBus]]:
    port = free_port()
    router = open_bus(WS, ZenohSettings(mode="router", listen=(f"tcp/127.0.0.1:{port}",), multicast_scouting=False))
    bus = client(port)
    try:
        yield port, bus
    finally:
        bus.close()
        router.close()


def _coordinator(port: int, d: str, n: int, **kw: Any) -> subprocess.Popen[bytes]:
    holos = [
        {"id": f"h{i}", "model": "tomato", "position": [float(i % 40) * 0.2, float(i // 40) * 0.2, 0.0]}
        for i in range(n)
    ]
    return node("coordinator", "coord", port, {"db": str(Path(d) / "c.db"), "holograms": holos, **kw})


def _snapshot_ready(bus: ZenohBus, n: int) -> bool:
    for _, f in bus.query(keys.key(WS, "coord.snapshot"), None, timeout=1.0):
        if isinstance(f, HologramStates) and len(f.states) >= n:
            return True
    return False


def _claim(bus: ZenohBus, hid: str, agent: str, token: str) -> Frame | None:
    frame = OwnershipClaim(Header(time.time(), "map", agent, 0), hid, agent, AgentKind.ROBOT, token)
    for _, f in bus.query(keys.key(WS, "coord.claim", hologram_id=hid, agent_id=agent), frame, timeout=2.0):
        return f
    return None


def bench_claim_rtt(samples: int = 400) -> None:
    with tempfile.TemporaryDirectory() as d, network() as (port, bus):
        coord = _coordinator(port, d, 1, claim_window_ms=0.0)
        try:
            assert wait(lambda: _snapshot_ready(bus, 1), 60), "coordinator did not start"
            token = keys.key(WS, "live", device_id="bench", node_id="agent", incarnation="i1")
            bus.declare_token(token)
            time.sleep(0.3)
            rtts = []
            key_rel = keys.key(WS, "coord.release", hologram_id="h0", agent_id="agent")
            for i in range(samples + 20):
                t0 = time.perf_counter()
                got = _claim(bus, "h0", "agent", token)
                dt = time.perf_counter() - t0
                assert isinstance(got, OwnershipGrant), got
                bus.query(key_rel, OwnershipRelease(Header(), "h0", "agent"), timeout=2.0)
                if i >= 20:
                    rtts.append(dt * 1000.0)
        finally:
            stop(coord)
    a = np.array(rtts)
    emit(
        "claim_rtt_p99_ms", float(np.percentile(a, 99)), "ms", p50=round(float(np.percentile(a, 50)), 4), samples=len(a)
    )


def bench_release_on_kill(repeats: int = 3) -> None:
    times = []
    with tempfile.TemporaryDirectory() as d, network() as (port, bus):
        coord = _coordinator(port, d, 1, claim_window_ms=0.0)
        events: list[tuple[float, Frame]] = []
        bus.subscribe(keys.pattern(WS, "coord.ownership"), lambda k, f: events.append((time.perf_counter(), f)))
        try:
            assert wait(lambda: _snapshot_ready(bus, 1), 60), "coordinator did not start"
            for r in range(repeats):
                agent = f"holder{r}"
                p = node("claimer", agent, port, {"hologram": "h0"})
                try:
                    granted = wait(
                        lambda a=agent: any(isinstance(f, OwnershipGrant) and f.agent_id == a for _, f in events),
                        60,
                        bus,
                    )  # type: ignore[misc]
                    assert granted, "holder never got the grant"
                    time.sleep(0.2)
                    t0 = time.perf_counter()
                    p.send_signal(signal.SIGKILL)

                    def released(a: str = agent) -> bool:
                        return any(isinstance(f, OwnershipRelease) and f.agent_id == a for _, f in events)

                    assert wait(released, 30, bus), "no release after the kill"
                    t1 = next(t for t, f in events if isinstance(f, OwnershipRelease) and f.agent_id == agent)
                    times.append((t1 - t0) * 1000.0)
                finally:
                    stop(p)
        finally:
            stop(coord)
    emit(
        "release_on_kill_ms",
        float(np.median(times)),
        "ms",
        max=round(max(times), 3),
        repeats=len(times),
        target_ms=1000,
    )


def _subscriber(port: int, seconds: float, out: str) -> int:
    """The fan-out receiver (its own process): latency of each state from the
    wall-clock send time that the mover put in the pose's x."""
    bus = client(port)
    lat: list[float] = []
    hop: list[float] = []
    ready = Path(out + ".ready")

    def on_states(key: str, f: HologramStates) -> None:
        now = time.time()
        if not f.snapshot:
            lat.extend((now - s.pose.position[0]) * 1000.0 for s in f.states if s.pose.position[0] > 1e9)
            hop.append((now - f.header.stamp) * 1000.0)

    bus.subscribe(keys.key(WS, "holograms.state"), on_states, HologramStates)
    ready.write_text("ok")
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        bus.inbox.drain(timeout=0.05)
    bus.close()
    Path(out).write_text(json.dumps(lat))
    Path(out + ".hop").write_text(json.dumps(hop))
    return 0


def _fanout_run(n: int, rate_hz: float, seconds: float, batched: bool) -> tuple[list[float], list[float]]:
    """Latencies (ms) of every state received, and of each batch from its publication."""
    with tempfile.TemporaryDirectory() as d, network() as (port, bus):
        coord = _coordinator(port, d, n, claim_window_ms=0.0, keepalive_hz=1.0)
        sub: subprocess.Popen[bytes] | None = None
        try:
            assert wait(lambda: _snapshot_ready(bus, n), 120), "coordinator did not start"
            token = keys.key(WS, "live", device_id="bench", node_id="mover", incarnation="i1")
            bus.declare_token(token)
            time.sleep(0.3)
            for i in range(n):
                assert isinstance(_claim(bus, f"h{i}", "mover", token), OwnershipGrant)
            out = str(Path(d) / "lat.json")
            env = {**os.environ, "PYTHONPATH": str(REPO)}
            cmd = [sys.executable, __file__, "--subscriber", str(port), str(seconds + 4.0), out]
            sub = subprocess.Popen(cmd, cwd=REPO, env=env)
            assert wait(lambda: Path(out + ".ready").exists(), 60), "subscriber did not start"
            time.sleep(0.5)
            move_keys = [keys.key(WS, "hologram.move", hologram_id=f"h{i}", agent_id="mover") for i in range(n)]
            batch_key = keys.key(WS, "holograms.move", agent_id="mover")
            period = 1.0 / rate_hz
            t_next = time.perf_counter()
            for k in range(1, int(seconds * rate_hz) + 1):
                # the send time rides in x: the receiver is another process
                if batched:
                    t = time.time()
                    moves = [HologramPose(f"h{i}", "mover", Pose((t, float(i), float(k)))) for i in range(n)]
                    bus.publish(batch_key, HologramMoves(Header(t), moves))
                else:
                    for i in range(n):
                        pose = Pose((time.time(), float(i), float(k)))
                        bus.publish(move_keys[i], HologramMove(Header(), f"h{i}", "mover", pose))
                t_next += period
                time.sleep(max(0.0, t_next - time.perf_counter()))
            sub.wait(60)
            return json.loads(Path(out).read_text()), json.loads(Path(out + ".hop").read_text())
        finally:
            if sub is not None:
                stop(sub)
            stop(coord)


def bench_fanout(n: int = 1000, rate_hz: float = 30.0, seconds: float = 5.0) -> None:
    lat, hop = _fanout_run(n, rate_hz, seconds, batched=True)
    base, _ = _fanout_run(n, rate_hz, seconds, batched=False)
    a = np.array(lat) if lat else np.array([np.nan])
    b = np.array(base) if base else np.array([np.nan])
    ours, naive = float(np.percentile(a, 99)), float(np.percentile(b, 99))
    emit(
        "fanout_1000_p99_ms",
        ours,
        "ms",
        naive,
        naive / ours,
        p50=round(float(np.percentile(a, 50)), 3),
        states_per_s=round(len(lat) / seconds, 1),
        publish_to_receive_p99_ms=round(float(np.percentile(hop, 99)), 3) if hop else None,
        baseline_p50=round(float(np.percentile(b, 50)), 3),
        baseline_states_per_s=round(len(base) / seconds, 1),
        moves_per_s=n * rate_hz,
        note="move sent -> its state received in another process; ours: the mover sends one HologramMoves "
        "per frame; baseline: 1000 HologramMove messages per frame",
    )


BENCHES: dict[str, Callable[[], None]] = {
    "claims_per_s": bench_claims,
    "claims_per_s_journaled": bench_claims_journaled,
    "claim_rtt_p99_ms": bench_claim_rtt,
    "release_on_kill_ms": bench_release_on_kill,
    "fanout_1000_p99_ms": bench_fanout,
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--only", choices=sorted(BENCHES), action="append")
    ap.add_argument("--subscriber", nargs=3, metavar=("PORT", "SECONDS", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.subscriber:
        return _subscriber(int(args.subscriber[0]), float(args.subscriber[1]), args.subscriber[2])
    for name in args.only or list(BENCHES):
        BENCHES[name]()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
