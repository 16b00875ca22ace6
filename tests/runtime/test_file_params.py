"""Parameters that name files or folders: relative to the device file whatever
the current directory, and checked by ``sarw-edge check`` before any node
starts (the node's start runs the same checks)."""

from __future__ import annotations

import datetime
from pathlib import Path

import cv2
import numpy as np
import pytest

from sarw_edge.cli import main
from sarw_edge.errors import ConfigError
from sarw_edge.gateway.params import GatewayParams, check_files
from sarw_edge.kinds.camera import CameraParams, check_source, is_device, source_device
from sarw_edge.params import FileParam, file_params
from sarw_edge.runtime.device import load_device

CASES = Path(__file__).parent / "cases"


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def camera_file(folder: Path, params: str) -> Path:
    return write(
        folder / "robot.yaml",
        f"workspace: lab\ndevice: robot1\nnodes:\n  - id: cam\n    kind: camera\n    params: {{{params}}}\n",
    )


def test_a_camera_folder_beside_the_device_file_resolves_to_it_from_any_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    (cam,) = load_device(CASES / "valid-camera-folder.yaml").nodes
    assert cam.params["source"] == str(CASES / "camera" / "color")
    assert cam.params["depth"] == str(CASES / "camera" / "depth")
    assert main(["check", str(CASES / "valid-camera-folder.yaml")]) == 0
    assert f"{CASES / 'valid-camera-folder.yaml'}: ok" in capsys.readouterr().out


def test_a_relative_camera_folder_with_a_relative_device_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "dev" / "img").mkdir(parents=True)
    cv2.imwrite(str(tmp_path / "dev" / "img" / "a.png"), np.zeros((2, 2, 3), np.uint8))
    camera_file(tmp_path / "dev", "source: img")
    monkeypatch.chdir(tmp_path)
    (cam,) = load_device("dev/robot.yaml").nodes
    assert cam.params["source"] == str(tmp_path / "dev" / "img")


@pytest.mark.parametrize(
    ("params", "field", "says"),
    [
        ("source: img", "source", "is no folder, file or device:N"),
        ("source: clip.mp4", "source", "is no folder, file or device:N"),
        ("source: empty", "source", "no images"),
        ("", "source", "expected a folder, a video file or device:N"),
        ("source: 'device:x'", "source", "expected device:N with N a number"),
        ("source: frames, depth: depth", "depth", "no such folder"),
        ("source: frames, depth: frames/a.png", "depth", "not a folder"),
        ("source: 'device:0', depth: frames", "depth", "only with a folder source"),
    ],
)
def test_check_names_the_camera_field_and_line(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    params: str,
    field: str,
    says: str,
) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "frames").mkdir()
    cv2.imwrite(str(tmp_path / "frames" / "a.png"), np.zeros((2, 2, 3), np.uint8))
    path = camera_file(tmp_path, params)
    monkeypatch.chdir(tmp_path / "frames")  # the current directory has an image: it does not matter
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}:6: nodes[0].params.{field}: "), err
    assert says in err, err


def test_a_local_camera_is_no_path(tmp_path: Path) -> None:
    (cam,) = load_device(camera_file(tmp_path, "source: 'device:0'")).nodes
    assert source_device(cam.params["source"]) == 0
    check_source(cam.params["source"], CameraParams(source=cam.params["source"]))
    (fp,) = (fp for name, fp in file_params(CameraParams) if name == "source")
    assert fp.resolved("device:0", str(tmp_path)) == "device:0"
    assert fp.resolved("img", str(tmp_path)) == str(tmp_path / "img")
    assert is_device("device:2") and not is_device("img")
    # a file whose name reads device:0 is that file
    (tmp_path / "device:0").write_bytes(b"\0")
    assert source_device(str(tmp_path / "device:0")) is None


def test_file_param_resolution_rules(tmp_path: Path) -> None:
    base = str(tmp_path)
    fp = FileParam(lambda v, p: None, names=True)
    assert fp.resolved("paper-1h1r", base) == "paper-1h1r"  # a built-in name
    assert fp.resolved("maps/a.yaml", base) == str(tmp_path / "maps" / "a.yaml")
    assert fp.resolved("/srv/a.yaml", base) == "/srv/a.yaml"
    assert fp.resolved("", base) == ""
    assert fp.resolved("maps/a.yaml", None) == "maps/a.yaml"
    assert FileParam(lambda v, p: None, resolve=False).resolved("a.yaml", base) == "a.yaml"


def test_a_recording_needs_its_folder_not_its_file(tmp_path: Path) -> None:
    path = write(
        tmp_path / "rec.yaml",
        "workspace: lab\ndevice: d\nnodes:\n  - {id: record, kind: record, params: {output: runs/game.mcap}}\n",
    )
    with pytest.raises(ConfigError, match=r"rec.yaml:4: nodes\[0\]\.params\.output: .*the folder .* does not exist"):
        load_device(path)
    (tmp_path / "runs").mkdir()
    (rec,) = load_device(path).nodes
    assert rec.params["output"] == str(tmp_path / "runs" / "game.mcap")
    # the default file lands beside the device file too
    (rec,) = load_device(
        write(tmp_path / "plain.yaml", path.read_text().replace("{output: runs/game.mcap}", "{}"))
    ).nodes
    assert rec.params["output"] == str(tmp_path / "recording.mcap")


def test_a_simulated_human_reads_its_scenario_beside_the_device_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sarw_edge.workspace.files import SCENARIO_DIR

    write(tmp_path / "scenarios" / "lab.yaml", (SCENARIO_DIR / "compact-1h1r.yaml").read_text())
    path = write(
        tmp_path / "sim.yaml",
        "workspace: lab\ndevice: d\nnodes:\n"
        "  - {id: human, kind: sim-human, params: {human_id: h1, scenario: scenarios/lab.yaml}}\n"
        "  - {id: headset, kind: sim-headset, params: {human_id: h1, scenario: compact-1h1r}}\n",
    )
    monkeypatch.chdir(tmp_path / "scenarios")
    human, headset = load_device(path).nodes
    assert human.params["scenario"] == str(tmp_path / "scenarios" / "lab.yaml")
    assert headset.params["scenario"] == "compact-1h1r"


def _tls_pair(folder: Path, name: str) -> tuple[Path, Path]:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=1))
        .sign(key, hashes.SHA256())
    )
    cert_path, key_path = folder / f"{name}.pem", folder / f"{name}.key"
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    key_path.write_bytes(
        key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    )
    return cert_path, key_path


def gateway_file(folder: Path, params: str) -> Path:
    return write(
        folder / "gateway.yaml",
        "workspace: lab\ndevice: gw\nnodes:\n  - id: gateway\n    kind: gateway\n"
        f"    params: {{port: 9090, headsets: [{{human_id: alice}}], {params}}}\n",
    )


def test_gateway_files_are_relative_to_the_device_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    certs = tmp_path / "certs"
    certs.mkdir()
    _tls_pair(certs, "gw")
    (certs / "tokens-gw.json").write_text('{"alice": "t0ken"}')
    path = gateway_file(tmp_path, "tls_cert: certs/gw.pem, tls_key: certs/gw.key, tokens_file: certs/tokens-gw.json")
    monkeypatch.chdir(certs)
    (gw,) = load_device(path).nodes
    assert (gw.params["tls_cert"], gw.params["tls_key"], gw.params["tokens_file"]) == (
        str(certs / "gw.pem"),
        str(certs / "gw.key"),
        str(certs / "tokens-gw.json"),
    )
    check_files(GatewayParams(**{k: gw.params[k] for k in ("tls_cert", "tls_key", "tokens_file")}))


@pytest.mark.parametrize(
    ("params", "field", "says"),
    [
        ("tls_cert: certs/gw.key, tls_key: certs/gw.key", "tls_cert", "no PEM certificate"),
        ("tls_cert: certs, tls_key: certs/gw.key", "tls_cert", "not a file"),
        (
            "tls_cert: certs/gw.pem, tls_key: certs/other.key",
            "tls_key",
            "not an unencrypted PEM key of the certificate",
        ),
        ("tokens_file: certs/gw.pem", "tokens_file", "cannot read"),
        ("tokens_file: certs/list.json", "tokens_file", "expected a JSON object"),
    ],
)
def test_check_refuses_gateway_files_that_do_not_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], params: str, field: str, says: str
) -> None:
    certs = tmp_path / "certs"
    certs.mkdir()
    _tls_pair(certs, "gw")
    _tls_pair(certs, "other")
    (certs / "list.json").write_text('["t0ken"]')
    path = gateway_file(tmp_path, params)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}:6: nodes[0].params.{field}: "), err
    assert says in err, err


def test_gateway_files_certs_writes_may_be_missing_for_certs_not_for_check(tmp_path: Path) -> None:
    path = gateway_file(tmp_path, "tls_cert: certs/gw.pem, tls_key: certs/gw.key, tokens_file: certs/tokens-gw.json")
    (gw,) = load_device(path, check_files=False).nodes  # as `sarw-edge certs` loads it, to write them
    assert gw.params["tls_cert"] == str(tmp_path / "certs" / "gw.pem")
    with pytest.raises(ConfigError, match=r"nodes\[0\]\.params\.tokens_file: '.*/certs/tokens-gw.json': no such file"):
        load_device(path)
    p = GatewayParams(**{k: gw.params[k] for k in ("tls_cert", "tls_key", "tokens_file")})
    with pytest.raises(ConfigError, match=r"tokens_file: '.*/certs/tokens-gw.json': no such file"):
        check_files(p)
    with pytest.raises(ConfigError, match=r"tls_cert: '.*/certs/gw.pem': no such file"):
        check_files(GatewayParams(tls_cert=p.tls_cert, tls_key=p.tls_key))
