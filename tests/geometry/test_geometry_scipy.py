"""Quaternions and SE(3) against scipy's ``Rotation`` and ``Slerp`` as the
oracle, and the functions now computed by scipy against the numpy code they
replaced (``sarw_testkit/quat_numpy.py``)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from sarw_edge import geometry as g
from sarw_testkit import quat_numpy

ATOL = 5e-15


@pytest.fixture(scope="module")
def qs() -> np.ndarray:
    rng = np.random.default_rng(11)
    q = rng.normal(size=(400, 4))
    q[:4] = [[0, 0, 0, 1], [1, 0, 0, 0], [0, 0, 0, -1], [0, 0.7071067811865476, 0, 0.7071067811865476]]
    return g.check_quat(q)  # type: ignore[no-any-return]


def test_matrices(qs: np.ndarray) -> None:
    R = Rotation.from_quat(qs).as_matrix()
    assert np.allclose(g.matrix_from_quat(qs), R, atol=ATOL, rtol=0)
    assert np.allclose(g.matrix_from_quat(qs[5]), R[5], atol=ATOL, rtol=0)
    # batches of any shape
    assert g.matrix_from_quat(qs.reshape(20, 20, 4)).shape == (20, 20, 3, 3)
    back = g.quat_from_matrix(R)
    assert np.allclose(back, Rotation.from_matrix(R).as_quat(canonical=True), atol=1e-15 * 10, rtol=0)


def test_matrix_from_quat_equals_the_numpy_formula_it_replaced(qs: np.ndarray) -> None:
    for q in (qs, qs[7], qs.reshape(8, 50, 4), 3.0 * qs):
        assert np.allclose(g.matrix_from_quat(q), quat_numpy.matrix_from_quat(q), atol=ATOL, rtol=0)
    v = np.random.default_rng(1).normal(size=(400, 3))
    for q, x in [(qs, v), (qs[3], v), (qs[3], v[0]), (qs[:, None, :], v[None, :5]), (qs.reshape(20, 20, 4), v[0])]:
        got, want = g.quat_rotate(q, x), quat_numpy.quat_rotate(q, x)
        assert got.shape == want.shape and np.allclose(got, want, atol=1e-14, rtol=0)


def test_products_rotations_and_angles(qs: np.ndarray) -> None:
    a, b = qs[:200], qs[200:]
    ra, rb = Rotation.from_quat(a), Rotation.from_quat(b)
    want = (ra * rb).as_matrix()
    assert np.allclose(g.matrix_from_quat(g.quat_multiply(a, b)), want, atol=1e-14, rtol=0)
    v = np.random.default_rng(3).normal(size=(200, 3))
    assert np.allclose(g.quat_rotate(a, v), ra.apply(v), atol=1e-14, rtol=0)
    assert np.allclose(g.quat_angle(a, b), (ra.inv() * rb).magnitude(), atol=1e-7)
    assert np.allclose(g.quat_conjugate(a), ra.inv().as_quat(), atol=ATOL, rtol=0)
    axis, angle = v, np.linspace(-3.0, 3.0, 200)
    rv = axis / np.linalg.norm(axis, axis=1, keepdims=True) * angle[:, None]
    assert np.allclose(g.quat_from_axis_angle(axis, angle), Rotation.from_rotvec(rv).as_quat(), atol=1e-15 * 4)


def test_euler(qs: np.ndarray) -> None:
    rpy = np.random.default_rng(5).uniform(-3.0, 3.0, size=(200, 3))
    rpy[:, 1] /= 2.0  # pitch within (-pi/2, pi/2)
    want = Rotation.from_euler("xyz", rpy)  # fixed axes: Rz(yaw) Ry(pitch) Rx(roll), ROS's rpy
    got = g.quat_from_rpy(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    assert np.allclose(g.matrix_from_quat(got), want.as_matrix(), atol=1e-14, rtol=0)
    roll, pitch, yaw = g.rpy_from_quat(qs)
    ours = np.stack([roll, pitch, yaw], axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy's note on the gimbal-locked sample
        theirs = Rotation.from_quat(qs).as_euler("xyz")
    ok = np.abs(theirs[:, 1]) < 1.5  # away from gimbal lock, where the angles are unique (mod 2 pi)
    assert ok.sum() > 300
    assert np.allclose(np.angle(np.exp(1j * (ours[ok] - theirs[ok]))), 0.0, atol=1e-7)
    assert np.allclose(
        g.matrix_from_quat(g.quat_from_rpy(roll, pitch, yaw)), Rotation.from_quat(qs).as_matrix(), atol=1e-7
    )
    assert np.allclose(g.yaw_from_quat(g.quat_from_yaw(rpy[:, 2])), rpy[:, 2], atol=1e-14)


def test_slerp_and_mean(qs: np.ndarray) -> None:
    for i in range(0, 200, 7):
        q0, q1 = qs[i], qs[i + 200]
        t = np.linspace(0.0, 1.0, 11)
        want = Slerp([0.0, 1.0], Rotation.from_quat([q0, q1]))(t).as_matrix()
        got = g.matrix_from_quat(g.quat_slerp(np.broadcast_to(q0, (11, 4)), np.broadcast_to(q1, (11, 4)), t))
        assert np.allclose(got, want, atol=1e-12, rtol=0)
    w = np.random.default_rng(9).random(50)
    want_mean = Rotation.from_quat(qs[:50]).mean(weights=w).as_matrix()
    assert np.allclose(g.matrix_from_quat(g.quat_mean(qs[:50], w)), want_mean, atol=1e-12, rtol=0)


def test_se3(qs: np.ndarray) -> None:
    rng = np.random.default_rng(13)
    p = rng.normal(size=(200, 3))
    T = g.matrices_from_poses(p, qs[:200])
    r = Rotation.from_quat(qs[:200])
    assert np.allclose(T[:, :3, :3], r.as_matrix(), atol=ATOL, rtol=0) and np.allclose(T[:, :3, 3], p)
    inv = g.invert_transform(T[3])
    assert np.allclose(inv[:3, :3], r[3].inv().as_matrix(), atol=ATOL, rtol=0)
    assert np.allclose(inv[:3, 3], -r[3].inv().apply(p[3]), atol=1e-14, rtol=0)
    x = rng.normal(size=(30, 3))
    assert np.allclose(g.transform_points(T[4], x), r[4].apply(x) + p[4], atol=1e-14, rtol=0)
    pos, quat = g.poses_from_matrices(T)
    assert np.allclose(quat, r.as_quat(canonical=True), atol=1e-14, rtol=0) and np.allclose(pos, p)
    half = g.interpolate_transform(T[0], T[1], 0.5)
    want = Slerp([0.0, 1.0], r[:2])([0.5]).as_matrix()[0]
    assert np.allclose(half[:3, :3], want, atol=1e-12) and np.allclose(half[:3, 3], (p[0] + p[1]) / 2)
    d, ang = g.transform_error(T[0], T[1])
    assert d == pytest.approx(float(np.linalg.norm(p[0] - p[1])))
    assert ang == pytest.approx(float((r[0].inv() * r[1]).magnitude()), abs=1e-7)


@pytest.mark.parametrize(
    "bad", [[0.0, 0.0, 0.0, 0.0], [np.nan, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [[0, 0, 0, 1], [0, 0, 0, 0]]]
)
def test_matrix_from_quat_refuses_what_check_quat_refuses(bad: list[float]) -> None:
    from sarw_edge.errors import GeometryError

    with pytest.raises(GeometryError):
        g.matrix_from_quat(bad)
