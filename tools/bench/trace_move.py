"""Where a headset's move spends its time, step by step, in each process.

    .venv/bin/python tools/bench/trace_move.py [--seconds 6] [--out DIR]

Runs ``e2e_move_p99_ms``'s deployment (``tools/bench/gateway.py``: a
coordinator and two gateways as node processes, a headset app on each gateway,
a zenoh subscriber of the coordinator's states) with trace points in the node
processes (``tools/bench/trace_site``: a ``time.perf_counter_ns`` line at each
step; one clock for every process on one machine), moves a hologram at 100
Hz, and follows each move through the steps below. Prints one JSON object per
line: ``move_step_us`` per step (the median of that step, its p90 and p99, and
the median time since the headset app sent the move), then
``move_traced_p99_ms``, the whole way with the trace points on (they cost a
few microseconds each). A step that never follows its predecessor within 8 ms
drops that move from the figures (``moves`` says how many were followed).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import gateway as bench
import numpy as np

from sarw_edge.bus.zenoh_bus import ZenohSettings, open_bus
from sarw_testkit.procs import stop_process

SITE = Path(__file__).resolve().parent / "trace_site"

#: (process, trace point, a part of its key): a move's way, in order
STEPS: tuple[tuple[str, str, str], ...] = (
    ("bench", "sent", ""),
    ("gwa", "socket-read", ""),
    ("gwa", "client-message", ""),
    ("gwa", "node-handler", ""),
    ("gwa", "put", "/move/"),
    ("gwa", "put-done", "/move/"),
    ("coord", "received", "/move/"),
    ("coord", "put", "holograms/state"),
    ("coord", "put-done", "holograms/state"),
    ("gwb", "received", "holograms/state"),
    ("gwb", "states-handler", ""),
    ("gwb", "to-hub", ""),
    ("gwb", "hub-call", ""),
    ("gwb", "socket-send", ""),
    ("bench", "headset", ""),
)

Event = tuple[int, str, str, str]  # (ns, process, point, key)


def read_events(prefix: str, pids: dict[int, str], stamps: dict[str, dict[float, float]]) -> list[Event]:
    events: list[Event] = []
    for pid, name in pids.items():
        path = Path(f"{prefix}.{pid}")
        if not path.exists():
            continue
        for line in path.read_text().splitlines():
            t, point, key, _thread = line.split(" ", 3)
            if point == "patch-failed":
                print(f"trace point not installed: {key} (renamed?)", file=sys.stderr)
            events.append((int(t), name, point, key))
    for point in ("sent", "headset"):
        events += [(int(t * 1e9), "bench", point, str(x)) for x, t in stamps[point].items()]
    events.sort()
    return events


def follow(events: list[Event]) -> np.ndarray:
    """Per move (a row), the time of each step since it was sent (us)."""
    rows = []
    for i, (t0, proc, point, _key) in enumerate(events):
        if (proc, point) != ("bench", "sent"):
            continue
        row, j = [0.0], i
        for name, want, part in STEPS[1:]:
            j += 1
            while j < len(events) and events[j][0] - t0 < 8_000_000:
                e = events[j]
                if e[1] == name and e[2] == want and part in e[3]:
                    break
                j += 1
            else:
                break
            row.append((events[j][0] - t0) / 1e3)
        if len(row) == len(STEPS):
            rows.append(row)
    return np.array(rows[20:])  # the first moves wait for the claim


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else "")
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--out", type=Path, default=None, help="keep the trace files here (default: a temporary folder)")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="sarw-trace-"))
    out.mkdir(parents=True, exist_ok=True)
    prefix = str(out / "trace")
    bench.NODE_ENV = {"PYTHONPATH": f"{SITE}{os.pathsep}{bench.REPO}", "SARW_TRACE": prefix}
    zport, port_a, port_b = bench.free_port(), bench.free_port(), bench.free_port()
    router = open_bus(
        bench.WS, ZenohSettings(mode="router", listen=(f"tcp/127.0.0.1:{zport}",), multicast_scouting=False)
    )
    holos = [{"id": "h1", "model": "tomato"}, {"id": "h2", "model": "apple"}]
    alice = [{"human_id": "alice"}]
    procs = {
        "coord": bench.spawn_node("coordinator", "coord", zport, {"holograms": holos, "keepalive_hz": 1}),
        "gwa": bench.spawn_node("gateway", "gwa", zport, {"port": port_a, "headsets": alice}),
        "gwb": bench.spawn_node("gateway", "gwb", zport, {"port": port_b, "headsets": [*alice, {"human_id": "bob"}]}),
    }
    stamps: dict[str, dict[float, float]] = {}
    try:
        bench.wait_port(port_a)
        bench.wait_port(port_b)
        time.sleep(1.0)
        result = asyncio.run(bench.headset_move(port_a, port_b, zport, args.seconds, stamps))
    finally:
        for p in procs.values():
            stop_process(p)
        router.close()
    rows = follow(read_events(prefix, {p.pid: name for name, p in procs.items()}, stamps))
    if not len(rows):
        raise SystemExit(f"no move was followed through every step (trace files in {out})")
    for k in range(1, len(STEPS)):
        step = rows[:, k] - rows[:, k - 1]
        name, point, _part = STEPS[k]
        line: dict[str, Any] = {"name": "move_step_us", "value": round(float(np.median(step)), 1), "unit": "us"}
        line |= {"step": f"{name} {point}", "p90_us": round(float(np.percentile(step, 90)), 1)}
        line |= {
            "p99_us": round(float(np.percentile(step, 99)), 1),
            "since_sent_us": round(float(np.median(rows[:, k])), 1),
        }
        print(json.dumps(line), flush=True)
    every = result["every"]
    print(
        json.dumps(
            {
                "name": "move_traced_p99_ms",
                "value": round(float(np.percentile(every, 99)), 3),
                "unit": "ms",
                "p50_ms": round(float(np.median(every)), 3),
                "moves": len(rows),
                "trace": str(out),
                "load": round(os.getloadavg()[0], 2),
            }
        ),
        flush=True,
    )


if __name__ == "__main__":
    main()
