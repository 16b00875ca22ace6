"""``sarw-edge certs``: the workspace CA, device certificates with their roles
and hosts, owner-only keys, the policy; what a device checks before its
router opens."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from sarw_edge.cli import main
from sarw_edge.errors import SecurityError
from sarw_edge.runtime.device import load_device
from sarw_edge.security.certs import CertDir, read_identity, verify
from sarw_edge.security.issue import make_certs
from sarw_edge.security.policy import Policy
from sarw_edge.security.profile import check_identity, device_cfg, tool_cfg
from sarw_testkit.procs import REPO, copy_lab

LAB = REPO / "deploy" / "lab"


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("lab")
    copy_lab(d)
    make_certs(sorted(d.glob("*.yaml")))
    return d


def test_every_device_gets_its_certificate_role_and_hosts(lab: Path) -> None:
    certs = CertDir(lab / "certs")
    for name, role, host in (
        ("coordinator", "coordinator", "192.0.2.1"),  # its TLS listen address
        ("robot1", "robot", "robot1"),
        ("hololens-gw", "gateway", "192.0.2.3"),  # security.hosts
        ("inspect", "inspect", "inspect"),
    ):
        ident = verify(certs.cert(name), certs.ca_cert)
        assert (ident.common_name, ident.role, ident.workspace) == (name, role, "lab")
        assert host in ident.hosts
        assert os.stat(certs.key(name)).st_mode & 0o777 == 0o600
    assert os.stat(certs.ca_key).st_mode & 0o777 == 0o600
    policy = Policy.from_json(certs.policy.read_text())
    assert set(policy.devices) == {"coordinator", "robot1", "hololens-gw", "inspect"}
    assert policy.devices["coordinator"].relay and not policy.devices["robot1"].relay
    conf = json.loads((lab / "certs" / "inspect.json5").read_text())
    assert conf["transport"]["link"]["tls"]["enable_mtls"] is True


def test_a_device_checks_its_certificate_and_the_policy(lab: Path) -> None:
    dev = load_device(lab / "robot.yaml")
    cfg = device_cfg(dev)
    assert any(c.startswith("transport/link/tls:") for c in cfg)
    assert any(c.startswith("access_control:") for c in cfg)
    assert tool_cfg(lab / "certs")  # the inspection identity
    with pytest.raises(SecurityError, match="expected common name"):
        other = CertDir(lab / "certs")
        shutil.copy(other.cert("inspect"), lab / "certs" / "fake.pem")
        shutil.copy(other.key("inspect"), lab / "certs" / "fake.key")
        check_identity(other, "fake")


def test_a_stale_policy_or_a_wide_key_stops_the_device(tmp_path: Path) -> None:
    copy_lab(tmp_path)
    make_certs(sorted(tmp_path.glob("*.yaml")))
    robot = tmp_path / "robot.yaml"
    robot.write_text(robot.read_text().replace("  robot_id: robot1\n", "  robot_id: robot7\n", 1))
    with pytest.raises(SecurityError, match="differ from its device file"):
        device_cfg(load_device(robot))
    key = tmp_path / "certs" / "hololens-gw.key"
    key.chmod(0o644)
    with pytest.raises(SecurityError, match="0600"):
        device_cfg(load_device(tmp_path / "gateway.yaml"))


def test_another_cas_certificate_does_not_verify(lab: Path, tmp_path: Path) -> None:
    copy_lab(tmp_path)
    make_certs([tmp_path / "robot.yaml"], out=tmp_path / "other")
    with pytest.raises(SecurityError, match=r"not issued by|does not verify"):
        verify(tmp_path / "other" / "robot1.pem", lab / "certs" / "ca.pem")


def test_the_ca_is_kept_unless_replaced(tmp_path: Path) -> None:
    copy_lab(tmp_path)
    files = sorted(tmp_path.glob("*.yaml"))
    r1 = make_certs(files)
    ca = (tmp_path / "certs" / "ca.pem").read_bytes()
    serial = read_identity(tmp_path / "certs" / "robot1.pem").serial
    r2 = make_certs(files)
    assert r1.ca_made and not r2.ca_made
    assert (tmp_path / "certs" / "ca.pem").read_bytes() == ca
    assert read_identity(tmp_path / "certs" / "robot1.pem").serial != serial  # rotated
    assert make_certs(files, new_ca=True).ca_made
    assert (tmp_path / "certs" / "ca.pem").read_bytes() != ca


def test_cli_certs_and_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    copy_lab(tmp_path)
    assert main(["certs", *map(str, sorted(tmp_path.glob("*.yaml")))]) == 0
    out = capsys.readouterr().out
    assert "certificate robot1" in out and "keep ca.key off the devices" in out
    assert main(["check", str(tmp_path / "robot.yaml")]) == 0
    out = capsys.readouterr().out
    assert "access rules (role robot" in out
    publishes = out.split("publishes:")[1].split("subscribes:")[0]
    assert "sarw/lab/robot/robot1/cmd" in publishes and "robot/*/" not in publishes
    bad = tmp_path / "bad.yaml"
    bad.write_text((tmp_path / "gateway.yaml").read_text() + "  - id: base\n    kind: sim-robot\n")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "role 'gateway'" in err
    assert main(["certs", str(tmp_path / "robot.yaml"), str(tmp_path / "robot.yaml")]) == 2
    assert "also" in capsys.readouterr().err
