"""The simulated camera's photograph of a person, seen by the real detector.

A head stands ``d`` metres in front of a TurtleBot's camera (0.45 m up,
tilted up 20 degrees) in the compact room; the camera renders it at 640 x 480
as the shipped photograph (``sarw_edge.sim.photo``), and BlazePose looks
for people in the colour image."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sarw_edge.geometry import camera_mount, matrix_from_yaw
from sarw_edge.people.blazepose import BlazePose, head_keypoints
from sarw_edge.sim.camera import CameraModel, Frame, render
from sarw_edge.sim.photo import astronaut, facing_deg, photo_point_in_map
from sarw_edge.vpt.raycast import make_caster
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.world import World

CAMERA = CameraModel(640, 480)
T_MAP_CAM = matrix_from_yaw(0.0, (-2.2, 0.0, 0.0)) @ camera_mount((0.10, 0.0, 0.45), 0.0, -0.35, 0.0)
EYE_HEIGHT = 1.6


@pytest.fixture(scope="module")
def room() -> tuple[object, float]:
    world = World.build(load_scenario("compact-1h1r"))
    return make_caster(world.room_mesh.vertices, world.room_mesh.faces), world.scenario.room.height


def head_at(d: float, turned_deg: float) -> np.ndarray:
    """A head ``d`` m ahead of the camera, facing it, then turned by ``turned_deg``."""
    return matrix_from_yaw(math.radians(180.0 + turned_deg), (T_MAP_CAM[0, 3] + d, 0.0, EYE_HEIGHT))


def shot(room: tuple[object, float], T_head: np.ndarray) -> Frame:
    caster, height = room
    return render(caster, CAMERA, T_MAP_CAM, height, {"h1": T_head}, room_step=4)  # type: ignore[arg-type]


def pixel_of(p_map: np.ndarray) -> tuple[float, float, float]:
    T = np.linalg.inv(T_MAP_CAM)
    q = T[:3, :3] @ p_map + T[:3, 3]
    return (CAMERA.fx * q[0] / q[2] + CAMERA.cx, CAMERA.fx * q[1] / q[2] + CAMERA.cy, float(q[2]))


@pytest.mark.parametrize("d", [1.0, 2.0, 4.0])
def test_the_person_facing_the_camera_is_found_with_the_eyes_where_they_are(
    blazepose: BlazePose, room: tuple[object, float], d: float
) -> None:
    T_head = head_at(d, 0.0)
    fr = shot(room, T_head)
    dets = blazepose.detect(fr.rgb)
    assert len(dets) == 1, f"{len(dets)} people found at {d} m"
    kp = head_keypoints(blazepose.landmarks(fr.rgb, dets[0].roi))
    photo = astronaut()
    for name in ("left_eye", "right_eye"):
        want = pixel_of(photo_point_in_map(photo, T_head, *photo.points[name]))
        got = kp[name]
        # 4 px (1 cm across the face at 1 m, 4.5 cm at 4 m) or a quarter of
        # the eyes' distance in the image, whichever is larger
        tol = max(4.0, 0.25 * CAMERA.fx * 0.063 / want[2])
        assert math.dist(got[:2], want[:2]) <= tol, f"{name} at {d} m: {got[:2]} against {want[:2]}"
        # the depth under the eye is the photograph's, as the truth says
        u, v = round(want[0]), round(want[1])
        assert abs(fr.depth_mm[v, u] / 1000.0 - want[2]) < 0.01


@pytest.mark.parametrize(("d", "turned"), [(1.0, 180.0), (2.0, 180.0), (4.0, 180.0), (2.0, 75.0), (2.0, -90.0)])
def test_nobody_is_found_when_the_head_faces_away(
    blazepose: BlazePose, room: tuple[object, float], d: float, turned: float
) -> None:
    T_head = head_at(d, turned)
    assert facing_deg(T_head, T_MAP_CAM[:3, 3]) > 60.0
    fr = shot(room, T_head)
    assert blazepose.detect(fr.rgb) == []


def test_a_turned_head_is_foreshortened_and_the_depth_follows_its_plane(room: tuple[object, float]) -> None:
    front, turned = shot(room, head_at(2.0, 0.0)), shot(room, head_at(2.0, 45.0))
    caster, height = room
    bare = render(caster, CAMERA, T_MAP_CAM, height, room_step=4)  # type: ignore[arg-type]
    covered = [np.count_nonzero(np.any(f.rgb != bare.rgb, axis=2)) for f in (front, turned)]
    assert 0.55 < covered[1] / covered[0] < 0.85  # cos 45 = 0.71
    # across the turned photograph the depth runs from near to far
    rows, cols = np.nonzero(np.any(turned.rgb != bare.rgb, axis=2))
    left, right = (
        turned.depth_mm[rows[cols == cols.min()][0], cols.min()],
        turned.depth_mm[rows[cols == cols.max()][0], cols.max()],
    )
    assert abs(int(left) - int(right)) > 150
    # the cloud has the photograph's points (from the final depth): one near the eyes
    T = np.linalg.inv(T_MAP_CAM)
    eyes = T[:3, :3] @ head_at(2.0, 45.0)[:3, 3] + T[:3, 3]
    assert float(np.min(np.linalg.norm(turned.points - eyes, axis=1))) < 0.03
