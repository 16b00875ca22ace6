"""Property and analytic tests of quaternions, SE(3) and Unity axes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarw_edge import geometry as g
from sarw_edge.errors import GeometryError
from sarw_edge.protocol.frames import Pose

finite = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False, allow_infinity=False)
quat_st = st.tuples(finite, finite, finite, finite).filter(lambda q: np.linalg.norm(q) > 1e-2)
vec_st = st.tuples(finite, finite, finite)


def _T(p: tuple[float, ...], q: tuple[float, ...]) -> np.ndarray:
    return g.matrix_from_pose(p, q)


def _rot_close(qa: np.ndarray, qb: np.ndarray, atol: float = 1e-9) -> bool:
    return bool(np.allclose(g.matrix_from_quat(qa), g.matrix_from_quat(qb), atol=atol))


@settings(max_examples=60, deadline=None)
@given(quat_st, vec_st)
def test_inverse_composes_to_identity(q: tuple[float, ...], p: tuple[float, ...]) -> None:
    T = _T(p, q)
    assert np.allclose(T @ g.invert_transform(T), np.eye(4), atol=1e-9)
    assert np.allclose(g.invert_transform(T), np.linalg.inv(T), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(quat_st, vec_st, quat_st, vec_st, vec_st)
def test_composition_cancels_inner_indices(
    q1: tuple[float, ...], p1: tuple[float, ...], q2: tuple[float, ...], p2: tuple[float, ...], x: tuple[float, ...]
) -> None:
    T_a_b = _T(p1, q1)
    T_b_c = _T(p2, q2)
    T_a_c = T_a_b @ T_b_c
    via = g.transform_points(T_a_b, g.transform_points(T_b_c, np.array([x])))
    assert np.allclose(g.transform_points(T_a_c, np.array([x])), via, atol=1e-8)
    # the quaternion product is the matrix product
    qa, qb = g.check_quat(q1), g.check_quat(q2)
    assert _rot_close(g.quat_multiply(qa, qb), g.quat_from_matrix(T_a_c[:3, :3]))


@settings(max_examples=60, deadline=None)
@given(quat_st, vec_st)
def test_pose_matrix_round_trip(q: tuple[float, ...], p: tuple[float, ...]) -> None:
    T = _T(p, q)
    p2, q2 = g.pose_from_matrix(T)
    assert np.allclose(p2, p)
    assert q2[3] >= 0.0
    assert _rot_close(q2, g.check_quat(q))
    assert np.allclose(g.matrix_from_pose(p2, q2), T, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(quat_st, quat_st)
def test_slerp_endpoints_and_midpoint(a: tuple[float, ...], b: tuple[float, ...]) -> None:
    qa, qb = g.check_quat(a), g.check_quat(b)
    assert _rot_close(g.quat_slerp(qa, qb, 0.0), qa, 1e-7)
    assert _rot_close(g.quat_slerp(qa, qb, 1.0), qb, 1e-7)
    mid = g.quat_slerp(qa, qb, 0.5)
    total = g.quat_angle(qa, qb)
    assert abs(g.quat_angle(qa, mid) - total / 2) < 1e-6
    assert abs(g.quat_angle(mid, qb) - total / 2) < 1e-6


def test_batch_forms_match_single() -> None:
    rng = np.random.default_rng(0)
    q = rng.normal(size=(7, 4))
    p = rng.normal(size=(7, 3))
    Ts = g.matrices_from_poses(p, q)
    assert Ts.shape == (7, 4, 4)
    for i in range(7):
        assert np.allclose(Ts[i], g.matrix_from_pose(p[i], q[i]))
    inv = g.invert_transforms(Ts)
    assert np.allclose(Ts @ inv, np.eye(4), atol=1e-9)
    p2, q2 = g.poses_from_matrices(Ts)
    assert p2.shape == (7, 3) and q2.shape == (7, 4)
    assert np.allclose(g.matrices_from_poses(p2, q2), Ts)
    t = np.linspace(0, 1, 7)
    s = g.quat_slerp(q[0], q[1], t)
    assert s.shape == (7, 4)


def test_yaw_helpers() -> None:
    for yaw in (-3.0, -1.0, 0.0, 0.4, 2.9):
        q = g.quat_from_yaw(yaw)
        assert abs(g.yaw_from_quat(q) - yaw) < 1e-12
        T = g.matrix_from_yaw(yaw, (1, 2, 3))
        assert abs(g.yaw_of_transform(T) - yaw) < 1e-12
    q = g.quat_from_rpy(0.2, -0.3, 1.1)
    r, p, y = g.rpy_from_quat(q)
    assert np.allclose([r, p, y], [0.2, -0.3, 1.1])
    level = g.level_transform(g.matrix_from_pose((1, 2, 3), q))
    assert np.allclose(level[2, :3], [0, 0, 1])
    assert abs(g.yaw_of_transform(level) - 1.1) < 1e-9


def test_quat_rotate_and_mean() -> None:
    q = g.quat_from_yaw(np.pi / 2)
    assert np.allclose(g.quat_rotate(q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0])
    qs = g.quat_from_yaw(np.array([0.1, 0.2, 0.3]))
    assert abs(g.yaw_from_quat(g.quat_mean(qs)) - 0.2) < 1e-3


def test_degenerate_quaternion_refused() -> None:
    with pytest.raises(GeometryError, match="non-zero"):
        g.check_quat([0, 0, 0, 0])
    with pytest.raises(GeometryError, match="shape"):
        g.check_quat([0, 0, 1])
    with pytest.raises(GeometryError, match="last row"):
        g.check_transform(np.ones((4, 4)))


def test_pose_msg_round_trip() -> None:
    pose = Pose((1.0, 2.0, 3.0), tuple(g.quat_from_yaw(0.7).tolist()))  # type: ignore[arg-type]
    T = g.matrix_from_pose_msg(pose)
    back = g.pose_msg_from_matrix(T)
    assert np.allclose(back.position, pose.position)
    assert np.allclose(back.orientation, pose.orientation)
    ts = g.transform_msg_from_matrix("map", "base_link", 4.0, T)
    assert np.allclose(g.matrix_from_transform_msg(ts), T)


# --------------------------------------------------------------------------- Unity axes


@settings(max_examples=60, deadline=None)
@given(vec_st, quat_st, vec_st)
def test_unity_round_trip(p: tuple[float, ...], q: tuple[float, ...], s: tuple[float, ...]) -> None:
    assert np.allclose(g.position_unity_from_ros(g.position_ros_from_unity(p)), p)
    assert np.allclose(g.quat_unity_from_ros(g.quat_ros_from_unity(q)), q)
    assert np.allclose(g.scale_unity_from_ros(g.scale_ros_from_unity(s)), s)
    assert np.allclose(g.position_ros_from_unity(g.position_unity_from_ros(p)), p)


@settings(max_examples=60, deadline=None)
@given(quat_st, vec_st)
def test_unity_quaternion_is_the_reflected_rotation(q: tuple[float, ...], v: tuple[float, ...]) -> None:
    # rotating in Unity and converting equals converting and rotating in ROS
    qu = g.check_quat(q)
    r_u = g.matrix_from_quat(qu)
    v_ros = g.position_ros_from_unity(r_u @ np.asarray(v))
    r_r = g.matrix_from_quat(g.quat_ros_from_unity(qu))
    assert np.allclose(r_r @ g.position_ros_from_unity(v), v_ros, atol=1e-9)


def test_unity_axes_named_directions() -> None:
    # Unity forward (z) is ROS x; Unity right (x) is ROS -y; Unity up (y) is ROS z
    assert np.allclose(g.position_ros_from_unity([0, 0, 1]), [1, 0, 0])
    assert np.allclose(g.position_ros_from_unity([1, 0, 0]), [0, -1, 0])
    assert np.allclose(g.position_ros_from_unity([0, 1, 0]), [0, 0, 1])
    assert np.linalg.det(g.UNITY_TO_ROS) == pytest.approx(-1.0)


def _normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


@settings(max_examples=30, deadline=None)
@given(vec_st)
def test_mesh_winding_keeps_normals_outward(offset: tuple[float, ...]) -> None:
    import trimesh

    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    v_r = np.asarray(box.vertices) + np.asarray(offset)
    f_r = np.asarray(box.faces)
    n_r = _normals(v_r, f_r)
    v_u, f_u = g.mesh_unity_from_ros(v_r, f_r)
    v_back, f_back = g.mesh_ros_from_unity(v_u, f_u)
    assert np.allclose(v_back, v_r)
    assert np.array_equal(f_back, f_r)
    # the axis change C has det -1, so (Ca) x (Cb) = -C (a x b): without the
    # swap the cross-product normal would point inward; with it, the normal is
    # carried along as a vector, like the positions
    n_u = _normals(v_u, f_u)
    assert np.allclose(g.position_ros_from_unity(n_u), n_r, atol=1e-9)
    unswapped = _normals(v_u, f_r)
    assert np.allclose(g.position_ros_from_unity(unswapped), -n_r, atol=1e-9)
    # without swapping, a reflected mesh would have inward normals in a
    # right-handed frame: check the ROS mesh is outward (centroid test)
    c = v_r.mean(axis=0)
    centers = v_r[f_r].mean(axis=1)
    assert np.all(np.sum((centers - c) * n_r, axis=1) > 0)
    v_rr, f_rr = g.mesh_ros_from_unity(*g.mesh_unity_from_ros(v_r, f_r))
    centers2 = v_rr[f_rr].mean(axis=1)
    assert np.all(np.sum((centers2 - c) * _normals(v_rr, f_rr), axis=1) > 0)


@settings(max_examples=80, deadline=None)
@given(quat_st, vec_st, quat_st, vec_st)
def test_pose_msgs_compose_and_invert_as_matrices_do(
    q1: tuple[float, ...], p1: tuple[float, ...], q2: tuple[float, ...], p2: tuple[float, ...]
) -> None:
    a = Pose(position=p1, orientation=q1)  # type: ignore[arg-type]
    b = Pose(position=p2, orientation=q2)  # type: ignore[arg-type]
    want = g.pose_msg_from_matrix(g.matrix_from_pose_msg(a) @ g.matrix_from_pose_msg(b))
    got = g.compose_pose_msgs(a, b)
    np.testing.assert_allclose(got.position, want.position, atol=1e-9)
    assert got.orientation[3] >= 0.0
    assert _rot_close(np.array(got.orientation), np.array(want.orientation))
    np.testing.assert_allclose(np.linalg.norm(got.orientation), 1.0, atol=1e-12)
    inv = g.invert_pose_msg(a)
    np.testing.assert_allclose(g.matrix_from_pose_msg(inv), g.invert_transform(g.matrix_from_pose_msg(a)), atol=1e-9)


@pytest.mark.parametrize("bad", [(0.0, 0.0, 0.0, 0.0), (float("nan"), 0.0, 0.0, 1.0), (float("inf"), 0.0, 0.0, 1.0)])
def test_pose_msgs_with_a_bad_orientation_are_refused_naming_it(bad: tuple[float, ...]) -> None:
    ok = Pose(position=(1.0, 2.0, 3.0), orientation=(0.0, 0.0, 0.0, 1.0))
    broken = Pose(position=(1.0, 2.0, 3.0), orientation=bad)  # type: ignore[arg-type]
    for a, b in ((ok, broken), (broken, ok)):
        with pytest.raises(GeometryError, match=r"pose\.orientation"):
            g.compose_pose_msgs(a, b)
    with pytest.raises(GeometryError, match=r"pose\.orientation"):
        g.invert_pose_msg(broken)


def test_pose_msgs_with_a_huge_but_finite_orientation_normalise_it() -> None:
    huge = Pose(position=(1.0, 0.0, 0.0), orientation=(0.0, 0.0, 1e200, 1e200))
    got = g.compose_pose_msgs(Pose(), huge)
    np.testing.assert_allclose(got.orientation, (0.0, 0.0, 2**-0.5, 2**-0.5), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(vec_st, quat_st)
def test_one_pose_in_floats_converts_as_the_array_forms_do(p: tuple[float, ...], q: tuple[float, ...]) -> None:
    rp, rq = g.pose_ros_from_unity(p, q)
    np.testing.assert_array_equal(rp, g.position_ros_from_unity(p))
    np.testing.assert_array_equal(rq, g.quat_ros_from_unity(q))
    up, uq = g.pose_unity_from_ros(p, q)
    np.testing.assert_array_equal(up, g.position_unity_from_ros(p))
    np.testing.assert_array_equal(uq, g.quat_unity_from_ros(q))
