"""The lab set as one: device settings read by the nodes, ``check`` over
several files (keypoints for alignment, the referee's holograms, ports, a
stale policy), a policy that does not depend on the admin machine's cores,
and the shipped ``deploy/lab`` set passing ``certs`` then ``check``."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from sarw_edge.cli import main
from sarw_edge.errors import ConfigError
from sarw_edge.kinds.coordinator import CoordinatorParams, PreloadHologram, preload
from sarw_edge.runtime.device import DeviceFile, load_device, parse_device
from sarw_edge.runtime.device_set import ERROR, check_set
from sarw_edge.security.issue import make_certs
from sarw_edge.security.profile import device_cfg
from sarw_edge.workspace.files import load_game
from sarw_testkit.procs import copy_lab

ROBOT = """\
workspace: w
device: robot1
settings:
  robot_id: robot1
  camera_mount: [0.1, 0.0, 0.45, 0.0, 0.0, 0.0]
zenoh:
  listen: [tcp/127.0.0.1:7448]
nodes:
  - id: camera
    kind: camera
    params: {source: "device:0", intrinsics: [600.0, 600.0, 320.0, 240.0]}
  - id: detector
    kind: human-detector
  - id: alignment
    kind: alignment
    params: {pixel_keypoints: true}
"""

COORDINATOR = """\
workspace: w
device: coordinator
zenoh:
  listen: [tcp/127.0.0.1:7447]
nodes:
  - id: coordinator
    kind: coordinator
    params: {game: paper-1h1r}
  - id: referee
    kind: game-referee
    params: {game: paper-1h1r}
"""


def _dev(text: str, name: str = "d.yaml") -> DeviceFile:
    return parse_device(text, name)


def _errors(*devices: DeviceFile, one_host: bool = True) -> list[str]:
    return [f.message for f in check_set(devices, one_host=one_host) if f.level == ERROR]


# --------------------------------------------------------------------------- settings


def test_a_setting_goes_to_every_node_with_that_parameter_unless_the_node_sets_it() -> None:
    text = ROBOT.replace(
        "params: {pixel_keypoints: true}", "params: {pixel_keypoints: true, camera_mount: [0, 0, 1, 0, 0, 0]}"
    )
    dev = _dev(text + "  - id: augment\n    kind: augment-cloud\n")
    params = {n.id: n.params for n in dev.nodes}
    assert params["detector"]["robot_id"] == "robot1" and params["camera"]["robot_id"] == "robot1"
    assert "camera_mount" not in params["detector"]  # the detector has no such parameter
    assert params["alignment"]["camera_mount"] == [0, 0, 1, 0, 0, 0]  # its own wins
    assert params["augment"]["camera_mount"] == dev.settings["camera_mount"] == [0.1, 0.0, 0.45, 0.0, 0.0, 0.0]
    with pytest.raises(ConfigError, match=r"settings\.camera_mount: no node of this device reads it"):
        _dev(text)  # every node that has it sets its own


def test_a_setting_no_node_reads_is_an_error_naming_its_line() -> None:
    with pytest.raises(ConfigError) as err:
        _dev(ROBOT.replace("  robot_id: robot1\n", "  robot_id: robot1\n  camera_mont: [1, 2]\n"))
    assert err.value.message.startswith("d.yaml:5: settings.camera_mont: no node of this device reads it")


def test_a_bad_setting_is_reported_at_the_setting_not_at_the_node() -> None:
    with pytest.raises(ConfigError) as err:
        _dev(ROBOT.replace("[0.1, 0.0, 0.45, 0.0, 0.0, 0.0]", "[0.1, 0.0, fast, 0.0, 0.0, 0.0]"))
    assert err.value.message.startswith("d.yaml:5: settings.camera_mount[2]: expected a number")


# --------------------------------------------------------------------------- keypoints for alignment


def test_an_alignment_with_no_keypoint_source_is_an_error() -> None:
    text = ROBOT.replace("  - id: detector\n    kind: human-detector\n", "")
    (msg,) = _errors(_dev(text))
    assert msg.startswith(
        "d.yaml:12: nodes[alignment]: alignment: no node of these device files publishes robot keypoints"
    )


def test_the_detectors_pixels_need_pixel_keypoints_and_depth() -> None:
    (msg,) = _errors(_dev(ROBOT.replace("params: {pixel_keypoints: true}", "params: {}")))
    assert "nodes[alignment].params.pixel_keypoints: the keypoints of robot 'robot1' come from human-detector" in msg
    no_depth = ROBOT.replace("kind: camera\n", "kind: echo\n").replace(
        'params: {source: "device:0", intrinsics: [600.0, 600.0, 320.0, 240.0]}', "params: {}"
    )
    msgs = _errors(_dev(no_depth))
    assert len(msgs) == 2 and all("pixel keypoints of robot 'robot1' need its" in m for m in msgs)
    assert _errors(_dev(ROBOT)) == []


def test_keypoints_may_come_from_another_file_of_the_set() -> None:
    robot = _dev(ROBOT.replace("  - id: detector\n    kind: human-detector\n", ""), "robot.yaml")
    sensors = _dev(
        "workspace: w\ndevice: sensors\nzenoh:\n  listen: [tcp/127.0.0.1:7450]\nnodes:\n"
        "  - id: detector\n    kind: human-detector\n    params: {robot_id: robot1}\n",
        "sensors.yaml",
    )
    assert _errors(robot, sensors) == []


# --------------------------------------------------------------------------- the game's holograms


def test_the_coordinator_preloads_the_holograms_of_its_game() -> None:
    got = preload(CoordinatorParams(game="paper-1h1r"))
    assert {h.id for h in got} == load_game("paper-1h1r").hologram_ids
    carrot = next(h for h in got if h.id == "carrot")
    assert carrot.orientation == pytest.approx((0.0, 0.0, 0.258819, 0.965926), abs=1e-6)  # yaw 30 degrees
    with pytest.raises(ConfigError, match="'apple' twice"):
        preload(CoordinatorParams(game="paper-1h1r", holograms=[PreloadHologram("apple", "apple")]))


def test_a_referee_whose_holograms_no_coordinator_holds_is_an_error() -> None:
    assert _errors(_dev(COORDINATOR)) == []
    partial = COORDINATOR.replace(
        "params: {game: paper-1h1r}\n  - id: referee",
        "params:\n      holograms: [{id: apple, model: apple}]\n  - id: referee",
    )
    (msg,) = _errors(_dev(partial))
    assert "nodes[referee].params.game: the game's holograms bottle, cabbage, carrot, roman_tomato, tomato" in msg
    alone = _dev(
        COORDINATOR.replace("  - id: coordinator\n    kind: coordinator\n    params: {game: paper-1h1r}\n", "")
    )
    assert _errors(alone) == []  # no coordinator in the set: a note, not an error
    assert any(f.level == "note" for f in check_set([alone]))


# --------------------------------------------------------------------------- ports


def test_two_devices_on_one_port_clash_unless_they_run_apart() -> None:
    a = _dev(COORDINATOR, "a.yaml")
    b = _dev(ROBOT.replace("7448", "7447"), "b.yaml")
    (msg,) = _errors(a, b)
    assert msg.startswith("b.yaml:7: zenoh.listen[0] tcp/127.0.0.1:7447: port 7447 is also listened on by a.yaml:")
    assert _errors(a, b, one_host=False) == []
    assert _errors(a, _dev(ROBOT, "b.yaml")) == []


def test_a_nodes_server_port_clashes_with_a_router_on_any_address() -> None:
    gateway = (
        "workspace: w\ndevice: gw\nzenoh:\n  listen: [tcp/127.0.0.1:9090]\nnodes:\n"
        "  - id: gateway\n    kind: gateway\n    params: {host: 0.0.0.0, port: 9090}\n"
    )
    (msg,) = _errors(_dev(gateway), one_host=False)  # one device: apart or not
    assert "nodes[gateway].params.port (0.0.0.0:9090): port 9090 is also listened on by" in msg


def test_the_shipped_one_machine_devices_do_not_clash(tmp_path: Path) -> None:
    deploy = Path(__file__).parents[2] / "deploy"
    devices = [load_device(deploy / f) for f in ("coordinator.yaml", "robot.yaml", "gateway.yaml")]
    assert _errors(*devices) == []


# --------------------------------------------------------------------------- the shipped lab set and its policy


def test_the_lab_set_passes_certs_then_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lab = copy_lab(tmp_path / "lab")
    files = sorted(str(p) for p in lab.glob("*.yaml"))
    assert main(["certs", *files]) == 0
    capsys.readouterr()
    assert main(["check", *files]) == 0
    out, err = capsys.readouterr()
    assert "error" not in err and "note" not in out
    robot = load_device(lab / "robot.yaml")
    kinds = {n.group: n for n in robot.nodes}
    assert {"ros2-bridge", "human-detector", "alignment", "vpt-worker", "robot-agent"} <= {n.kind for n in robot.nodes}
    assert kinds["alignment"].params["pixel_keypoints"] is True
    assert kinds["agent"].params["map"] == str(lab / "room" / "paper-1h1r.yaml")
    assert kinds["agent"].params["game"] == str(lab / "room" / "paper-1h1r-game.yaml")
    # one camera mount and one headset kind, read by every node that has them
    mounts = {str(n.params["camera_mount"]) for n in robot.nodes if "camera_mount" in n.params}
    assert mounts == {str(robot.settings["camera_mount"])}
    assert {n.group for n in robot.nodes if "camera_mount" in n.params} == {
        "ros2",
        "alignment",
        "augment-cloud",
        "augment-image",
    }
    assert all(n.params["headset"] == "hololens2" for n in robot.nodes if n.kind == "vpt-worker")
    coordinator = load_device(lab / "coordinator.yaml")
    assert {n.kind for n in coordinator.nodes} == {"coordinator", "game-referee"}
    # a file changed after certs: check says the policy is stale
    (lab / "robot.yaml").write_text((lab / "robot.yaml").read_text().replace("  - id: detector\n", "  - id: people\n"))
    assert main(["check", *files]) == 2
    err = capsys.readouterr().err
    assert "robot.yaml:" in err and "security.certs: " in err and "is stale" in err


def test_a_policy_made_on_a_machine_with_more_cores_fits_the_robot(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    lab = copy_lab(tmp_path / "lab")
    monkeypatch.setattr(os, "cpu_count", lambda: 8)
    make_certs(sorted(lab.glob("*.yaml")))
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    robot = load_device(lab / "robot.yaml")
    assert [n.id for n in robot.nodes if n.kind == "vpt-worker"] == ["vpt-0", "vpt-1"]
    assert any(c.startswith("access_control:") and "vpt-$*" in c for c in device_cfg(robot))


def test_a_robot_agent_that_names_no_map_is_noted() -> None:
    agent = "workspace: w\ndevice: r\nnodes:\n  - id: agent\n    kind: robot-agent\n    params: {robot_id: r1}\n"
    (note,) = check_set([_dev(agent)])
    assert note.level == "note" and "nodes[agent].params.map: names no map" in note.message
    assert check_set([_dev(agent.replace("{robot_id: r1}", "{robot_id: r1, map: paper-1h1r}"))]) == []
