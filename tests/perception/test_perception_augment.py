"""Analytic cases of augmented clouds and images."""

from __future__ import annotations

import cv2
import numpy as np
import trimesh

from sarw_edge import geometry as g
from sarw_edge import holograms as h
from sarw_edge import perception as pc
from sarw_edge.protocol.frames import HologramState, Pose

CAM = g.PinholeCamera(960, 540, 540.0, 540.0, 479.5, 269.5)
T_BASE_CAM = g.camera_mount((0.2, 0.0, 1.0))  # level, looking along the robot's x


def _ball(radius: float = 0.05, color: tuple[int, int, int] = (250, 20, 10)) -> h.HologramModel:
    m = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    m.visual.face_colors = [*color, 255]
    return h.model_from_trimesh(m)


def _state(hid: str, model: h.HologramModel, T_map_model: np.ndarray) -> HologramState:
    return HologramState(hid, model.model_hash, g.pose_msg_from_matrix(T_map_model))


def _place(
    states: list[HologramState],
    models: list[h.HologramModel],
    T_map_base: np.ndarray,
    spec: pc.SampleSpec = pc.SampleSpec(count=4096),
) -> list[pc.PlacedHologram]:
    T_cam_map = g.invert_transform(T_map_base @ T_BASE_CAM)
    placed, missing = pc.place_holograms(states, {m.model_hash: m for m in models}, T_cam_map, spec)
    assert missing == []
    return placed


def _centroid(labels: np.ndarray, label: int) -> np.ndarray:
    v, u = np.nonzero(labels == label)
    return np.array([u.mean(), v.mean()])


def test_straight_ahead_at_2m_lands_on_the_principal_point() -> None:
    ball = _ball()
    # the camera is at (0.2, 0, 1.0) in map: 2 m ahead of it
    placed = _place([_state("b", ball, g.matrix_from_pose((2.2, 0.0, 1.0), (0, 0, 0, 1)))], [ball], np.eye(4))
    assert np.allclose(placed[0].T_cam_model[:3, 3], [0.0, 0.0, 2.0], atol=1e-9)
    img = pc.project_holograms(placed, CAM)
    assert np.allclose(_centroid(img.labels, 1), [CAM.cx, CAM.cy], atol=0.5)
    # the disc is the sphere's silhouette, radius fx * r / z = 13.5 px, grown by
    # at most the splats' reach (1 px here, square splats: up to 2)
    radius = np.sqrt(float(img.drawn[0]) / np.pi)
    assert 13.5 <= radius <= 15.5
    cloud = pc.augment_cloud(np.zeros((10, 3), np.float32), None, placed)
    holo = cloud.points[cloud.labels == 1]
    assert np.allclose(holo.mean(axis=0), [0, 0, 2.0], atol=0.005)


def test_behind_the_camera_is_dropped_in_the_image_kept_in_the_cloud() -> None:
    ball = _ball()
    placed = _place([_state("b", ball, g.matrix_from_pose((-2.0, 0.0, 1.0), (0, 0, 0, 1)))], [ball], np.eye(4))
    img = pc.project_holograms(placed, CAM)
    assert img.drawn[0] == 0 and not img.labels.any()
    cloud = pc.augment_cloud(np.zeros((0, 3), np.float32), None, placed)
    assert np.count_nonzero(cloud.labels == 1) == 4096


def test_behind_a_real_wall_hidden_in_the_image_present_in_the_cloud() -> None:
    ball, near = _ball(), _ball(color=(10, 200, 10))
    states = [
        _state("far", ball, g.matrix_from_pose((2.2, 0.0, 1.0), (0, 0, 0, 1))),  # 2 m: behind the wall
        _state("near", near, g.matrix_from_pose((1.2, 0.3, 1.0), (0, 0, 0, 1))),  # 1 m: in front
    ]
    placed = _place(states, [ball, near], np.eye(4))
    wall = np.full((540, 960), 1.5, np.float32)
    rgb = np.full((540, 960, 3), 90, np.uint8)
    img = pc.project_holograms(placed, CAM, rgb, wall)
    assert img.label_ids == ["far", "near"]
    assert img.drawn[0] == 0  # far: hidden
    assert img.drawn[1] > 500  # near: drawn, green
    assert np.all(img.image[img.labels == 2] == (10, 200, 10))
    assert np.all(img.image[img.labels == 0] == 90)
    assert np.all(rgb == 90)  # the input is not drawn on
    # unknown depth (0) does not hide
    img2 = pc.project_holograms(placed, CAM, rgb, np.zeros_like(wall))
    assert img2.drawn[0] > 100
    cloud = pc.augment_cloud(np.zeros((5, 3), np.float32), None, placed)
    assert np.count_nonzero(cloud.labels == 1) == 4096 and cloud.label_ids == ["far", "near"]


def test_a_known_pose_lands_right_after_robot_camera_and_alignment() -> None:
    # a hologram the headset shows at T_holo_i; the headset world is aligned by T_map_holo
    T_map_holo = g.matrix_from_yaw(0.8, (1.0, -2.0, -1.4))
    T_holo_i = g.matrix_from_pose((2.0, 3.0, 2.3), g.quat_from_yaw(0.3))
    T_map_i = T_map_holo @ T_holo_i
    # the robot stands somewhere facing roughly the hologram
    p_i = T_map_i[:3, 3]
    T_map_base = g.matrix_from_yaw(0.0, (0.0, 0.0, 0.0))
    yaw = float(np.arctan2(p_i[1], p_i[0])) + 0.1
    T_map_base = g.matrix_from_yaw(yaw, (0.3, -0.2, 0.0))
    cam = g.PinholeCamera(960, 540, 540.0, 545.0, 470.0, 275.0, (0.08, -0.03, 0.001, -0.0005, 0.0))
    ball = _ball(0.04)
    placed = _place([_state("x", ball, T_map_i)], [ball], T_map_base)
    expect_cam = g.transform_points(g.invert_transform(T_map_base @ T_BASE_CAM), p_i[None])[0]
    assert np.allclose(placed[0].T_cam_model[:3, 3], expect_cam, atol=1e-9)
    # OpenCV, independently
    ref, _ = cv2.projectPoints(expect_cam[None], np.zeros(3), np.zeros(3), cam.matrix, np.array(cam.distortion))
    img = pc.project_holograms(placed, cam)
    assert img.drawn[0] > 20
    assert np.allclose(_centroid(img.labels, 1), ref.reshape(2), atol=1.0)


def test_splats_look_solid_and_the_nearer_hologram_wins() -> None:
    ball, other = _ball(0.1), _ball(0.1, (0, 0, 250))
    states = [
        _state("a", ball, g.matrix_from_pose((0.8, 0.0, 1.0), (0, 0, 0, 1))),  # 0.6 m
        _state("b", other, g.matrix_from_pose((1.4, 0.2, 1.0), (0, 0, 0, 1))),  # 1.2 m, partly behind a
    ]
    placed = _place(states, [ball, other], np.eye(4), pc.SampleSpec(density=100_000.0))
    img = pc.project_holograms(placed, CAM, bgr=True)
    # inside 80% of a's silhouette radius the pixels are a's (random samples
    # leave about 1% holes through which b may show)
    r_px = 540.0 * 0.1 / np.sqrt(0.6**2 - 0.1**2)
    vv, uu = np.mgrid[0:540, 0:960]
    inner = (uu - CAM.cx) ** 2 + (vv - CAM.cy) ** 2 < (0.8 * r_px) ** 2
    assert float(np.mean(img.labels[inner] == 1)) > 0.99
    mine = inner & (img.labels == 1)
    assert np.all(img.image[mine] == (10, 20, 250))  # BGR
    assert img.drawn[1] > 0  # b shows beside a
    # where both silhouettes overlap, the nearer a wins
    rb = 540.0 * 0.1 / np.sqrt(1.2**2 - 0.1**2)
    ub = CAM.cx - 540.0 * 0.2 / 1.2
    both = inner & ((uu - ub) ** 2 + (vv - CAM.cy) ** 2 < (0.8 * rb) ** 2)
    assert both.sum() > 500
    assert float(np.mean(img.labels[both] == 1)) > 0.99


def test_cloud_keeps_real_points_and_colours() -> None:
    ball = _ball()
    placed = _place([_state("b", ball, np.eye(4))], [ball], np.eye(4))
    pts = np.random.default_rng(0).normal(size=(100, 3)).astype(np.float32)
    cols = np.full((100, 3), 7, np.uint8)
    aug = pc.augment_cloud(pts, cols, placed)
    assert aug.points.shape == (4196, 3) and aug.points.dtype == np.float32
    assert np.array_equal(aug.points[:100], pts) and np.all(aug.colors[:100] == 7)
    assert aug.real_count == 100 and np.all(aug.labels[100:] == 1)
    bare = pc.augment_cloud(pts, None, [])
    assert np.all(bare.colors == pc.REAL_COLOR) and bare.label_ids == []


def test_states_without_models_or_removed_are_skipped() -> None:
    ball = _ball()
    states = [
        HologramState("gone", ball.model_hash, Pose(), removed=True),
        HologramState("unknown", "f" * 64, Pose()),
        HologramState("ok", ball.model_hash, Pose()),
    ]
    placed, missing = pc.place_holograms(states, {ball.model_hash: ball}, np.eye(4))
    assert [p.hologram_id for p in placed] == ["ok"] and missing == ["f" * 64]


def test_depth_order_is_kept_to_the_millimetre() -> None:
    # two flat squares facing the camera 2 mm apart, and a far hologram widening the depth range
    def square(color: tuple[int, int, int]) -> h.HologramModel:
        m = trimesh.Trimesh([[0, -0.1, -0.1], [0, 0.1, -0.1], [0, 0.1, 0.1], [0, -0.1, 0.1]], [[0, 2, 1], [0, 3, 2]])
        m.visual.face_colors = [*color, 255]
        return h.model_from_trimesh(m, "ply")

    back, front, far = square((200, 0, 0)), square((0, 200, 0)), _ball(0.3)
    states = [
        _state("back", back, g.matrix_from_pose((2.202, 0.0, 1.0), (0, 0, 0, 1))),
        _state("front", front, g.matrix_from_pose((2.2, 0.0, 1.0), (0, 0, 0, 1))),
        _state("far", far, g.matrix_from_pose((30.0, 3.0, 1.0), (0, 0, 0, 1))),
    ]
    placed = _place(states, [back, front, far], np.eye(4))
    img = pc.project_holograms(placed, CAM, params=pc.SplatParams(cull_back_faces=False))
    centre = img.labels[260:280, 470:490]
    assert float(np.mean(centre == img.label_ids.index("front") + 1)) > 0.99


def test_back_faces_are_culled_as_the_headset_renders_them() -> None:
    m = trimesh.Trimesh([[0, -0.1, -0.1], [0, 0.1, -0.1], [0, 0.1, 0.1], [0, -0.1, 0.1]], [[0, 2, 1], [0, 3, 2]])
    sheet = h.model_from_trimesh(m, "ply")  # one-sided, its face towards -x
    toward = _place([_state("s", sheet, g.matrix_from_pose((2.2, 0, 1.0), (0, 0, 0, 1)))], [sheet], np.eye(4))
    away = _place([_state("s", sheet, g.matrix_from_pose((2.2, 0, 1.0), g.quat_from_yaw(np.pi)))], [sheet], np.eye(4))
    assert pc.project_holograms(toward, CAM).drawn[0] > 500
    assert pc.project_holograms(away, CAM).drawn[0] == 0
    two_sided = pc.SplatParams(cull_back_faces=False)
    assert pc.project_holograms(away, CAM, params=two_sided).drawn[0] > 500
