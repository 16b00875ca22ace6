"""The headset aligned from the real detector's keypoints of the photograph,
under the lockstep driver.

The simulated robot stands at its start in the compact room; its camera
draws the human as the shipped photograph at 640 x 480 and publishes no
keypoints of its own; the real ``human-detector`` (BlazePose) finds the
person in the colour images and the ``alignment`` node turns its pixel
keypoints, with the depth image, into head sightings. The human (its true
head, published as ``sim-human`` does) walks to and fro 1.7-3.3 m in front
of the robot, mostly facing it; the headset reports in its own world, at an
offset from ``map`` that no node is told."""

from __future__ import annotations

import math

import numpy as np

from sarw_edge import geometry as g
from sarw_edge.apps.study.layout import CAMERA_MOUNT
from sarw_edge.kinds import node_class
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol.frames import Alignment, Header, HeadPose
from sarw_edge.workspace.files import load_scenario

WS = "photo"
#: T_map_holo of the headset: [x, y, z, yaw_deg]
OFFSET = [0.8, -0.5, 0.05, 37.0]
EYE_HEIGHT = 1.6


def true_head(t: float, robot: tuple[float, float, float]) -> np.ndarray:
    """The walker's head at ``t``: ahead of the robot (x, y, yaw), to and fro and
    side to side, turned towards the robot give or take 20 degrees."""
    x, y, yaw = robot
    d = 2.5 + 0.8 * math.sin(0.4 * t)
    side = 0.6 * math.sin(0.25 * t)
    fwd, left = np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])
    p = np.array([x, y]) + d * fwd + side * left
    facing = math.atan2(y - p[1], x - p[0]) + math.radians(20.0) * math.sin(0.3 * t)
    return g.matrix_from_yaw(facing, (float(p[0]), float(p[1]), EYE_HEIGHT + 0.03 * math.sin(t)))


def test_the_alignment_from_the_detected_photograph_lands_on_the_truth() -> None:
    sc = load_scenario("compact-1h1r")
    r = sc.robots[0]
    robot = (r.start[0], r.start[1], math.radians(r.yaw_deg))
    ls = Lockstep(WS, seed=2, health=False)
    got: list[Alignment] = []
    try:
        ls.add(
            node_class("sim-robot"),
            "base-r1",
            {
                "robot_id": "r1",
                "scenario": "compact-1h1r",
                "camera_hz": 5.0,
                "camera_width": 640,
                "camera_height": 480,
                "camera_room_step": 4,
                "camera_cloud": False,
                "keypoints_hz": 0.0,
                "camera_mount": list(CAMERA_MOUNT),
            },
        )
        ls.add(
            node_class("sim-headset"), "headset-h1", {"human_id": "h1", "scenario": "compact-1h1r", "offset": OFFSET}
        )
        detector = ls.add(node_class("human-detector"), "detector-r1", {"robot_id": "r1"})
        ls.add(node_class("alignment"), "alignment", {"pixel_keypoints": True, "camera_mount": list(CAMERA_MOUNT)})
        probe = ls.network.endpoint(WS, "probe")
        probe.subscribe(f"sarw/{WS}/human/h1/alignment", lambda k, f: got.append(f))
        for i in range(int(25.0 * 30)):
            t = i / 30
            ls.run_until(t)
            pose = g.pose_msg_from_matrix(true_head(t, robot))
            probe.publish(f"sarw/{WS}/sim/human/h1/truth", HeadPose(Header(stamp=t, frame_id="map"), "h1", pose))
            ls.settle()
            probe.inbox.drain()
        people, frames = detector.counters.get("people", 0), detector.counters.get("frames", 0)
    finally:
        ls.close()
    assert people > 0.8 * frames > 80, f"the detector found the person in {people} of {frames} frames"
    assert got, "no alignment"
    truth = g.matrix_from_yaw(math.radians(OFFSET[3]), OFFSET[:3])
    d, ang = g.transform_error(g.matrix_from_pose_msg(got[-1].transform), truth)
    assert d < 0.05 and np.degrees(ang) < 2.0, (d, np.degrees(ang), got[-1].sightings)
