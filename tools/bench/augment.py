"""Benchmark of shared perception (paper III-B; budgets in docs/benchmarks.md).

* ``augment_cloud_ms``: a 512 x 424 RGB-D cloud (Kinect v2) plus the six game
  holograms of 4,096 samples each, placed and appended (budget 5 ms);
* ``project_image_ms``: the same six holograms projected into a 960 x 540
  colour image with distortion, splatted with a z-buffer, depth-tested
  against a registered depth image (budget 5 ms).

Each against the naive way, in the same run: sample every mesh anew each
frame (trimesh's area-weighted sampler) and loop over the points in Python.
Median of repeated frames, in CPU time of this process (one thread: the
machine may be shared, and time spent descheduled is not the code's); one
JSON object per line.

Run: .venv/bin/python tools/bench/augment.py
"""

from __future__ import annotations

import json
import math
import os
import statistics
import time
from collections.abc import Callable

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from sarw_edge import geometry as g  # noqa: E402
from sarw_edge import perception as pc  # noqa: E402
from sarw_edge.data.models import load_game_models  # noqa: E402
from sarw_edge.holograms import GAME_MESHES, HologramModel  # noqa: E402
from sarw_edge.protocol.frames import HologramState  # noqa: E402

SAMPLES = 4096
CAM = g.PinholeCamera(960, 540, 540.0, 540.0, 479.5, 269.5, (0.05, -0.02, 0.001, 0.0005, 0.0))
T_BASE_CAM = g.camera_mount((0.1, 0.0, 0.45), pitch=math.radians(10.0))
T_MAP_BASE = g.matrix_from_yaw(0.2, (0.5, -0.3, 0.0))


def _scene() -> tuple[dict[str, HologramModel], list[HologramState], np.ndarray]:
    models = load_game_models()
    T_map_cam = T_MAP_BASE @ T_BASE_CAM
    states = []
    for i, (name, m) in enumerate(sorted(models.items())):
        # spread 1.2 .. 3.0 m ahead of the camera, across the view, on the floor or a table
        ahead = 1.2 + 0.35 * i
        side = (i - 2.5) * 0.35
        p_map = T_map_cam[:3, :3] @ np.array([side, 0.0, ahead]) + T_map_cam[:3, 3]  # optical: x right, z ahead
        p_map[2] = 0.0 if i % 2 else 0.75
        pose = g.pose_msg_from_matrix(g.matrix_from_pose(p_map, g.quat_from_yaw(0.3 * i)))
        states.append(HologramState(name, m.model_hash, pose))
    return {m.model_hash: m for m in models.values()}, states, g.invert_transform(T_map_cam)


def _median_ms(fn: Callable[[], object], reps: int, warm: int = 2) -> float:
    for _ in range(warm):
        fn()
    times = []
    for _ in range(reps):
        t0 = time.process_time()
        fn()
        times.append((time.process_time() - t0) * 1e3)
    return statistics.median(times)


# --------------------------------------------------------------------------- naive


def _naive_samples(
    states: list[HologramState], T_cam_map: np.ndarray
) -> list[tuple[list[list[float]], list[tuple[int, int, int]], int]]:
    """Sample every mesh anew (trimesh), transform point by point in Python."""
    out = []
    for label, s in enumerate(states, start=1):
        mesh = GAME_MESHES[s.hologram_id]()
        pts, faces = trimesh.sample.sample_surface(mesh, SAMPLES)
        fcol = np.asarray(mesh.visual.face_colors)[faces, :3]
        T = T_cam_map @ g.matrix_from_pose_msg(s.pose)
        cam_pts = []
        cols = []
        for p, c in zip(pts.tolist(), fcol.tolist(), strict=True):
            cam_pts.append(
                [
                    T[0, 0] * p[0] + T[0, 1] * p[1] + T[0, 2] * p[2] + T[0, 3],
                    T[1, 0] * p[0] + T[1, 1] * p[1] + T[1, 2] * p[2] + T[1, 3],
                    T[2, 0] * p[0] + T[2, 1] * p[1] + T[2, 2] * p[2] + T[2, 3],
                ]
            )
            cols.append((int(c[0]), int(c[1]), int(c[2])))
        out.append((cam_pts, cols, label))
    return out


def naive_cloud(points: np.ndarray, colors: np.ndarray, states: list[HologramState], T_cam_map: np.ndarray) -> object:
    parts = _naive_samples(states, T_cam_map)
    all_pts = [points] + [np.asarray(p, np.float32) for p, _, _ in parts]
    all_cols = [colors] + [np.asarray(c, np.uint8) for _, c, _ in parts]
    labels = [np.zeros(len(points), np.uint16)] + [np.full(len(p), lab, np.uint16) for p, _, lab in parts]
    return np.concatenate(all_pts), np.concatenate(all_cols), np.concatenate(labels)


def naive_image(image: np.ndarray, depth: np.ndarray, states: list[HologramState], T_cam_map: np.ndarray) -> object:
    out = image.copy()
    labels = np.zeros(depth.shape, np.uint16)
    zbuf = np.full(depth.shape, np.inf)
    k1, k2, p1, p2, k3 = CAM.distortion
    for pts, cols, label in _naive_samples(states, T_cam_map):
        for (x, y, z), c in zip(pts, cols, strict=True):
            if z <= 0.05:
                continue
            xn, yn = x / z, y / z
            r2 = xn * xn + yn * yn
            rad = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2**3
            xd = xn * rad + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn)
            yd = yn * rad + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn
            u = math.floor(CAM.fx * xd + CAM.cx + 0.5)
            v = math.floor(CAM.fy * yd + CAM.cy + 0.5)
            r = 1
            for dv in range(-r, r + 1):
                for du in range(-r, r + 1):
                    uu, vv = u + du, v + dv
                    if 0 <= uu < CAM.width and 0 <= vv < CAM.height:
                        real = depth[vv, uu]
                        if 0 < real < z - 0.03:
                            continue
                        if z < zbuf[vv, uu]:
                            zbuf[vv, uu] = z
                            out[vv, uu] = c
                            labels[vv, uu] = label
    return out, labels


# --------------------------------------------------------------------------- main


def main() -> None:
    models, states, T_cam_map = _scene()
    spec = pc.SampleSpec(count=SAMPLES)
    rng = np.random.default_rng(0)
    n = 512 * 424
    cloud = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-1.5, 1.5, n), rng.uniform(0.5, 4.5, n)]).astype(
        np.float32
    )
    colors = rng.integers(0, 255, (n, 3), dtype=np.uint8)

    def ours_cloud() -> object:
        placed, _ = pc.place_holograms(states, models, T_cam_map, spec)
        return pc.augment_cloud(cloud, colors, placed)

    aug = ours_cloud()
    assert isinstance(aug, pc.AugmentedCloud) and len(aug.points) == n + 6 * SAMPLES
    ours = _median_ms(ours_cloud, 60)
    base = _median_ms(lambda: naive_cloud(cloud, colors, states, T_cam_map), 3, warm=1)
    print(
        json.dumps(
            {
                "name": "augment_cloud_ms",
                "value": round(ours, 3),
                "unit": "ms",
                "baseline": round(base, 3),
                "ratio": round(base / ours, 1),
            }
        )
    )

    image = rng.integers(0, 255, (540, 960, 3), dtype=np.uint8)
    depth = np.full((540, 960), 2.4, np.float32)  # a wall 2.4 m away: the far holograms hide behind it
    depth[:, :200] = 0.0  # no depth there

    def ours_image() -> object:
        placed, _ = pc.place_holograms(states, models, T_cam_map, spec)
        return pc.project_holograms(placed, CAM, image, depth)

    img = ours_image()
    assert isinstance(img, pc.AugmentedImage) and img.drawn.sum() > 0
    ours = _median_ms(ours_image, 60)
    base = _median_ms(lambda: naive_image(image, depth, states, T_cam_map), 2, warm=0)
    print(
        json.dumps(
            {
                "name": "project_image_ms",
                "value": round(ours, 3),
                "unit": "ms",
                "baseline": round(base, 3),
                "ratio": round(base / ours, 1),
            }
        )
    )


if __name__ == "__main__":
    main()
