"""Benchmark of the gateway under an abusive client: memory with a client that
stops reading.

    .venv/bin/python tools/bench/gateway_faults.py [--seconds 15] [--baseline-tree DIR]

Starts a zenoh router in this process and one gateway process
(``python -m sarw_edge node gateway``, default parameters). A client
subscribes to ``/big`` and never reads again (a bare socket with a small
receive buffer, as an app that hangs); another publishes 1 MB messages on
``/big`` at 40 Hz (40 MB/s offered). Prints one JSON object per line:

* ``gateway_slow_client_rss_mb``: how much the gateway process's resident
  memory grew (its peak during the run over its size before the flood), with
  how the slow client ended (``slow_client``: closed by the gateway, or still
  connected) and the peak of the gateway's own count of queued bytes (from
  its health frames, 5 Hz). Goal:
  under 64 MB. With ``--baseline-tree DIR`` (a checkout of an earlier commit,
  e.g. a ``git worktree`` of main), the same run against that tree's gateway
  follows, as ``baseline`` and ``ratio`` (baseline growth / ours: above 1 is
  better).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import time
from pathlib import Path
from typing import Any

from websockets.asyncio.client import connect

from sarw_edge.bus.zenoh_bus import ZenohSettings, open_bus
from sarw_edge.protocol import keys
from sarw_testkit.procs import free_port, listening, node_command, wait_for
from sarw_testkit.rawws import RawClient

REPO = Path(__file__).resolve().parents[2]

WS = "benchf"
MB = 1_000_000
#: the gateway's ``queued_bytes`` counter, from each health frame of a run
QUEUED: list[float] = []
#: the gateway's ``behind_closed`` counter (connections it closed for falling behind)
CLOSED: list[float] = []


def wait_port(port: int, timeout: float = 30.0) -> None:
    if not wait_for(lambda: listening(port), timeout):
        raise SystemExit(f"port {port} did not open")


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return 0.0


def non_reader(port: int, topic: str) -> socket.socket:
    """A WebSocket client that subscribes to ``topic`` and never reads."""
    c = RawClient(port)
    c.send({"op": "subscribe", "topic": topic})
    return c.sock


async def flood(port: int, pid: int, seconds: float, rate: float, health: Any) -> dict[str, Any]:
    slow = non_reader(port, "/big")
    await asyncio.sleep(1.0)
    start = rss_mb(pid)
    peak = start
    text = json.dumps({"op": "publish", "topic": "/big", "msg": {"data": "x" * MB}})
    async with connect(f"ws://127.0.0.1:{port}", compression=None, max_size=None) as pub:
        t0 = time.perf_counter()
        i = 0
        while time.perf_counter() - t0 < seconds:
            await pub.send(text)
            i += 1
            peak = max(peak, rss_mb(pid))
            health.inbox.drain()
            await asyncio.sleep(max(0.0, t0 + i / rate - time.perf_counter()))
        end = rss_mb(pid)
        await asyncio.sleep(1.0)  # the last health frame
        health.inbox.drain()
    slow.close()
    return {
        "growth": peak - start,
        "start_mb": round(start, 1),
        "peak_mb": round(peak, 1),
        "end_mb": round(end, 1),
        "offered_mb_per_s": round(i * MB / seconds / 1e6, 1),
        "slow_client": "closed by the gateway (fell behind)" if max(CLOSED, default=0.0) > 0 else "not closed",
        "queued_bytes_peak_mb": round(max(QUEUED, default=0.0) / 1e6, 1) if QUEUED else None,
    }


def run(tree: Path, seconds: float, rate: float) -> dict[str, Any]:
    zport, port = free_port(), free_port()
    router = open_bus(WS, ZenohSettings(mode="router", listen=(f"tcp/127.0.0.1:{zport}",), multicast_scouting=False))
    cmd = node_command("gateway", "gw", zport, {"port": port}, workspace=WS, mode="peer", health_hz=5)
    QUEUED.clear()
    CLOSED.clear()

    def on_health(key: str, f: Any) -> None:
        QUEUED.append(f.counters.get("queued_bytes", 0.0))
        CLOSED.append(f.counters.get("behind_closed", 0.0))

    router.subscribe(keys.pattern(WS, "health"), on_health)
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.Popen(cmd, cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_port(port)
        time.sleep(1.0)
        got = asyncio.run(flood(port, proc.pid, seconds, rate, router))
        if not any(QUEUED):
            got["queued_bytes_peak_mb"] = None  # a gateway that does not count them
        return got
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        router.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else "")
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--rate", type=float, default=40.0, help="1 MB messages per second")
    ap.add_argument("--baseline-tree", type=Path, default=None, help="a checkout whose gateway is the baseline")
    args = ap.parse_args()
    ours = run(REPO, args.seconds, args.rate)
    extra: dict[str, Any] = {k: v for k, v in ours.items() if k != "growth"}
    if args.baseline_tree is not None:
        base = run(args.baseline_tree.resolve(), args.seconds, args.rate)
        extra.update(
            baseline=round(base["growth"], 1),
            ratio=round(base["growth"] / max(ours["growth"], 1.0), 2),
            baseline_slow_client=base["slow_client"],
            baseline_tree=str(args.baseline_tree),
        )
    print(
        json.dumps({"name": "gateway_slow_client_rss_mb", "value": round(ours["growth"], 1), "unit": "MB", **extra}),
        flush=True,
    )


if __name__ == "__main__":
    main()
