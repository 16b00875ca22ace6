"""The live game over real processes: ``sarw-edge up`` of a device file that
plays the compact scenario ends by itself, exit 0, every hologram collected,
and survives the fault drills on the way (one game shared by the drills):

* kill -9 of the coordinator while the robot carries a hologram (the device
  file names no ``db``: the coordinator journals in the run's temporary
  file): the new incarnation (epoch 2) has the table as it was, the carried
  hologram where it was carried to (not back at its start), and every mirror
  follows it;
* kill -9 of the robot agent while it holds a hologram: the supervisor starts
  a new incarnation, which asks the referee, finds the game running and plays
  on; the supervisor's report keeps both incarnations of both nodes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sarw_edge.apps.study.layout import device_file
from sarw_edge.coordinator.mirror import TableMirror
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import HologramStates, NodeHealth
from sarw_edge.runtime.inspect import reports
from sarw_edge.workspace.files import load_scenario
from sarw_testkit.procs import REPO, free_port, listening, open_test_bus, wait_for


def _pid(bus: Any, ws: str, node: str) -> int:
    for dev in reports(bus, ws):
        for n in dev.nodes:
            if n.node_id == node and n.incarnations and not n.incarnations[-1].exit:
                return n.incarnations[-1].pid
    return 0


def test_sarw_edge_up_plays_a_game_through_its_faults_and_stops(tmp_path: Path) -> None:
    sc = load_scenario("compact-1h1r")
    port = free_port()
    ws = f"live{port}"
    dev = device_file(sc, "compact-1h1r", listen=f"tcp/127.0.0.1:{port}", workspace=ws, time_limit_s=240.0)
    dev["supervisor"] = {"backoff_initial_s": 0.2}
    for n in dev["nodes"]:
        if n["kind"] in ("coordinator", "robot-agent"):
            n["health_hz"] = 5.0
    assert not any("db" in n["params"] for n in dev["nodes"] if n["kind"] == "coordinator")
    path = tmp_path / "game.yaml"
    path.write_text(yaml.safe_dump(dev, sort_keys=False))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    log = tmp_path / "up.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "sarw_edge", "up", str(path)],
            cwd=tmp_path,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    start = {h.id: np.asarray(h.position) for h in sc.holograms}
    health: dict[str, NodeHealth] = {}
    mirror = TableMirror()
    try:
        assert wait_for(lambda: listening(port) or proc.poll() is not None, 60), log.read_text()
        with open_test_bus(port, ws) as bus:
            bus.subscribe(keys.pattern(ws, "health"), lambda k, f: health.__setitem__(f.node_id, f), NodeHealth)
            bus.subscribe(keys.pattern(ws, "holograms.state"), lambda k, f: mirror.apply(f), HologramStates)

            def carrying() -> bool:
                h = health.get("agent-r1")
                return h is not None and h.counters.get("phase_carry") == 1.0

            def why() -> str:
                return log.read_text()[-4000:]

            grants: dict[str, int] = {}

            def carried_away() -> str:
                """A hologram r1 holds and has carried for a while (a dozen moves:
                several journal flushes), away from its start (a reset would show)."""
                for s in mirror.states.values():
                    if s.owner != "r1":
                        grants.pop(s.hologram_id, None)
                        continue
                    first = grants.setdefault(s.hologram_id, s.version)
                    moved = np.linalg.norm(np.asarray(s.pose.position) - start[s.hologram_id])
                    if moved > 0.1 and s.version >= first + 12:
                        return s.hologram_id
                return ""

            assert wait_for(lambda: carrying() and bool(carried_away()), 150, drain=bus), why()
            carried = carried_away()
            coord_pid = _pid(bus, ws, "coordinator")
            assert coord_pid and mirror.epoch == 1, why()
            os.kill(coord_pid, signal.SIGKILL)

            def back() -> bool:
                h = health.get("coordinator")
                return mirror.epoch == 2 and h is not None and h.counters.get("epoch") == 2.0

            assert wait_for(back, 60, drain=bus), why()
            st = mirror.states[carried]
            # the table is the one the journal kept: carried away from its start, still r1's (or put down)
            assert np.linalg.norm(np.asarray(st.pose.position) - start[carried]) > 0.05, st
            assert st.owner in ("r1", ""), st
            assert len(mirror.states) == len(sc.holograms)
            # r1's lease is alive: its moves apply to the new incarnation (the newest held through the outage first)
            v_back = st.version

            def moving_again() -> bool:
                s = mirror.states[carried]
                return s.version > v_back and (s.owner == "r1" or s.owner == "")

            assert wait_for(moving_again, 30, drain=bus), (mirror.states[carried], why())

            # the robot agent dies while it holds a hologram; its new incarnation plays on
            assert wait_for(carrying, 120, drain=bus), why()
            first = health["agent-r1"].incarnation
            os.kill(_pid(bus, ws, "agent-r1"), signal.SIGKILL)

            def rejoined() -> bool:
                h = health.get("agent-r1")
                return h is not None and h.incarnation != first and h.counters.get("active") == 1.0

            assert wait_for(rejoined, 60, drain=bus), why()
            assert health["agent-r1"].counters.get("game_joined_running") == 1.0

            # what `sarw-edge status` prints under "supervised" (its text form: tests/runtime/test_up.py)
            (report,) = reports(bus, ws)
            nodes = {n.node_id: n for n in report.nodes}
            for nid in ("coordinator", "agent-r1"):
                n = nodes[nid]
                assert n.state == "running" and n.restarts == 1, n
                assert [i.exit.split(" (")[0] for i in n.incarnations] == ["killed by SIGKILL", ""], n
        proc.wait(timeout=240)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = log.read_text()
    assert proc.returncode == 0, text[-3000:]
    assert "game started" in text
    assert "4/4 collected, complete" in text, text[-3000:]
    assert "stopping device" in text
