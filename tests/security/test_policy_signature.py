"""The workspace policy is signed by the workspace CA (``policy.json.sig``,
made by ``sarw-edge certs``): a secure device reads no rule of a policy
whose signature does not verify against its ``ca.pem``, and ``up`` stops
with a configuration error naming the file before its router opens."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from sarw_edge.cli import EXIT_CONFIG, main
from sarw_edge.errors import SecurityError
from sarw_edge.runtime.device import load_device
from sarw_edge.security.certs import CertDir, make_ca, sign_policy, verify_policy
from sarw_edge.security.issue import make_certs
from sarw_edge.security.profile import device_cfg, load_policy
from sarw_testkit.procs import copy_lab


@pytest.fixture
def lab(tmp_path: Path) -> Path:
    copy_lab(tmp_path / "lab")
    make_certs(sorted((tmp_path / "lab").glob("*.yaml")))
    return tmp_path / "lab"


def test_certs_signs_the_policy_and_a_device_takes_it(lab: Path) -> None:
    certs = CertDir(lab / "certs")
    assert certs.policy_sig.is_file()
    data = verify_policy(certs.policy, certs.policy_sig, certs.ca_cert)
    assert data == certs.policy.read_bytes()
    assert load_policy(certs).devices["robot1"].role == "robot"
    cfg = device_cfg(load_device(lab / "robot.yaml"))
    assert any(c.startswith("access_control:") for c in cfg)


@pytest.mark.parametrize("where", ["first", "a space", "a rule", "last"])
def test_a_policy_with_one_byte_altered_is_refused(lab: Path, where: str) -> None:
    certs = CertDir(lab / "certs")
    data = bytearray(certs.policy.read_bytes())
    at = {"first": 0, "a space": data.index(b" "), "a rule": data.index(b"robot/robot1/"), "last": -1}[where]
    data[at] = {ord(" "): ord("\t"), ord("\n"): ord(" ")}.get(
        data[at], data[at] ^ 0x01
    )  # even where JSON would not notice
    certs.policy.write_bytes(bytes(data))
    with pytest.raises(
        SecurityError, match=r"policy\.json: refused: its signature .*policy\.json\.sig does not verify"
    ):
        device_cfg(load_device(lab / "robot.yaml"))


def test_an_unsigned_policy_is_refused(lab: Path) -> None:
    certs = CertDir(lab / "certs")
    certs.policy_sig.unlink()
    with pytest.raises(SecurityError, match=r"policy\.json: refused: unsigned \(no .*policy\.json\.sig"):
        device_cfg(load_device(lab / "gateway.yaml"))
    for junk in (b"", b"not base64!\n", b"AAAA\n"):
        certs.policy_sig.write_bytes(junk)
        with pytest.raises(SecurityError, match=r"policy\.json: refused: its signature"):
            load_policy(certs)


def test_a_policy_signed_by_another_ca_is_refused(lab: Path, tmp_path: Path) -> None:
    """The same device files certified into another directory (another CA):
    the same policy, byte for byte, with that CA's signature."""
    other = make_certs(sorted(lab.glob("*.yaml")), out=tmp_path / "other")
    certs = CertDir(lab / "certs")
    assert other.policy is not None and other.policy.read_bytes() == certs.policy.read_bytes()
    shutil.copy(tmp_path / "other" / "policy.json.sig", certs.policy_sig)
    with pytest.raises(SecurityError, match=r"does not verify against the workspace CA .*ca\.pem"):
        device_cfg(load_device(lab / "coordinator.yaml"))
    # a stranger's key, however it signs these bytes
    stranger, _ = make_ca("lab")
    certs.policy_sig.write_bytes(sign_policy(stranger, certs.policy.read_bytes()))
    with pytest.raises(SecurityError, match="does not verify"):
        load_policy(certs)


def test_up_stops_with_a_configuration_error_naming_the_policy(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    certs = CertDir(lab / "certs")
    certs.policy.write_bytes(certs.policy.read_bytes().replace(b'"robot1"', b'"robot2"', 1))
    assert main(["up", str(lab / "robot.yaml"), "--for", "1"]) == EXIT_CONFIG
    err = capsys.readouterr().err
    assert err.startswith(f"error: {certs.policy}: refused: its signature {certs.policy_sig} does not verify"), err
    # check says so too, for the file that names the directory
    assert main(["check", str(lab / "robot.yaml")]) == EXIT_CONFIG
    assert "robot.yaml:" in capsys.readouterr().err
