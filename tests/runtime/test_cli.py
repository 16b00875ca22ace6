"""The sarw-edge command: errors are `error:` lines with exit codes, never tracebacks."""

from __future__ import annotations

import importlib.util
import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from sarw_edge import __version__
from sarw_edge.cli import main
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Header, RosMessage
from sarw_testkit.procs import (
    REPO,
    free_port,
    open_test_bus,
    process_log,
    spawn,
    stop_process,
    wait_for,
    zenoh_router,
)

CASES = Path(__file__).parent / "cases"


def test_version_and_kinds(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["version"]) == 0
    assert __version__ in capsys.readouterr().out
    assert main(["kinds"]) == 0
    assert "echo" in capsys.readouterr().out.split()


def test_check(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(CASES / "valid-full.yaml")]) == 0
    out = capsys.readouterr().out
    assert "ok" in out and "beat-2" in out
    assert main(["check", str(CASES / "invalid-unknown-kind.yaml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "nodes[1].kind" in err


def test_no_command_is_usage() -> None:
    assert main([]) == 2


def test_sim_dispatch(capsys: pytest.CaptureFixture[str]) -> None:
    if importlib.util.find_spec("sarw_edge.apps.study.cli") is not None:
        pytest.skip("the simulator exists; its own tests cover it")
    assert main(["sim", "--help"]) == 1
    assert "error: the simulator" in capsys.readouterr().err


def test_example_device_files_check() -> None:
    """Example files in deploy/ whose node kinds all exist in this build."""
    from sarw_edge.errors import ConfigError
    from sarw_edge.kinds import kinds
    from sarw_edge.runtime.device import load_device

    have = set(kinds())
    for path in sorted((REPO / "deploy").glob("*.yaml")):
        text = path.read_text()
        named = {line.split("kind:", 1)[1].split()[0].strip(",}") for line in text.splitlines() if "kind:" in line}
        if not named <= have:
            continue  # names kinds other parts of the project are still writing
        try:
            load_device(path)
        except ConfigError as err:
            pytest.fail(str(err))


def test_inspect_prints_json_and_errors() -> None:
    port = free_port()
    ws = "cli"
    with zenoh_router(port, ws), open_test_bus(port, ws) as bus:
        proc = spawn(
            [
                sys.executable,
                "-m",
                "sarw_edge",
                "inspect",
                f"sarw/{ws}/ros/**",
                "--count",
                "2",
                "-e",
                f"tcp/127.0.0.1:{port}",
            ],
            "inspect",
        )
        try:
            key = keys.key(ws, "ros", topic="t")
            msg = RosMessage(Header(1.0, "map", "d/n", 1), "t", "std_msgs/msg/Int64", '{"data": 1}')

            def printed() -> bool:
                bus.publish_bytes(key, b"\xc1")
                bus.publish(key, msg)
                return proc.poll() is not None

            assert wait_for(printed, 30, interval=0.1), process_log(proc)
            assert proc.returncode == 0
            log = process_log(proc)
            lines = [ln for ln in log.splitlines() if ln.startswith("{")]
            assert len(lines) == 2 and json.loads(lines[0])["topic"] == "t"
            assert f"error: {key}: [msgpack]" in log and "Traceback" not in log
        finally:
            stop_process(proc, signal.SIGKILL)


def test_inspect_rate_and_raw() -> None:
    port = free_port()
    ws = "cli2"
    with zenoh_router(port, ws), open_test_bus(port, ws) as bus:
        key = keys.key(ws, "ros", topic="r")
        msg = RosMessage(Header(1.0, "map", "d/n", 1), "r", "std_msgs/msg/Int64", '{"data": 1}')
        for args in (["--rate", "--for", "3"], ["--raw", "--count", "3"]):
            cmd = [sys.executable, "-m", "sarw_edge", "inspect", f"sarw/{ws}/**", *args, "-e", f"tcp/127.0.0.1:{port}"]
            proc = spawn(cmd, "inspect")
            try:

                def sent(proc: subprocess.Popen[bytes] = proc) -> bool:
                    bus.publish(key, msg)
                    return proc.poll() is not None

                assert wait_for(sent, 30, interval=0.05), process_log(proc)
                assert proc.returncode == 0, process_log(proc)
                log = process_log(proc)
                if "--rate" in args:
                    assert f"{key}: " in log and " Hz (" in log, log
                else:
                    assert f"{key} application/msgpack;sarw.ros_message.v1 " in log, log
            finally:
                stop_process(proc, signal.SIGKILL)
