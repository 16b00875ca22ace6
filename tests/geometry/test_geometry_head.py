"""The head frame from keypoints: exact cases, noise, degenerate input, 2D + depth."""

from __future__ import annotations

import numpy as np
import pytest

from sarw_edge import geometry as g
from sarw_edge.errors import GeometryError
from sarw_edge.geometry.camera import PinholeCamera, camera_mount
from sarw_edge.geometry.head import (
    depth_at,
    head_from_detection,
    head_from_pixels,
    head_from_points,
    head_keypoints,
    up_in_camera,
)
from sarw_edge.protocol.frames import Detection, Keypoint, KeypointSpace

# a camera 1.2 m up on a robot at (0, 0) facing +x, looking 10 degrees down
T_MAP_CAM = camera_mount((0.0, 0.0, 1.2), pitch=np.radians(10.0))


def _head_map(x: float, y: float, z: float, yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    return g.matrix_from_pose((x, y, z), g.quat_from_rpy(roll, pitch, yaw))


def test_optical_frame_convention() -> None:
    # the optical z axis is the body's forward, x its right, y its down
    T = camera_mount((0, 0, 1))
    assert np.allclose(T[:3, 2], [1, 0, 0]) and np.allclose(T[:3, 0], [0, -1, 0]) and np.allclose(T[:3, 1], [0, 0, -1])
    assert np.allclose(up_in_camera(T), [0, -1, 0])


@pytest.mark.parametrize("yaw", [0.0, 2.5, -1.2])
@pytest.mark.parametrize("tilt", [(0.0, 0.0), (0.4, 0.0), (-0.3, 0.25)])
def test_exact_keypoints_give_the_levelled_head(yaw: float, tilt: tuple[float, float]) -> None:
    T_map_head = _head_map(2.0, 0.3, 1.6, yaw, *tilt)
    T_cam_head = g.invert_transform(T_MAP_CAM) @ T_map_head
    kp = head_keypoints(T_cam_head)
    est = head_from_points(kp["left_eye"], kp["right_eye"], kp["neck"], up_in_camera(T_MAP_CAM), kp["nose"])
    got = T_MAP_CAM @ est.T_cam_head
    assert np.allclose(got[:3, 3], T_map_head[:3, 3], atol=1e-9)
    assert np.allclose(got[:3, 2], [0, 0, 1], atol=1e-9)  # z up, against gravity
    if tilt == (0.0, 0.0):
        assert abs(g.wrap_angle(g.yaw_of_transform(got) - yaw)) < 1e-9
    else:  # a tilted head: the eye line and nose still give the yaw within a few degrees
        assert abs(g.wrap_angle(g.yaw_of_transform(got) - yaw)) < np.radians(12)


def test_noise_is_tolerated_and_sigma_reported() -> None:
    rng = np.random.default_rng(0)
    T_map_head = _head_map(2.0, 0.0, 1.6, np.pi)  # facing the robot
    T_cam_head = g.invert_transform(T_MAP_CAM) @ T_map_head
    kp = head_keypoints(T_cam_head)
    up = up_in_camera(T_MAP_CAM)
    yaws, pos, sig = [], [], []
    for _ in range(400):
        noisy = {k: v + rng.normal(scale=0.02, size=3) for k, v in kp.items()}
        try:
            est = head_from_points(noisy["left_eye"], noisy["right_eye"], noisy["neck"], up, noisy["nose"])
        except GeometryError:
            continue
        T = T_MAP_CAM @ est.T_cam_head
        yaws.append(g.wrap_angle(g.yaw_of_transform(T) - np.pi))
        pos.append(T[:3, 3])
        sig.append(est.yaw_sigma)
    assert len(yaws) > 350
    assert abs(float(np.mean(yaws))) < 0.06
    assert np.allclose(np.mean(pos, axis=0), T_map_head[:3, 3], atol=0.005)
    # the reported sigma is the right size (within a factor 2 of the robust spread)
    mad = 1.4826 * float(np.median(np.abs(np.asarray(yaws) - np.median(yaws))))
    assert 0.5 < mad / float(np.median(sig)) < 2.0


def test_degenerate_input_refused_with_a_reason() -> None:
    up = np.array([0.0, -1.0, 0.0])
    eye = np.array([0.0, 0.0, 2.0])
    neck = np.array([0.0, 0.15, 2.0])
    dx, dy = np.array([0.03, 0.0, 0.0]), np.array([0.0, 0.03, 0.0])
    with pytest.raises(GeometryError, match="coincident") as e:
        head_from_points(eye, eye + 0.001, neck, up)
    assert e.value.cause == "head:eyes"
    with pytest.raises(GeometryError, match="neck"):
        head_from_points(eye + dx, eye - dx, eye - 5 * dy, up)  # neck above
    with pytest.raises(GeometryError, match="along gravity"):
        head_from_points(eye - dy, eye + dy, neck + 3 * dy, up)
    with pytest.raises(GeometryError, match="finite"):
        head_from_points([np.nan, 0, 0], eye, neck, up)
    det = Detection([Keypoint("left_eye", (0.0, 0.0, 2.0)), Keypoint("neck", (0.0, 0.15, 2.0))])
    with pytest.raises(GeometryError, match="missing right_eye"):
        head_from_detection(det, up)
    low = Detection(
        [
            Keypoint("left_eye", (0.03, 0.0, 2.0)),
            Keypoint("right_eye", (-0.03, 0.0, 2.0), 0.01),
            Keypoint("neck", (0.0, 0.15, 2.0)),
        ]
    )
    with pytest.raises(GeometryError, match="score"):
        head_from_detection(low, up)


def test_from_pixels_and_depth() -> None:
    cam = PinholeCamera(640, 480, 500.0, 500.0, 320.0, 240.0, (0.05, -0.02, 0.001, 0.0005, 0.0))
    T_map_head = _head_map(2.0, 0.2, 1.5, np.pi - 0.3)
    T_cam_head = g.invert_transform(T_MAP_CAM) @ T_map_head
    kp = head_keypoints(T_cam_head)
    depth = np.zeros((480, 640), dtype=np.float32)
    names = ["left_eye", "right_eye", "neck", "nose"]
    uv, z = cam.project(np.stack([kp[n] for n in names]))
    for (u, v), d in zip(uv, z, strict=True):
        ui, vi = round(u), round(v)
        depth[vi - 3 : vi + 4, ui - 3 : ui + 4] = d
    depth[round(uv[0, 1]), round(uv[0, 0])] = 0.0  # a hole: the median ignores it
    det = Detection(
        [Keypoint(n, (float(u), float(v), 0.0)) for n, (u, v) in zip(names, uv, strict=True)],
        space=KeypointSpace.PIXEL,
    )
    est = head_from_pixels(det, depth, cam, up_in_camera(T_MAP_CAM), window=1)
    got = T_MAP_CAM @ est.T_cam_head
    assert np.allclose(got[:3, 3], T_map_head[:3, 3], atol=0.01)
    assert abs(g.wrap_angle(g.yaw_of_transform(got) - (np.pi - 0.3))) < np.radians(3)
    with pytest.raises(GeometryError, match="no valid depth"):
        head_from_pixels(det, np.zeros_like(depth), cam, up_in_camera(T_MAP_CAM))
    assert np.isnan(depth_at(depth, [[-50.0, -50.0]])[0])


def test_projection_round_trip_with_distortion() -> None:
    cam = PinholeCamera(960, 540, 540.0, 540.0, 480.0, 270.0, (0.1, -0.05, 0.001, -0.001, 0.01))
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-1, 1, 200), rng.uniform(-0.5, 0.5, 200), rng.uniform(1, 4, 200)])
    uv, z = cam.project(pts)
    back = cam.deproject(uv, z)
    assert np.allclose(back, pts, atol=1e-6)
    import cv2

    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), cam.matrix, np.array(cam.distortion))
    assert np.allclose(ref.reshape(-1, 2), uv, atol=1e-6)
    behind, _ = cam.project([[0.0, 0.0, -1.0]])
    assert np.all(np.isnan(behind))
