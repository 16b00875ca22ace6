"""`sarw-edge up` with a node that exits 2 (a configuration error), with real
processes: it is never restarted; the device stops and `up` exits 2, unless
the node is `optional: true`, which leaves it stopped (`config-error` in the
supervisor's report) while the device goes on."""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

import pytest

from sarw_edge.errors import ConfigError
from sarw_edge.runtime.device import parse_device
from sarw_testkit.procs import free_port, process_log, sarw_edge, spawn, stop_process, wait_for
from tests.runtime.test_up import WS, device_file

#: an external process that says what is wrong, as a node does, and exits 2
BAD_EXTERNAL = "['{python}', '-c', 'import sys; print(\"error: no such lens\", file=sys.stderr); sys.exit(2)']"


def test_a_node_with_a_configuration_error_stops_the_device_with_exit_2(tmp_path: Path) -> None:
    port = free_port()
    # `check` passes it (a local camera is no file to check); the camera's start refuses the encoding
    nodes = (
        "  - {id: beat, kind: echo, params: {rate_hz: 5}}\n"
        "  - {id: cam, kind: camera, params: {source: 'device:0', encoding: yuv}, restart: always}\n"
    )
    up = spawn([sys.executable, "-m", "sarw_edge", "up", str(device_file(tmp_path, port, nodes))], "up")
    try:
        assert wait_for(lambda: up.poll() is not None, 60), process_log(up)
        out = process_log(up)
        assert up.returncode == 2, out
        assert out.count("started node cam ") == 1, out
        assert "restarting in" not in out, out
        line = next((ln for ln in out.splitlines() if "node cam exited with a configuration error" in ln), "")
        assert "(exit code 2): encoding: expected 'bgr8' or 'rgb8', got 'yuv'" in line, out
        assert "stopping device box" in line, out
        # the other node was stopped in order, as on SIGTERM
        assert "stopping device box: node cam has a configuration error" in out, out
        assert "device box stopped" in out, out
    finally:
        stop_process(up, signal.SIGKILL)


def test_an_optional_node_with_a_configuration_error_is_left_stopped(tmp_path: Path) -> None:
    port = free_port()
    nodes = (
        "  - {id: beat, kind: echo, params: {rate_hz: 5}}\n"
        f"  - {{id: lens, command: {BAD_EXTERNAL}, restart: always, optional: true}}\n"
    )
    up = spawn([sys.executable, "-m", "sarw_edge", "up", str(device_file(tmp_path, port, nodes))], "up")
    try:
        assert wait_for(lambda: "optional: left stopped" in process_log(up) or up.poll() is not None, 60)
        assert up.poll() is None, process_log(up)
        assert (
            "node lens exited with a configuration error (exit code 2): no such lens; optional: left stopped, "
            "device box goes on"
        ) in process_log(up)

        r = sarw_edge("status", "--json", "-w", WS, "-e", f"tcp/127.0.0.1:{port}", "--wait", "1", timeout=60)
        assert r.returncode == 0, r.stderr
        (box,) = json.loads(r.stdout)["supervised"]
        hist = {n["node_id"]: n for n in box["nodes"]}
        assert hist["lens"]["state"] == "config-error", hist
        assert hist["lens"]["last_error"] == "no such lens"
        assert hist["lens"]["restarts"] == 0 and len(hist["lens"]["incarnations"]) == 1
        assert hist["lens"]["incarnations"][0]["exit"] == "exit code 2"
        assert hist["beat"]["state"] == "running"

        r = sarw_edge("status", "-w", WS, "-e", f"tcp/127.0.0.1:{port}", "--wait", "1", timeout=60)
        assert r.returncode == 0, r.stderr
        assert "box/lens (external): config-error (stopped, not restarted: exit code 2; last error: no such lens)" in (
            r.stdout
        ), r.stdout

        assert up.poll() is None, process_log(up)
        assert stop_process(up, signal.SIGTERM, timeout=20) == 0, process_log(up)
        assert process_log(up).count("started node lens ") == 1, process_log(up)
    finally:
        stop_process(up, signal.SIGKILL)


def test_optional_is_a_boolean_key_of_kind_and_external_nodes() -> None:
    dev = parse_device(
        "workspace: w\ndevice: d\nnodes:\n"
        "  - {id: a, kind: echo}\n"
        "  - {id: b, kind: echo, optional: true}\n"
        "  - {id: c, command: [x], optional: true}\n"
    )
    assert [n.optional for n in dev.nodes] == [False, True, True]
    with pytest.raises(ConfigError, match=r"<string>:4: nodes\[0\]\.optional"):
        parse_device("workspace: w\ndevice: d\nnodes:\n  - {id: a, kind: echo, optional: maybe}\n")
