"""Benchmarks of surviving faults. One JSON object per line.

* ``coordinator_recovery_ms``: ``sarw-edge up`` of a device whose coordinator
  (the shipped settings: no ``db``, six holograms preloaded) is killed with
  SIGKILL: from the kill to the first table snapshot of its new incarnation,
  as a subscriber sees it (the supervisor's restart delay, 0.5 s by default,
  included). One kill per device run (a second one within the supervisor's
  ``stable_s`` would double the delay); median of ``--runs``.
* ``release_after_outage_ms``: a holder (a ``claimer`` process) puts its
  hologram down while the coordinator (journaled, ``db``) is down; the
  coordinator is started again: from its first snapshot to the hologram
  shown free (the release's effect). ``release_outage_total_ms``: from the
  release to its effect, the outage included. ``value`` is null when the
  release never takes effect (``lost``: the restored lease stays with the
  live holder).
* ``journal_pose_lag_ms``: a ``claimer`` process carries a hologram at
  ``SPEED`` m/s (moves at 30 Hz) while the coordinator (journaled, ``db``,
  the default ``flush_interval_ms`` and ``tick_hz``) is killed with SIGKILL:
  how far the journal's pose is behind the last pose the coordinator
  published, in seconds of carrying (what a restart restores of the last
  moves, before the holder's next one); the largest of ``--runs``, with the
  median and each run. Kills fall at different times after the carry starts.

All use only what every version of sarw-edge has, so the same file, copied
into another checkout, measures that checkout as a baseline.

Run: ``.venv/bin/python tools/bench/faults.py`` (``--only NAME``, ``--runs N``).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from sarw_edge.bus.zenoh_bus import ZenohBus
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import HologramStates, NodePresence
from sarw_testkit.procs import (
    free_port,
    kill_all,
    listening,
    open_test_bus,
    spawn_node,
    wait_for,
    zenoh_router,
)

REPO = Path(__file__).resolve().parents[2]

WS = "bfaults"
#: the holograms of deploy/sim.yaml
HOLOGRAMS = [
    {"id": "bottle", "model": "bottle", "position": [2.62, 1.0, 0.9]},
    {"id": "roman_tomato", "model": "roman_tomato", "position": [2.0, -2.8, 0.0]},
    {"id": "apple", "model": "apple", "position": [-1.5, 2.26, 0.5]},
    {"id": "carrot", "model": "carrot", "position": [-2.5, -2.8, 0.0]},
    {"id": "tomato", "model": "tomato", "position": [-3.1, -0.5, 2.0]},
    {"id": "cabbage", "model": "cabbage", "position": [2.2, 3.17, 0.0]},
]


def emit(name: str, value: float | None, unit: str, **extra: Any) -> None:
    out: dict[str, Any] = {"name": name, "value": None if value is None else round(value, 1), "unit": unit}
    out.update(extra)
    print(json.dumps(out), flush=True)


def _pid_of(bus: ZenohBus, node: str) -> int:
    for _k, f in bus.query(keys.pattern(WS, "presence"), None, timeout=2.0):
        if isinstance(f, NodePresence) and f.node_id == node:
            return f.pid
    return 0


def recovery_once(tmp: Path) -> float:
    port = free_port()
    dev = tmp / f"dev{port}.yaml"
    holos = json.dumps(HOLOGRAMS)
    dev.write_text(
        f"workspace: {WS}\ndevice: d\nzenoh:\n  listen: [tcp/127.0.0.1:{port}]\nnodes:\n"
        f"  - id: coordinator\n    kind: coordinator\n    params: {{tick_hz: 50.0, holograms: {holos}}}\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    up = subprocess.Popen(
        [sys.executable, "-m", "sarw_edge", "up", str(dev)],
        cwd=tmp,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        if not wait_for(lambda: listening(port), 60):
            raise RuntimeError("the device did not come up")
        with open_test_bus(port, WS) as bus:
            snaps: list[float] = []
            last_seq = [0]

            def on_states(key: str, f: HologramStates) -> None:
                # a new incarnation numbers its frames from 1 again: a frame of the
                # killed one still in the inbox is not the new one's
                if f.header.seq < last_seq[0] and f.snapshot:
                    snaps.append(time.monotonic())
                last_seq[0] = f.header.seq

            bus.subscribe(keys.pattern(WS, "holograms.state"), on_states, HologramStates)
            pid = 0

            def up_and_known() -> bool:
                nonlocal pid
                pid = pid or _pid_of(bus, "coordinator")
                return bool(pid)

            if not wait_for(up_and_known, 60, drain=bus):
                raise RuntimeError("no coordinator")
            wait_for(lambda: False, 1.0, drain=bus)
            bus.inbox.drain()
            os.kill(pid, signal.SIGKILL)
            t0 = time.monotonic()
            if not wait_for(lambda: any(t > t0 for t in snaps), 60, drain=bus):
                raise RuntimeError("the coordinator did not come back")
            return (min(t for t in snaps if t > t0) - t0) * 1000.0
    finally:
        os.killpg(up.pid, signal.SIGKILL)
        up.wait()


def bench_recovery(runs: int) -> None:
    with tempfile.TemporaryDirectory() as d:
        got = [recovery_once(Path(d)) for _ in range(runs)]
    emit("coordinator_recovery_ms", statistics.median(got), "ms", runs=[round(x) for x in got])


def release_once(tmp: Path) -> tuple[float | None, float | None]:
    port = free_port()
    db = tmp / f"c{port}.db"
    params = {"db": str(db), "holograms": HOLOGRAMS[:1], "restart_grace_s": 3.0}
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:
        try:
            owner: dict[str, str] = {}
            events: list[tuple[float, str, bool]] = []  # (time, owner, snapshot)

            def on_states(key: str, f: HologramStates) -> None:
                for s in f.states:
                    if s.hologram_id == "bottle":
                        owner["bottle"] = s.owner
                        events.append((time.monotonic(), s.owner, f.snapshot))

            bus.subscribe(keys.pattern(WS, "holograms.state"), on_states, HologramStates)
            coord = spawn_node("coordinator", "coord", port, params, WS)
            if not wait_for(lambda: "bottle" in owner, 60, drain=bus):
                raise RuntimeError("no coordinator")
            hold_s = 2.0
            spawn_node("claimer", "r1", port, {"hologram": "bottle", "release_after_s": hold_s}, WS)
            if not wait_for(lambda: owner.get("bottle") == "r1", 60, drain=bus):
                raise RuntimeError("no grant")
            t_grant = time.monotonic()
            coord.send_signal(signal.SIGKILL)
            coord.wait()
            wait_for(lambda: False, hold_s + 0.5, drain=bus)  # the holder releases meanwhile
            t_release = t_grant + hold_s
            t_restart = time.monotonic()
            spawn_node("coordinator", "coord", port, params, WS)
            if not wait_for(lambda: any(t > t_restart and snap for t, _o, snap in events), 60, drain=bus):
                raise RuntimeError("the coordinator did not come back")
            t_back = min(t for t, _o, snap in events if t > t_restart and snap)
            wait_for(lambda: any(t > t_restart and o == "" for t, o, _s in events), 10, drain=bus)
            freed = [t for t, o, _s in events if t > t_restart and o == ""]
            if not freed:
                return None, None
            return (max(0.0, freed[0] - t_back)) * 1000.0, (freed[0] - t_release) * 1000.0
        finally:
            kill_all()


def bench_release(runs: int) -> None:
    with tempfile.TemporaryDirectory() as d:
        got = [release_once(Path(d)) for _ in range(runs)]
    after = [a for a, _ in got if a is not None]
    total = [t for _, t in got if t is not None]
    lost = len(got) - len(after)
    emit("release_after_outage_ms", statistics.median(after) if after else None, "ms", lost=lost, runs=len(got))
    emit("release_outage_total_ms", statistics.median(total) if total else None, "ms", lost=lost, runs=len(got))


SPEED = 0.5


def pose_lag_once(tmp: Path, wait_s: float) -> float:
    port = free_port()
    db = tmp / f"c{port}.db"
    params = {"db": str(db), "holograms": [{"id": "h", "model": "tomato", "position": [0.0, 0.0, 0.0]}]}
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:
        try:
            last: dict[str, float] = {}

            def on_states(key: str, f: HologramStates) -> None:
                for s in f.states:
                    if s.hologram_id == "h":
                        last["x"] = s.pose.position[0]

            bus.subscribe(keys.pattern(WS, "holograms.state"), on_states, HologramStates)
            coord = spawn_node("coordinator", "coord", port, params, WS)
            spawn_node("claimer", "r1", port, {"hologram": "h", "speed": SPEED, "carry_hz": 30.0}, WS)
            if not wait_for(lambda: last.get("x", 0.0) > 0.3, 60, drain=bus):
                raise RuntimeError("no carry")
            wait_for(lambda: False, wait_s, drain=bus)
            coord.send_signal(signal.SIGKILL)
            coord.wait()
            wait_for(lambda: False, 0.3, drain=bus)  # what was published before the kill
            con = sqlite3.connect(db)
            try:
                (x,) = con.execute("SELECT px FROM holograms WHERE hologram_id='h'").fetchone()
            finally:
                con.close()
            return max(0.0, last["x"] - float(x)) / SPEED * 1000.0
        finally:
            kill_all()


def bench_pose_lag(runs: int) -> None:
    with tempfile.TemporaryDirectory() as d:
        got = [pose_lag_once(Path(d), 0.3 + 0.037 * i) for i in range(runs)]
    emit(
        "journal_pose_lag_ms",
        max(got),
        "ms",
        median=round(statistics.median(got), 1),
        runs=[round(x) for x in got],
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["coordinator_recovery_ms", "release_after_outage_ms", "journal_pose_lag_ms"])
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args(argv)
    if args.only in (None, "coordinator_recovery_ms"):
        bench_recovery(args.runs)
    if args.only in (None, "release_after_outage_ms"):
        bench_release(args.runs)
    if args.only in (None, "journal_pose_lag_ms"):
        bench_pose_lag(args.runs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
