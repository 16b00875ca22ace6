"""The interaction rule (floor circles, fcl) and the carry state machine."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from sarw_edge.errors import GeometryError
from sarw_edge.geometry.transforms import matrix_from_pose, matrix_from_yaw, pose_msg_from_matrix
from sarw_edge.manipulation import (
    Carry,
    CarryError,
    CarryState,
    EndEffector,
    GroundRule,
    ManipulatorReach,
    floor_circles_touch,
    sphere_centers_in_map,
)
from sarw_edge.protocol.frames import Pose


def test_floor_circles_use_the_enlarged_radii_and_ignore_height() -> None:
    centers = np.array([[1.0, 0.0, 0.0], [1.19, 0.0, 5.0], [1.21, 0.0, 0.0], [0.0, -1.2, 0.3]])
    radii = np.array([0.5, 0.5, 0.5, 0.5])
    # (0.5 + 0.5) * 1.2 = 1.2
    got = floor_circles_touch((0.0, 0.0, 0.0), 0.5, centers, radii)
    assert got.tolist() == [True, True, False, True]
    assert floor_circles_touch((0.0, 0.0, 0.0), 0.5, centers, radii, enlarge=0.0).tolist() == [
        True,
        False,
        False,
        False,
    ]
    assert floor_circles_touch((0, 0, 0), 0.5, np.zeros((0, 3)), np.zeros(0)).shape == (0,)
    with pytest.raises(GeometryError, match="radii"):
        floor_circles_touch((0, 0, 0), 0.5, centers, radii[:2])


def test_ground_rule_moves_model_sphere_centres_into_map() -> None:
    rule = GroundRule(radius=0.3)
    # the sphere centre sits 1 m along the hologram's own x; the hologram is turned 90 degrees
    T_holo = matrix_from_yaw(np.pi / 2, (2.0, 0.0, 0.0))
    c_map = sphere_centers_in_map(T_holo[None], [[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(c_map, [[2.0, 1.0, 0.0]], atol=1e-12)
    near = matrix_from_yaw(0.0, (2.0, 0.5, 0.0))
    far = matrix_from_yaw(0.0, (0.0, 0.0, 0.0))
    got_near = rule.reachable(near, T_holo[None], [[1.0, 0.0, 0.0]], [0.2])
    got_far = rule.reachable(far, T_holo[None], [[1.0, 0.0, 0.0]], [0.2])
    assert got_near.tolist() == [True] and got_far.tolist() == [False]
    assert rule.reachable(Pose((2.0, 0.5, 0.0)), T_holo[None], [[1.0, 0.0, 0.0]], [0.2]).tolist() == [True]


@settings(max_examples=50, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(0.05, 1.0), st.floats(0.05, 1.0), st.floats(0, 1))
def test_floor_rule_is_symmetric_and_monotone_in_enlarge(x: float, y: float, r1: float, r2: float, e: float) -> None:
    a = floor_circles_touch((0.0, 0.0, 0.0), r1, [[x, y, 0.0]], [r2], e)[0]
    b = floor_circles_touch((x, y, 9.0), r2, [[0.0, 0.0, 0.0]], [r1], e)[0]
    assert a == b
    if a:
        assert floor_circles_touch((0.0, 0.0, 0.0), r1, [[x, y, 0.0]], [r2], e + 0.1)[0]


def test_manipulator_touch_with_fcl() -> None:
    box = trimesh.creation.box((0.2, 0.2, 0.2))
    reach = ManipulatorReach(EndEffector("sphere", (0.05,)))
    T_holo = matrix_from_pose((1.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0))
    inside = matrix_from_pose((1.0, 0.0, 0.62), (0.0, 0.0, 0.0, 1.0))  # 0.02 into the top face
    above = matrix_from_pose((1.0, 0.0, 0.70), (0.0, 0.0, 0.0, 1.0))  # 0.05 above the top face
    assert reach.touches(inside, T_holo, "box", box.vertices, box.faces)
    assert not reach.touches(above, T_holo, "box", box.vertices, box.faces)
    near = ManipulatorReach(EndEffector("box", (0.05, 0.05, 0.05)), margin=0.1)
    assert near.touches(above, T_holo, "box", box.vertices, box.faces)
    assert near.touching(above, [("a", T_holo, "box", box.vertices, box.faces)]) == ["a"]
    with pytest.raises(GeometryError, match="end effector"):
        ManipulatorReach(EndEffector("cone", (1.0,)))


def test_carry_follows_with_a_fixed_grasp_offset_at_its_rate() -> None:
    c = Carry(rate_hz=10.0)
    T_robot = matrix_from_yaw(0.0, (0.0, 0.0, 0.0))
    T_holo = matrix_from_pose((0.5, 0.0, 0.8), (0.0, 0.0, 0.0, 1.0))
    c.start("h", T_robot, T_holo)
    assert c.state is CarryState.CLAIMING
    assert c.follow(T_robot, 0.0) is None
    c.granted()
    turned = matrix_from_yaw(np.pi / 2, (1.0, 0.0, 0.0))
    p = c.follow(turned, 0.0)
    assert p is not None
    np.testing.assert_allclose(p.position, (1.0, 0.5, 0.8), atol=1e-9)
    assert c.follow(turned, 0.05) is None  # faster than 10 Hz
    assert c.follow(turned, 0.1) is not None
    down = c.put_down(floor_z=0.0)
    assert down is not None and down.position[2] == 0.0 and c.state is CarryState.RELEASING
    c.released()
    assert c.state is CarryState.IDLE and c.hologram_id == ""
    with pytest.raises(CarryError, match="expected state carrying"):
        c.put_down()


def test_carry_refusal_and_loss_return_to_idle() -> None:
    c = Carry()
    c.start("h", Pose(), Pose((1.0, 0.0, 0.0)))
    c.refused()
    assert c.state is CarryState.IDLE
    c.start("h", Pose(), Pose((1.0, 0.0, 0.0)))
    c.granted()
    c.lost()
    assert c.state is CarryState.IDLE
    with pytest.raises(CarryError):
        c.granted()
    c.start("h", Pose(), Pose((1.0, 0.0, 0.0)))
    c.granted()
    place = pose_msg_from_matrix(np.eye(4))
    assert c.put_down(place=place) == place
