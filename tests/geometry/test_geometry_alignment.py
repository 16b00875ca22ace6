"""Alignment: the fit, the headset track and the multi-human aligner.

Noise stated: keypoints 2 cm std on each axis, headset stamps 10 ms ahead of
the robots' (1 ms jitter); two humans, two robots, 15 Hz detections, 60 Hz
headset poses.
"""

from __future__ import annotations

import numpy as np
import pytest

from sarw_edge import geometry as g
from sarw_edge.errors import GeometryError
from sarw_edge.geometry.head import head_from_detection, up_in_camera
from sarw_edge.protocol.frames import Detection
from tests.geometry.align_scenario import (
    CLOCK_SKEW,
    Human,
    Robot,
    default_humans,
    default_robots,
    detections,
    headset_stamp,
)


def test_fit_recovers_yaw_and_translation_exactly() -> None:
    rng = np.random.default_rng(0)
    b = rng.uniform(-2, 2, size=(30, 3))
    T = g.matrix_from_yaw(1.1, (0.5, -1.0, 0.3))
    a = g.transform_points(T, b)
    fit = g.fit_yaw_translation(a, b)
    assert fit.yaw == pytest.approx(1.1)
    assert np.allclose(fit.translation, [0.5, -1.0, 0.3])
    assert fit.rms < 1e-9
    # standing still: the positions say nothing of yaw; the faces' yaws do
    still = np.zeros((20, 3))
    fit2 = g.fit_yaw_translation(still + np.array([1.0, 2.0, 0.0]), still, np.full(20, 0.4), np.full(20, 0.3))
    assert fit2.yaw == pytest.approx(0.4)
    assert np.allclose(fit2.translation, [1, 2, 0])


def test_headset_track_interpolates_and_bounds() -> None:
    tr = g.HeadsetTrack(keep_s=5.0, tolerance=0.1)
    for i in range(11):
        tr.add(i * 0.1, g.matrix_from_yaw(0.1 * i, (i * 0.1, 0, 0)))
    assert np.allclose(tr.positions_at([0.55])[0], [0.55, 0, 0])
    assert tr.yaws_at([0.55])[0] == pytest.approx(0.55)
    assert np.all(np.isnan(tr.positions_at([1.5])))
    T = tr.pose_at(0.25)
    assert T is not None and g.yaw_of_transform(T) == pytest.approx(0.25)
    assert tr.pose_at(-1.0) is None


def _sightings(
    robot: Robot, dets: list[Detection], truth: list[str], t: float
) -> tuple[list[g.HeadSighting], list[str]]:
    """Head sightings in map; noisy keypoints that are refused (eyes closer than
    2 cm under 2 cm noise) are dropped, as the node counts and drops them."""
    up = up_in_camera(robot.T_map_cam)
    out, kept = [], []
    for d, who in zip(dets, truth, strict=True):
        try:
            est = head_from_detection(d, up)
        except GeometryError:
            continue
        T = robot.T_map_cam @ est.T_cam_head
        out.append(g.HeadSighting(t, robot.robot_id, T[:3, 3], g.yaw_of_transform(T), est.yaw_sigma))
        kept.append(who)
    return out, kept


def _run(
    humans: list[Human],
    robots: list[Robot],
    seconds: float,
    seed: int = 0,
    aligner: g.Aligner | None = None,
    start: float = 0.0,
) -> tuple[g.Aligner, int, int]:
    rng = np.random.default_rng(seed)
    al = aligner or g.Aligner()
    swaps = matched = 0
    t = start
    dt_head, dt_robot = 1 / 60, 1 / 15
    next_robot = start
    while t < seconds:
        for h in humans:
            al.add_headset(h.human_id, headset_stamp(t, rng), h.T_holo_head(t))
        if t >= next_robot - 1e-9:
            next_robot += dt_robot
            for r in robots:
                dets, truth = detections(humans, r, t, rng)
                sights, truth = _sightings(r, dets, truth, t)
                got = al.observe(sights)
                for gid, true_id in zip(got, truth, strict=True):
                    if gid is not None:
                        matched += 1
                        swaps += gid != true_id
        t += dt_head
    return al, swaps, matched


def test_two_humans_converge_and_are_never_swapped() -> None:
    humans = default_humans()
    al, swaps, matched = _run(humans, default_robots(), 12.0)
    assert swaps == 0
    assert matched > 500
    for h in humans:
        est = al.alignment(h.human_id)
        assert est is not None, h.human_id
        d, ang = g.transform_error(est.T_map_holo, h.T_map_holo)
        assert d < 0.02, (h.human_id, d)
        assert np.degrees(ang) < 1.0, (h.human_id, np.degrees(ang))
        # the clock offset is estimated within a step of the grid
        assert abs(est.time_offset - CLOCK_SKEW) <= 0.0051
        assert est.confidence(12.0, 30.0) > 0.5
        # and the head lands where it is: the sightings agree with the aligned headset
        T = al.head_in_map(h.human_id, 11.9 + CLOCK_SKEW)
        assert T is not None
        d, ang = g.transform_error(T, h.T_map_head(11.9))
        assert d < 0.02 and np.degrees(ang) < 1.0


def test_head_in_map_follows_odometry_when_unseen() -> None:
    humans = default_humans()
    al, _, _ = _run(humans, default_robots(), 10.0)
    # no robot sees anyone any more: the headset's odometry carries on
    rng = np.random.default_rng(5)
    for i in range(120):
        t = 10.0 + i / 60
        for h in humans:
            al.add_headset(h.human_id, headset_stamp(t, rng), h.T_holo_head(t))
    t = 11.9
    for h in humans:
        T = al.head_in_map(h.human_id, t + CLOCK_SKEW)
        assert T is not None
        d, ang = g.transform_error(T, h.T_map_head(t))
        assert d < 0.03 and np.degrees(ang) < 1.5
        est = al.alignment(h.human_id)
        assert est is not None
        assert est.confidence(40.0, 30.0) < est.confidence(12.0, 30.0)


def test_two_still_humans_wait_instead_of_guessing() -> None:
    humans = [
        Human("alice", g.matrix_from_yaw(0.3, (1, 0, -1.5)), "still", (3.0, 0.5), phase=np.pi),
        Human("bob", g.matrix_from_yaw(-1.0, (0, 2, -1.5)), "still", (3.0, -0.5), phase=np.pi),
    ]
    al, swaps, matched = _run(humans, default_robots()[:1], 5.0)
    assert swaps == 0 and matched == 0
    assert al.alignment("alice") is None and al.alignment("bob") is None


def test_one_still_human_is_aligned_from_face_yaw() -> None:
    human = Human("alice", g.matrix_from_yaw(0.3, (1, 0, -1.5)), "still", (3.0, 0.5), phase=np.pi - 0.2)
    al, swaps, _ = _run([human], default_robots(), 8.0)
    est = al.alignment("alice")
    assert est is not None and swaps == 0
    d, ang = g.transform_error(est.T_map_holo, human.T_map_holo)
    # standing still, the yaw comes from noisy faces only: coarser, still usable
    assert d < 0.05 and np.degrees(ang) < 6.0


def test_a_relocalised_headset_is_aligned_again() -> None:
    humans = default_humans()
    al, swaps, _ = _run(humans, default_robots(), 8.0)
    assert swaps == 0
    # alice's headset relocalises: its world jumps by 0.5 m and 20 degrees
    humans[0].T_map_holo = humans[0].T_map_holo @ g.matrix_from_yaw(np.radians(20.0), (0.5, -0.2, 0.0))
    al, swaps, _ = _run(humans, default_robots(), 20.0, seed=1, aligner=al, start=8.0)
    assert swaps == 0
    for h in humans:
        est = al.alignment(h.human_id)
        assert est is not None
        d, ang = g.transform_error(est.T_map_holo, h.T_map_holo)
        assert d < 0.02 and np.degrees(ang) < 1.0, (h.human_id, d, np.degrees(ang))
