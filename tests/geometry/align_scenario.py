"""A synthetic room for alignment tests: humans walking, headsets with their own
worlds and clocks, robots whose cameras see anonymous noisy keypoints.

Noise: keypoints with 2 cm (std, each axis), headset
stamps 10 ms ahead of the robots' clock (plus 1 ms jitter).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sarw_edge import geometry as g
from sarw_edge.geometry.head import head_keypoints
from sarw_edge.protocol.frames import Detection, Keypoint

KEYPOINT_SIGMA = 0.02
CLOCK_SKEW = 0.010


@dataclass
class Human:
    human_id: str
    T_map_holo: np.ndarray
    path: str  # "eight" | "line" | "still"
    center: tuple[float, float]
    phase: float = 0.0

    def T_map_head(self, t: float) -> np.ndarray:
        cx, cy = self.center
        if self.path == "eight":  # a figure eight, 2.4 m x 1.2 m, about 0.6 m/s
            a = 0.35 * t + self.phase
            x, y = cx + 1.2 * np.sin(a), cy + 0.6 * np.sin(2 * a)
            yaw = np.arctan2(1.2 * np.cos(2 * a), 1.2 * np.cos(a))
        elif self.path == "line":
            s = np.sin(0.6 * t + self.phase)  # back and forth over 2.4 m
            x, y = cx + 1.2 * s, cy + 0.4 * s
            yaw = np.arctan2(0.4, 1.2) + (0.0 if np.cos(0.6 * t + self.phase) >= 0 else np.pi)
        else:
            x, y, yaw = cx, cy, self.phase
        pitch = 0.15 * np.sin(1.3 * t)  # looking about: pitch from the headset only
        return g.matrix_from_pose((x, y, 1.6 + 0.02 * np.sin(2 * t)), g.quat_from_rpy(0.0, pitch, yaw))

    def T_holo_head(self, t: float) -> np.ndarray:
        return g.invert_transform(self.T_map_holo) @ self.T_map_head(t)


@dataclass
class Robot:
    robot_id: str
    T_map_base: np.ndarray
    T_base_cam: np.ndarray = field(default_factory=lambda: g.camera_mount((0.1, 0.0, 1.1), pitch=np.radians(8.0)))

    @property
    def T_map_cam(self) -> np.ndarray:
        out: np.ndarray = self.T_map_base @ self.T_base_cam
        return out


def default_humans() -> list[Human]:
    return [
        Human("alice", g.matrix_from_yaw(0.7, (1.0, -2.0, -1.4)), "eight", (3.0, 0.5)),
        Human("bob", g.matrix_from_yaw(-2.0, (-3.0, 4.0, -1.5)), "line", (3.5, -1.5), phase=1.0),
    ]


def default_robots() -> list[Robot]:
    return [
        Robot("r1", g.matrix_from_yaw(0.0, (0.0, 0.0, 0.0))),
        Robot("r2", g.matrix_from_yaw(np.pi / 2, (3.0, -4.5, 0.0))),
    ]


def detections(
    humans: list[Human], robot: Robot, t: float, rng: np.random.Generator
) -> tuple[list[Detection], list[str]]:
    """Anonymous detections (shuffled) of every human by ``robot`` at ``t``, and the truth."""
    T_cam_map = g.invert_transform(robot.T_map_cam)
    order = rng.permutation(len(humans))
    out: list[Detection] = []
    truth: list[str] = []
    for i in order:
        h = humans[int(i)]
        kp = head_keypoints(T_cam_map @ h.T_map_head(t))
        noisy = [
            Keypoint(name, tuple(float(v) for v in p + rng.normal(scale=KEYPOINT_SIGMA, size=3)), 0.9)  # type: ignore[arg-type]
            for name, p in kp.items()
        ]
        out.append(Detection(noisy))
        truth.append(h.human_id)
    return out, truth


def headset_stamp(t: float, rng: np.random.Generator) -> float:
    """The headset's clock at robot time ``t``."""
    return t + CLOCK_SKEW + float(rng.normal(scale=0.001))
