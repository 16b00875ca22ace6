"""`sarw-edge up` with real node processes: restart after SIGKILL, a new
incarnation in `status --json`, clean stop on SIGTERM, device stop on finish."""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

from sarw_edge.runtime.inspect import gather
from sarw_testkit.procs import (
    children_of,
    free_port,
    listening,
    open_test_bus,
    process_log,
    sarw_edge,
    spawn,
    stop_process,
    wait_for,
)

WS = "upt"


def device_file(tmp_path: Path, port: int, nodes: str) -> Path:
    p = tmp_path / "device.yaml"
    p.write_text(
        f"workspace: {WS}\ndevice: box\n"
        f"zenoh:\n  listen: [tcp/127.0.0.1:{port}]\n"
        "supervisor: {backoff_initial_s: 0.2, backoff_max_s: 1.0, grace_s: 5}\n"
        f"nodes:\n{nodes}"
    )
    return p


def cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")
    except OSError:
        return []


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0] != "Z"


def test_up_restarts_a_killed_node_with_a_new_incarnation(tmp_path: Path) -> None:
    port = free_port()
    nodes = (
        "  - {id: e1, kind: echo, params: {rate_hz: 10}, health_hz: 5}\n"
        "  - {id: e2, kind: echo, params: {rate_hz: 10}, health_hz: 5}\n"
    )
    up = spawn([sys.executable, "-m", "sarw_edge", "up", str(device_file(tmp_path, port, nodes))], "up")
    try:
        assert wait_for(lambda: len(children_of(up.pid)) == 2 or up.poll() is not None, 30), process_log(up)
        assert up.poll() is None, process_log(up)
        with open_test_bus(port, WS) as bus:
            state: dict[str, dict[str, str]] = {}

            def healthy(n: int = 2) -> bool:
                live = gather(bus, WS, 0.5)
                state["now"] = {x.node: x.incarnation for x in live if x.health is not None}
                return len(state["now"]) == n

            assert wait_for(healthy, 30), process_log(up)
            before = dict(state["now"])
            (victim,) = [p for p in children_of(up.pid) if "e1" in cmdline(p)]
            os.kill(victim, signal.SIGKILL)

            def restarted() -> bool:
                return healthy() and state["now"].get("e1") not in (None, before["e1"])

            assert wait_for(restarted, 30), process_log(up)
        assert "node e1 exited, killed by SIGKILL" in process_log(up)
        assert "restarting in" in process_log(up)

        r = sarw_edge("status", "--json", "-w", WS, "-e", f"tcp/127.0.0.1:{port}", "--wait", "3")
        assert r.returncode == 0, r.stderr
        doc = json.loads(r.stdout)
        assert doc["devices"] == ["box"]
        got = {n["node"]: n for n in doc["nodes"] if n["health"]}
        assert got["e1"]["incarnation"] != before["e1"]
        assert got["e2"]["incarnation"] == before["e2"]
        assert got["e1"]["kind"] == "echo" and got["e1"]["state"] == "running"
        assert got["e2"]["counters"]["received"] > 0
        # the supervisor kept e1's first incarnation and how it ended
        (box,) = doc["supervised"]
        hist = {n["node_id"]: n for n in box["nodes"]}
        e1 = hist["e1"]
        assert e1["restarts"] == 1 and e1["state"] == "running"
        runs = {i["incarnation"]: i for i in e1["incarnations"]}
        assert runs[before["e1"]]["exit"].startswith("killed by SIGKILL")
        assert runs[got["e1"]["incarnation"]]["exit"] == ""
        assert hist["e2"]["restarts"] == 0 and len(hist["e2"]["incarnations"]) == 1

        kids = children_of(up.pid)
        assert len(kids) == 2
        code = stop_process(up, signal.SIGTERM, timeout=20)
        assert code == 0, process_log(up)
        assert wait_for(lambda: not any(alive(k) for k in kids), 10)
        assert "device box stopped" in process_log(up)
    finally:
        stop_process(up, signal.SIGKILL)


def test_a_crash_looping_node_is_shown_as_such_with_its_last_error(tmp_path: Path) -> None:
    port = free_port()
    p = tmp_path / "device.yaml"
    p.write_text(
        f"workspace: {WS}\ndevice: box\nzenoh:\n  listen: [tcp/127.0.0.1:{port}]\n"
        "supervisor: {backoff_initial_s: 0.05, backoff_max_s: 0.2, stable_s: 30, crash_loop_after: 2}\n"
        "nodes:\n  - {id: bad, kind: echo, params: {rate_hz: -1}}\n"  # start() refuses it: a crash
    )
    up = spawn([sys.executable, "-m", "sarw_edge", "up", str(p)], "up")
    try:
        assert wait_for(lambda: process_log(up).count("node bad exited") >= 2, 60), process_log(up)
        r = sarw_edge("status", "-w", WS, "-e", f"tcp/127.0.0.1:{port}", "--wait", "1")
        assert r.returncode == 0, r.stderr
        assert "box/bad (echo): crash-looping" in r.stdout, r.stdout
        assert "last error: node bad (echo) crashed: ValidationError: field 'rate_hz'" in r.stdout, r.stdout
        assert "exit code 1" in r.stdout
    finally:
        stop_process(up, signal.SIGKILL)
        for k in children_of(up.pid):
            os.kill(k, signal.SIGKILL)


def test_up_stops_the_device_when_a_finishing_node_ends(tmp_path: Path) -> None:
    port = free_port()
    nodes = (
        "  - {id: beat, kind: echo, params: {rate_hz: 5}}\n"
        "  - {id: game, kind: echo, params: {rate_hz: 20, finish_after: 10},"
        " restart: on-failure, stop_device_on_exit: true}\n"
    )
    up = spawn([sys.executable, "-m", "sarw_edge", "up", str(device_file(tmp_path, port, nodes))], "up")
    try:
        up.wait(60)
        assert up.returncode == 0, process_log(up)
        assert "node game finished (exit code 0): stopping device box" in process_log(up)
    finally:
        stop_process(up, signal.SIGKILL)


def test_up_for_seconds_then_exit_zero(tmp_path: Path) -> None:
    port = free_port()
    nodes = "  - {id: e1, kind: echo, params: {rate_hz: 5}}\n"
    r = sarw_edge("up", str(device_file(tmp_path, port, nodes)), "--for", "2", timeout=60)
    assert r.returncode == 0, r.stderr
    assert "--for 2 s elapsed" in r.stderr and "[e1]" in r.stderr


def test_up_with_a_bad_file_is_a_config_error(tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("workspace: w\ndevice: d\nnodes:\n  - {id: x, kind: echo, params: {rate_hz: fast}}\n")
    r = sarw_edge("up", str(p), timeout=60)
    assert r.returncode == 2
    assert f"error: {p}:4: nodes[0].params.rate_hz" in r.stderr and "Traceback" not in r.stderr


def test_up_on_a_busy_port_says_so(tmp_path: Path) -> None:
    from sarw_testkit.procs import zenoh_router

    port = free_port()
    with zenoh_router(port, WS):
        r = sarw_edge("up", str(device_file(tmp_path, port, "  []\n")), "--for", "1", timeout=60)
    assert r.returncode == 1
    assert "is another device running there?" in r.stderr and "Traceback" not in r.stderr


def test_two_devices_see_each_other_through_their_routers(tmp_path: Path) -> None:
    pa, pb = free_port(), free_port()
    a = tmp_path / "a.yaml"
    a.write_text(
        f"workspace: {WS}\ndevice: hub\nzenoh: {{listen: [tcp/127.0.0.1:{pa}]}}\n"
        "nodes:\n  - {id: ping, kind: echo, params: {rate_hz: 10}, health_hz: 5}\n"
    )
    b = tmp_path / "b.yaml"
    b.write_text(
        f"workspace: {WS}\ndevice: robot\nzenoh: {{listen: [tcp/127.0.0.1:{pb}], connect: [tcp/127.0.0.1:{pa}]}}\n"
        "nodes:\n  - {id: pong, kind: echo, params: {rate_hz: 10, listen: ping}, health_hz: 5}\n"
    )
    ua = spawn([sys.executable, "-m", "sarw_edge", "up", str(a)], "up-a")
    ub = spawn([sys.executable, "-m", "sarw_edge", "up", str(b)], "up-b")
    try:
        assert wait_for(lambda: listening(pb) and listening(pa), 30), process_log(ua) + process_log(ub)
        with open_test_bus(pb, WS) as bus:
            seen: dict[str, float] = {}

            def both() -> bool:
                for n in gather(bus, WS, 0.5):
                    if n.health is not None:
                        seen[f"{n.device}/{n.node}"] = n.health.counters.get("received", 0.0)
                return seen.get("hub/ping", 0) > 0 and seen.get("robot/pong", 0) > 0

            assert wait_for(both, 40), process_log(ua) + process_log(ub)
        assert stop_process(ub, signal.SIGTERM, timeout=20) == 0
        assert stop_process(ua, signal.SIGTERM, timeout=20) == 0
    finally:
        stop_process(ua, signal.SIGKILL)
        stop_process(ub, signal.SIGKILL)


def test_up_supervises_an_external_process(tmp_path: Path) -> None:
    """A `command:` entry runs, is restarted when it fails, and is stopped with its whole process group."""
    port = free_port()
    marker = tmp_path / "starts.txt"
    script = (
        "import os, subprocess, sys, time\n"
        f"p = {str(marker)!r}\n"
        "n = len(open(p).read().splitlines()) if os.path.exists(p) else 0\n"
        "child = subprocess.Popen(['sleep', '120'])\n"
        "open(p, 'a').write(f'{os.getpid()} {child.pid}\\n')\n"
        "sys.exit(3) if n == 0 else time.sleep(120)\n"
    )
    (tmp_path / "ext.py").write_text(script)
    nodes = '  - {id: drv, command: ["{python}", "{device_dir}/ext.py"], restart: on-failure}\n'
    up = spawn([sys.executable, "-m", "sarw_edge", "up", str(device_file(tmp_path, port, nodes))], "up")
    try:

        def starts() -> list[list[int]]:
            return [[int(x) for x in ln.split()] for ln in marker.read_text().splitlines()] if marker.exists() else []

        assert wait_for(lambda: len(starts()) >= 2, 30), process_log(up)
        assert "node drv exited, exit code 3: restarting in" in process_log(up)
        assert stop_process(up, signal.SIGTERM, timeout=20) == 0, process_log(up)
        pid, grandchild = starts()[-1]
        assert wait_for(lambda: not alive(pid) and not alive(grandchild), 10)
    finally:
        stop_process(up, signal.SIGKILL)
