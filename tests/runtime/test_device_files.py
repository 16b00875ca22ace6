"""Device files: every valid case loads; every invalid case names its field and line."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from sarw_edge.errors import ConfigError
from sarw_edge.runtime.device import load_device, parse_device

CASES = Path(__file__).parent / "cases"
VALID = sorted(CASES.glob("valid-*.yaml"))
INVALID = sorted(CASES.glob("invalid-*.yaml"))


def test_there_are_cases() -> None:
    assert len(VALID) >= 2 and len(INVALID) >= 10


@pytest.mark.parametrize("path", VALID, ids=lambda p: p.stem)
def test_valid_case_loads(path: Path) -> None:
    dev = load_device(path)
    assert dev.nodes
    assert str(path) in dev.summary()


@pytest.mark.parametrize("path", INVALID, ids=lambda p: p.stem)
def test_invalid_case_names_field_and_line(path: Path) -> None:
    m = re.match(r"# expect: (\S+) @ (\d+)", path.read_text().splitlines()[0])
    assert m, f"{path.name}: first line must be '# expect: FIELD @ LINE'"
    field, line = m.group(1), int(m.group(2))
    with pytest.raises(ConfigError) as info:
        load_device(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}:{line}: "), msg
    if field == "<yaml>":
        assert "not valid YAML" in msg
    else:
        assert msg.startswith(f"{path}:{line}: {field}: "), msg


def test_full_case_values() -> None:
    dev = load_device(CASES / "valid-full.yaml")
    assert dev.workspace == "lab" and dev.device == "robot-1"
    assert [n.id for n in dev.nodes] == ["beat-0", "beat-1", "beat-2", "once"]
    assert [n.seed for n in dev.nodes[:3]] == [7, 8, 9]
    beat, once = dev.nodes[0], dev.nodes[3]
    assert beat.restart == "on-failure" and beat.env == {"SARW_EXAMPLE": "1"} and beat.health_hz == 2.0
    assert once.restart == "never" and once.stop_device_on_exit and once.params == {"finish_after": 20}
    assert dev.zenoh.node_mode == "peer" and dev.zenoh.cfg == ("transport/link/tx/lease:2000",)
    # an any-address listener is joined on loopback
    assert dev.node_endpoint == "tcp/127.0.0.1:7450"
    assert dev.supervisor.grace_s == 1.5


def test_defaults() -> None:
    dev = load_device(CASES / "valid-minimal.yaml")
    assert dev.zenoh.mode == "router" and dev.zenoh.listen == ("tcp/127.0.0.1:7447",)
    assert dev.zenoh.multicast_scouting is False
    (n,) = dev.nodes
    assert (n.id, n.restart, n.stop_device_on_exit, n.params) == ("e1", "always", False, {})


def test_port_zero_refused() -> None:
    text = "workspace: w\ndevice: d\nzenoh:\n  listen: [tcp/127.0.0.1:0]\nnodes: []\n"
    with pytest.raises(ConfigError, match=r"<string>:4: zenoh.listen\[0\]: port 0"):
        parse_device(text)


def test_empty_file() -> None:
    with pytest.raises(ConfigError, match="empty"):
        parse_device("")


def test_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_device(tmp_path / "nope.yaml")
