"""Scenarios, the world built from them, the base, the camera and the referee."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sarw_edge.errors import ConfigError
from sarw_edge.geometry import matrix_from_yaw, pose_msg_from_matrix
from sarw_edge.protocol.frames import HologramState
from sarw_edge.sim.base import DiffDriveBase
from sarw_edge.sim.camera import DEFAULT_MOUNT, CameraModel, detect_heads, render
from sarw_edge.vpt.raycast import make_caster
from sarw_edge.workspace.files import builtin_scenarios, load_scenario
from sarw_edge.workspace.referee import Collected, Ended, Referee
from sarw_edge.workspace.scenario import parse_scenario
from sarw_edge.workspace.world import World


@pytest.fixture(scope="module")
def world() -> World:
    return World.build(load_scenario("paper-1h1r"))


def test_builtin_scenarios_load() -> None:
    names = builtin_scenarios()
    assert {"paper-1h1r", "paper-1h", "team-2h2r", "compact-1h1r"} <= set(names)
    for n in names:
        sc = load_scenario(n)
        assert len(sc.holograms) >= 4 and sc.humans
    assert len(load_scenario("team-2h2r").robots) == 2
    assert load_scenario("paper-1h").robots == []


def test_paper_layout_has_the_papers_hard_cases(world: World) -> None:
    sc = world.scenario
    assert len(sc.holograms) == 6
    h = sc.humans[0]
    behind = [
        x for x in sc.holograms if math.cos(math.atan2(x.position[1] - h.start[1], x.position[0] - h.start[0])) < 0
    ]
    assert len(behind) >= 2  # some behind the human
    assert max(x.position[2] for x in sc.holograms) >= 1.9  # one high up
    # one under the desk: below its top, inside its footprint
    desk = sc.furniture_named("desk")
    cab = world.hologram("cabbage")
    assert cab.position[2] < desk.size[2] and abs(cab.position[0] - desk.center[0]) < 0.6


def test_bad_scenarios_name_the_field() -> None:
    good = {
        "name": "x",
        "room": {},
        "furniture": [{"name": "t", "kind": "table", "center": [0, 0], "size": [1, 1, 0.7]}],
        "table": "t",
        "holograms": [{"id": "a", "model": "apple", "position": [1.0, 1.0, 0.0]}],
        "humans": [{"id": "h1", "start": [0, 0]}],
    }
    assert parse_scenario(good).name == "x"
    with pytest.raises(ConfigError) as err:
        parse_scenario({**good, "tabel": "t"})
    assert "tabel" in str(err.value)
    with pytest.raises(ConfigError) as err:
        parse_scenario({**good, "holograms": [{"id": "a", "model": "apple", "position": [9.0, 1.0, 0.0]}]})
    assert err.value.field == "scenario.holograms[0].position"
    with pytest.raises(ConfigError):
        parse_scenario({**good, "table": "nope"})
    with pytest.raises(ConfigError):
        load_scenario("no-such-scenario")


def test_table_slots_are_on_the_table_and_apart(world: World) -> None:
    slots = np.array([world.table_slot(k, 6) for k in range(6)])
    assert all(world.on_table(s) for s in slots)
    d = np.linalg.norm(slots[:, None, :2] - slots[None, :, :2], axis=2)
    assert d[~np.eye(6, dtype=bool)].min() > 0.15
    assert not world.on_table(world.hologram("bottle").position)


def test_diff_drive_respects_turtlebot2_limits_and_arrives() -> None:
    base = DiffDriveBase(0.0, 0.0, 0.0)
    base.follow([(2.0, 0.0), (2.0, 2.0)])
    vmax = wmax = 0.0
    for _ in range(400):
        base.step(0.05)
        vmax, wmax = max(vmax, abs(base.v)), max(wmax, abs(base.w))
    assert math.hypot(base.x - 2.0, base.y - 2.0) < 0.1
    assert vmax <= 0.7 + 1e-9 and wmax <= math.pi + 1e-9
    assert vmax > 0.6  # it does use its speed


def test_camera_sees_the_room_and_a_head_in_front_only(world: World) -> None:
    mesh = world.room_mesh
    caster = make_caster(mesh.vertices, mesh.faces)
    T_map_cam = matrix_from_yaw(0.0, (0.0, 0.0, 0.0)) @ DEFAULT_MOUNT
    cam = CameraModel(32, 20)
    fr = render(caster, cam, T_map_cam, world.scenario.room.height)
    assert fr.depth_mm.shape == (20, 32) and fr.rgb.shape == (20, 32, 3)
    assert len(fr.points) > 0 and np.all(fr.points[:, 2] > 0)  # optical frame: z forward
    rng = np.random.default_rng(0)
    head_front = matrix_from_yaw(math.pi, (3.0, 0.1, 1.6))
    dets = detect_heads(caster, cam, T_map_cam, {"h1": head_front}, rng)
    assert len(dets) == 1 and {k.name for k in dets[0].keypoints} >= {"left_eye", "right_eye", "neck"}
    eye = next(k for k in dets[0].keypoints if k.name == "left_eye").position
    assert 2.5 < eye[2] < 3.5  # about 3 m in front of the camera
    head_behind = matrix_from_yaw(0.0, (-2.0, 0.0, 1.6))
    assert detect_heads(caster, cam, T_map_cam, {"h1": head_behind}, rng) == []


def _state(hid: str, p: tuple[float, float, float], owner: str = "", version: int = 1) -> HologramState:
    return HologramState(hid, "m", pose_msg_from_matrix(matrix_from_yaw(0.0, p)), owner, version=version)


def test_referee_credits_the_last_holder_and_ends() -> None:
    sc = load_scenario("compact-1h1r")
    w = World.build(sc)
    ref = Referee(sc.game, started_at=10.0)
    top = [w.table_slot(k, 4) for k in range(4)]
    assert ref.update([_state("apple", (0.0, 0.0, 0.0), "r1")], 11.0) == []
    evs = ref.update([_state("apple", top[0], "")], 12.0)
    assert evs == [Collected("apple", "r1", 2.0)]
    evs = ref.update([_state(h.id, top[i], "") for i, h in enumerate(sc.holograms)], 20.0)
    assert isinstance(evs[-1], Ended) and evs[-1].reason == "complete" and evs[-1].t == 10.0
    assert "4/4 collected" in ref.summary()
