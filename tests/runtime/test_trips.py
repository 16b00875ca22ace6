"""What a new user tripped over: ``status`` without a workspace, a
coordinator journal in a directory that does not exist, ``inspect --rate``
blocks, zenoh's errors."""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

import pytest

from sarw_edge.bus.zenoh_bus import ZenohSettings, zenoh_error
from sarw_edge.cli import main
from sarw_edge.errors import ConfigError
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Header, RosMessage
from sarw_edge.runtime.inspect import status
from sarw_edge.store import Store
from sarw_testkit import procs


def _settings(port: int) -> ZenohSettings:
    return ZenohSettings(mode="client", connect=(procs.endpoint(port),), multicast_scouting=False)


def test_status_without_a_workspace_lists_the_live_ones(capsys: pytest.CaptureFixture[str]) -> None:
    port = procs.free_port()
    with (
        procs.zenoh_router(port, "x"),
        procs.open_test_bus(port, "sim") as sim,
        procs.open_test_bus(port, "lab") as lab,
    ):
        status(None, _settings(port), wait=0.5)
        assert capsys.readouterr().out.startswith("no live workspace seen via tcp/127.0.0.1:")
        tokens = [
            sim.declare_token(keys.key("sim", "live", device_id="laptop", node_id=n, incarnation="i1"))
            for n in ("coordinator", "referee")
        ]
        lab_token = lab.declare_token(keys.key("lab", "live", device_id="robot1", node_id="agent", incarnation="i2"))

        def listed() -> bool:
            status(None, _settings(port), wait=0.5)
            return "2 live workspaces" in capsys.readouterr().out

        assert procs.wait_for(listed, 30)
        status(None, _settings(port), wait=0.5)
        out = capsys.readouterr().out.splitlines()
        assert out[0].endswith("pick one with -w WORKSPACE:")
        assert out[1:] == ["  lab: 1 device(s), 1 node(s)", "  sim: 1 device(s), 2 node(s)"]
        status(None, _settings(port), as_json=True, wait=0.5)
        doc = json.loads(capsys.readouterr().out)
        assert doc == {
            "workspace": None,
            "workspaces": [
                {"workspace": "lab", "devices": 1, "nodes": 1},
                {"workspace": "sim", "devices": 1, "nodes": 2},
            ],
        }
        # one workspace live: it is the one shown, as with -w
        lab_token.undeclare()

        def only_sim() -> bool:
            status(None, _settings(port), wait=0.5)
            return capsys.readouterr().out.startswith("workspace sim: 1 device(s), 2 node(s)")

        assert procs.wait_for(only_sim, 30)
        for t in tokens:
            t.undeclare()


def _coordinator_file(tmp_path: Path, db: Path, create: bool | None = None) -> Path:
    extra = "" if create is None else f", create_db_dir: {str(create).lower()}"
    path = tmp_path / "coordinator.yaml"
    path.write_text(
        "workspace: lab\ndevice: coordinator\nnodes:\n"
        f"  - id: coordinator\n    kind: coordinator\n    params: {{db: {db}{extra}}}\n"
    )
    return path


def test_a_journal_in_a_missing_directory_is_refused_unless_asked_for(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    db = tmp_path / "state" / "typo" / "c.sqlite"
    path = _coordinator_file(tmp_path, db)
    for cmd in (["check", str(path)], ["up", str(path), "--for", "5"]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {path}:6: nodes[0].params.db: ") and "Traceback" not in err, err
        assert f"the directory {str(db.parent)!r} does not exist" in err and "create_db_dir: true" in err, err
    assert not db.parent.exists()  # neither check nor up made it
    assert main(["check", str(_coordinator_file(tmp_path, db, create=True))]) == 0
    assert not db.parent.exists()  # check only checks
    with pytest.raises(ConfigError, match="does not exist"):
        Store(db)
    Store(db, create_dir=True).close()
    assert db.is_file()
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError, match="is not a directory"):
        Store(tmp_path / "file" / "c.sqlite", create_dir=True)


def test_inspect_rate_puts_a_stamp_line_between_blocks() -> None:
    port = procs.free_port()
    ws = "trip"
    with procs.zenoh_router(port, ws), procs.open_test_bus(port, ws) as bus:
        key = keys.key(ws, "ros", topic="r")
        msg = RosMessage(Header(1.0, "map", "d/n", 1), "r", "std_msgs/msg/Int64", '{"data": 1}')
        cmd = [sys.executable, "-m", "sarw_edge", "inspect", f"sarw/{ws}/**", "--rate", "--for", "2.6"]
        proc = procs.spawn([*cmd, "-e", procs.endpoint(port)], "inspect-rate")
        try:

            def ended() -> bool:
                bus.publish(key, msg)
                return proc.poll() is not None

            assert procs.wait_for(ended, 30, interval=0.05), procs.process_log(proc)
            lines = procs.process_log(proc).splitlines()
        finally:
            procs.stop_process(proc, signal.SIGKILL)
    stamps = [i for i, ln in enumerate(lines) if ln.startswith("--- ")]
    rates = [i for i, ln in enumerate(lines) if ln.startswith(f"{key}: ")]
    assert len(stamps) >= 2 and rates, lines
    # every block of rates follows its own stamp line, "--- HH:MM:SS (1.00 s, 1 key(s))"
    assert all(i - 1 in stamps for i in rates), lines
    assert lines[stamps[0]].endswith(" key(s))") and lines[stamps[0]][4:6].isdigit()


def test_zenoh_errors_are_one_line_without_the_rust_source() -> None:
    import zenoh

    with pytest.raises(zenoh.ZError) as info:
        zenoh.KeyExpr("a//b")
    assert ".rs:" in str(info.value)
    msg = zenoh_error(info.value)
    assert msg == "Invalid Key Expr `a//b`: empty chunks are forbidden, as well as leading and trailing slashes"
    conf = zenoh.Config()
    with pytest.raises(zenoh.ZError) as info:
        conf.insert_json5("transport/x", "{")
    assert zenoh_error(info.value) == "expected identifier or string (line 1, column 2)"


def test_cli_errors_from_zenoh_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    port = procs.free_port()
    assert main(["status", "-w", "x", "--wait", "0.2", "-e", procs.endpoint(port)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: cannot open a zenoh session: ") and ".rs:" not in err and "\n" not in err, err
    bad = tmp_path / "zenoh.json5"
    bad.write_text("{\n")
    assert main(["status", "-w", "x", "-c", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: zenoh config: expected identifier or string (line 2, column 1)", err
