"""``alignment``: which head is whose, and where every headset's world lies in
``map`` (paper III-A; the core is :class:`~sarw_edge.geometry.aligner.Aligner`).

Inputs, for every human and every robot of the workspace:

* ``human.head`` (HeadPose, ``frame_id`` the headset's world
  ``holo/<human_id>``, the headset's clock): the headset's own odometry;
* ``robot.keypoints`` (BodyKeypoints in the robot's camera frame, the
  optical frame): anonymous detections, 3D keypoints (``space`` camera), or
  pixels with ``pixel_keypoints`` on (then ``robot.depth`` and
  ``robot.camera_info`` are taken too);
* ``robot.pose`` (RobotPose ``T_map_base_link``), buffered per robot; the
  camera mount ``T_base_cam`` comes from the params (``camera_mount``, with
  ``camera_mounts`` per robot id), as in the robot's device file.

Outputs:

* ``human.head_map`` (HeadPose in ``map``, the robots' clock) for every
  headset pose of an aligned human: ``T_map_holo @ T_holo_head``; when no
  robot sees the human, the last alignment and the headset's odometry carry
  on, with a confidence that decays (``confidence_tau_s``);
* ``human.alignment`` (Alignment: ``T_map_holo``, confidence, time offset,
  sightings) at ``alignment_hz`` for every aligned human.

Keypoints that make no head (missing, coincident eyes, ...) are counted
(``rejected``) by cause and dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ConfigError, GeometryError, TransformError
from sarw_edge.geometry import TransformBuffer, matrix_from_pose_msg, pose_msg_from_matrix, yaw_of_transform
from sarw_edge.geometry.aligner import Aligner, AlignerParams, HeadSighting
from sarw_edge.geometry.camera import PinholeCamera, camera_mount
from sarw_edge.geometry.head import (
    HeadEstimate,
    HeadLimits,
    depth_image_m,
    head_from_detection,
    head_from_pixels,
    up_in_camera,
)
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    Alignment,
    BodyKeypoints,
    CameraInfo,
    Detection,
    HeadPose,
    Image,
    KeypointSpace,
    RobotPose,
)


@dataclass(frozen=True)
class AlignmentParams:
    #: ``[x, y, z, roll, pitch, yaw]`` of every robot's camera body on its base
    camera_mount: list[float] = field(default_factory=lambda: [0.10, 0.0, 0.45, 0.0, 0.0, 0.0])
    #: per robot id, overriding ``camera_mount``
    camera_mounts: dict[str, list[float]] = field(default_factory=dict)
    aligner: AlignerParams = field(default_factory=AlignerParams)
    keypoint_sigma_m: float = 0.02
    pose_tolerance_s: float = 0.2
    alignment_hz: float = 5.0
    pixel_keypoints: bool = False
    depth_window_px: int = 2


def _mount(values: list[float], where: str) -> NDArray[np.float64]:
    if len(values) != 6:
        raise ConfigError(f"{where}: expected 6 numbers [x, y, z, roll, pitch, yaw], got {values}", field=where)
    return camera_mount(values[:3], values[3], values[4], values[5])


class AlignmentNode(Node[AlignmentParams]):
    KIND = "alignment"
    Params = AlignmentParams
    USES = Uses(
        publishes=("human.head_map", "human.alignment"),
        subscribes=("human.head", "robot.pose", "robot.keypoints", "robot.camera_info", "robot.depth"),
    )

    def start(self) -> None:
        p = self.params
        self.default_mount = _mount(p.camera_mount, "camera_mount")
        self.mounts = {rid: _mount(v, f"camera_mounts.{rid}") for rid, v in p.camera_mounts.items()}
        self.aligner = Aligner(p.aligner)
        self.limits = HeadLimits(keypoint_sigma=p.keypoint_sigma_m)
        self.poses: dict[str, TransformBuffer] = {}
        self.cameras: dict[str, PinholeCamera] = {}
        self.depths: dict[str, tuple[float, NDArray[np.float32]]] = {}
        self.tick_hz = p.alignment_hz
        self.subscribe(self.pattern("human.head"), HeadPose, self._on_head)
        self.subscribe(self.pattern("robot.pose"), RobotPose, self._on_pose)
        self.subscribe(self.pattern("robot.keypoints"), BodyKeypoints, self._on_keypoints)
        if p.pixel_keypoints:
            self.subscribe(self.pattern("robot.camera_info"), CameraInfo, self._on_info)
            self.subscribe(self.pattern("robot.depth"), Image, self._on_depth)

    # ------------------------------------------------------------------ robots

    def _buffer(self, robot_id: str) -> TransformBuffer:
        b = self.poses.get(robot_id)
        if b is None:
            b = TransformBuffer(tolerance=self.params.pose_tolerance_s, cache_time=10.0)
            b.set_static("base_link", "camera", self.mounts.get(robot_id, self.default_mount))
            self.poses[robot_id] = b
        return b

    def _on_pose(self, key: str, frame: RobotPose) -> None:
        self._buffer(frame.robot_id).add("map", "base_link", frame.header.stamp, matrix_from_pose_msg(frame.pose))

    def _on_info(self, key: str, frame: CameraInfo) -> None:
        self.cameras[frame.robot_id] = PinholeCamera.from_info(frame)

    def _on_depth(self, key: str, frame: Image) -> None:
        self.depths[frame.robot_id] = (frame.header.stamp, depth_image_m(frame.pixels, frame.encoding))

    def _on_keypoints(self, key: str, frame: BodyKeypoints) -> None:
        stamp = frame.header.stamp
        try:
            T_map_cam = self._buffer(frame.robot_id).lookup("map", "camera", stamp)
        except TransformError:
            self.count("keypoints_no_pose")
            return
        up = up_in_camera(T_map_cam)
        sightings: list[HeadSighting] = []
        for det in frame.detections:
            try:
                est = self._head(frame.robot_id, det, up, stamp)
            except GeometryError as err:
                self.rejections.record(key, err, self.clock.now())
                continue
            T = T_map_cam @ est.T_cam_head
            sightings.append(HeadSighting(stamp, frame.robot_id, T[:3, 3].copy(), yaw_of_transform(T), est.yaw_sigma))
        got = self.aligner.observe(sightings)
        self.count("sightings", len(sightings))
        self.count("matched", sum(1 for g in got if g is not None))

    def _head(self, robot_id: str, det: Detection, up: NDArray[np.float64], stamp: float) -> HeadEstimate:
        if det.space == KeypointSpace.CAMERA:
            return head_from_detection(det, up, self.limits)
        cam = self.cameras.get(robot_id)
        depth = self.depths.get(robot_id)
        if not self.params.pixel_keypoints or cam is None or depth is None:
            raise GeometryError(
                "pixel keypoints: need pixel_keypoints on and the robot's camera_info and depth",
                field="space",
                cause="head:no_depth",
            )
        if abs(depth[0] - stamp) > 0.1:
            raise GeometryError("pixel keypoints: no depth image near the stamp", field="stamp", cause="head:no_depth")
        return head_from_pixels(det, depth[1], cam, up, self.params.depth_window_px, self.limits)

    # ------------------------------------------------------------------ humans

    def _on_head(self, key: str, frame: HeadPose) -> None:
        hid = frame.human_id or keys.parse(key).ids.get("human_id", "")
        T_holo_head = matrix_from_pose_msg(frame.pose)
        self.aligner.add_headset(hid, frame.header.stamp, T_holo_head)
        est = self.aligner.alignment(hid)
        if est is None:
            return
        T_map_head = est.T_map_holo @ T_holo_head
        conf = est.confidence(self.clock.now(), self.params.aligner.confidence_tau_s)
        self.publish(
            self.key("human.head_map", human_id=hid),
            HeadPose(
                self.header("map", stamp=frame.header.stamp - est.time_offset, stream=f"head_map/{hid}"),
                human_id=hid,
                pose=pose_msg_from_matrix(T_map_head),
                confidence=conf * frame.confidence,
            ),
        )

    def tick(self, now: float) -> None:
        tau = self.params.aligner.confidence_tau_s
        for hid in self.aligner.humans:
            est = self.aligner.alignment(hid)
            if est is None:
                continue
            self.publish(
                self.key("human.alignment", human_id=hid),
                Alignment(
                    self.header("map", stream=f"alignment/{hid}"),
                    human_id=hid,
                    transform=pose_msg_from_matrix(est.T_map_holo),
                    confidence=est.confidence(now, tau),
                    time_offset=est.time_offset,
                    sightings=est.sightings,
                ),
            )

    def health_counters(self) -> dict[str, float]:
        return {"aligned": float(sum(1 for h in self.aligner.humans if self.aligner.alignment(h) is not None))}


NODE = AlignmentNode
