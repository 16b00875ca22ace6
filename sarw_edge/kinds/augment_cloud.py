"""``augment-cloud``: a robot's point clouds with the holograms in them (paper III-B, 3D).

Inputs (for the robot ``robot_id``):

* ``robot.cloud`` (PointCloud in the robot's camera frame, the optical frame);
* where the camera was, by ``transforms``:

  - ``pose`` (default): ``robot.pose`` (RobotPose, ``T_map_base_link``),
    buffered and interpolated at each cloud's stamp, with the camera's mount
    ``T_base_cam`` from the params (``camera_mount: [x, y, z, roll, pitch,
    yaw]``, as ``sim-robot``);
  - ``tf``: the transforms stream (``tf/*``: Transforms, static and dynamic,
    as a localiser and the robot's description publish them) in a
    :class:`~sarw_edge.geometry.TransformBuffer`, looked up from ``map`` to the
    frame's own ``header.frame_id`` at its stamp;
* hologram states (``holograms.state``, ``hologram.<id>.state`` and the
  ``coord.snapshot`` query at start), poses in ``map``;
* models by hash: a request on ``model/<hash>`` (the coordinator's
  queryable, answered with a ModelBlob), loaded once into a
  :class:`~sarw_edge.holograms.cache.ModelCache`; the samples are cached on
  each model.

Output: ``robot.cloud_aug`` (PointCloud, same header frame and stamp): the real
points, then every hologram's samples in the camera frame, with colours and
labels (0 real, ``i`` for ``label_ids[i - 1]``). A cloud with no robot pose
near its stamp is dropped and counted (``dropped_no_pose``); holograms whose
model has not arrived yet are left out until it has.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ConfigError, ModelError, TransformError
from sarw_edge.geometry import TransformBuffer, invert_transform, matrix_from_pose_msg
from sarw_edge.geometry.camera import camera_mount
from sarw_edge.holograms.cache import ModelCache
from sarw_edge.node.base import Node
from sarw_edge.node.hologram_table import HologramTable
from sarw_edge.node.uses import TABLE, Uses
from sarw_edge.perception import PlacedHologram, SampleSpec, augment_cloud, place_holograms
from sarw_edge.protocol.frames import Frame, HologramState, ModelBlob, PointCloud, RobotPose, Transforms

P = TypeVar("P", bound="AugmentParams")

BASE = "base_link"
CAMERA = "camera"


@dataclass(frozen=True)
class AugmentParams:
    """Shared by ``augment-cloud`` and ``augment-image``."""

    robot_id: str
    #: ``[x, y, z, roll, pitch, yaw]`` of the camera body on the base (m, rad)
    camera_mount: list[float] = field(default_factory=lambda: [0.10, 0.0, 0.45, 0.0, 0.0, 0.0])
    #: samples per m^2 of model surface; ``sample_count`` > 0 fixes the count instead
    density: float = 100_000.0
    sample_count: int = 0
    #: how far past the robot poses (s) a frame may be placed
    pose_tolerance_s: float = 0.2
    model_timeout_s: float = 2.0
    #: a model that did not come is asked for again after this (s)
    model_retry_s: float = 5.0
    #: where the camera is: "pose" (robot.pose + camera_mount) or "tf" (the transforms stream)
    transforms: str = "pose"


#: what both augment kinds do: the robot's pose (or tf), the table, models
AUGMENT = TABLE + Uses(subscribes=("tf", "robot.pose(robot_id)"), queries=("model",))


class AugmentNode(Node[P]):
    """What both augment nodes share: robot poses, hologram states, models."""

    def start(self) -> None:
        p = self.params
        if len(p.camera_mount) != 6:
            raise ConfigError(
                f"camera_mount: expected 6 numbers [x, y, z, roll, pitch, yaw], got {p.camera_mount}",
                field="camera_mount",
            )
        if p.transforms not in ("pose", "tf"):
            raise ConfigError(f"transforms: expected 'pose' or 'tf', got {p.transforms!r}", field="transforms")
        if p.sample_count < 0 or p.density <= 0:
            raise ConfigError("density: expected > 0 (and sample_count >= 0)", field="density")
        m = p.camera_mount
        self.T_base_cam = camera_mount(m[:3], m[3], m[4], m[5])
        self.poses = TransformBuffer(tolerance=p.pose_tolerance_s, cache_time=10.0)
        self.poses.set_static(BASE, CAMERA, self.T_base_cam)
        self.models = ModelCache()
        self.spec = SampleSpec(density=p.density, count=p.sample_count)
        self._asked: dict[str, float] = {}
        self.table = HologramTable(on_change=self._on_states)
        if p.transforms == "tf":
            self.subscribe(self.pattern("tf"), Transforms, self._on_tf)
        else:
            self.subscribe(self.key("robot.pose", robot_id=p.robot_id), RobotPose, self._on_pose)
        self.table.attach(self)

    # ------------------------------------------------------------------ inputs

    def _on_tf(self, key: str, frame: Transforms) -> None:
        self.poses.add_frame(frame)

    def _on_pose(self, key: str, frame: RobotPose) -> None:
        self.poses.add("map", BASE, frame.header.stamp, matrix_from_pose_msg(frame.pose))

    def _on_states(self, changed: list[HologramState]) -> None:
        for s in changed:
            if not s.removed:
                self._want(s.model_hash)

    def _want(self, model_hash: str) -> None:
        if model_hash in self.models or model_hash in self.models.failed:
            return
        now = self.clock.now()
        asked = self._asked.get(model_hash)
        if asked is not None and now - asked < self.params.model_retry_s:
            return
        self._asked[model_hash] = now
        self.count("model_requests")
        self.request(
            self.key("model", model_hash=model_hash),
            None,
            partial(self._on_model, model_hash),
            timeout=self.params.model_timeout_s,
        )

    def _on_model(self, model_hash: str, replies: list[tuple[str, Frame]]) -> None:
        for _key, frame in replies:
            if isinstance(frame, ModelBlob) and frame.model_hash == model_hash:
                try:
                    self.models.load_blob(frame)
                except ModelError:
                    self.count("models_refused")
                    raise
                self._asked.pop(model_hash, None)
                self.count("models_loaded")
                return
        self.count("models_missing")

    # ------------------------------------------------------------------ placing

    def placed_at(self, stamp: float, frame_id: str) -> list[PlacedHologram] | None:
        """Holograms in the camera frame at ``stamp`` (``frame_id``, the sensor
        frame's own, names the camera with ``transforms: tf``); ``None`` without
        a robot pose."""
        camera = frame_id if self.params.transforms == "tf" else CAMERA
        try:
            T_map_cam = self.poses.lookup("map", camera, stamp)
        except TransformError:
            self.count("dropped_no_pose")
            return None
        placed, missing = place_holograms(
            self.table.states.values(), self.models, invert_transform(T_map_cam), self.spec
        )
        for h in missing:
            self._want(h)
        return placed

    def health_counters(self) -> dict[str, float]:
        return {"models": float(len(self.models)), "holograms": float(len(self.table.states))}


@dataclass(frozen=True)
class AugmentCloudParams(AugmentParams):
    pass


class AugmentCloud(AugmentNode[AugmentCloudParams]):
    KIND = "augment-cloud"
    Params = AugmentCloudParams
    USES = AUGMENT + Uses(subscribes=("robot.cloud(robot_id)",), publishes=("robot.cloud_aug(robot_id)",))

    def start(self) -> None:
        super().start()
        self.subscribe(self.key("robot.cloud", robot_id=self.params.robot_id), PointCloud, self._on_cloud)

    def _on_cloud(self, key: str, frame: PointCloud) -> None:
        placed = self.placed_at(frame.header.stamp, frame.header.frame_id)
        if placed is None:
            return
        colors: NDArray[np.uint8] | None = frame.colors if len(frame.colors) else None
        aug = augment_cloud(frame.points, colors, placed)
        out = PointCloud(
            self.header(frame.header.frame_id, stamp=frame.header.stamp, stream="cloud_aug"),
            robot_id=self.params.robot_id,
            points=aug.points,
            colors=aug.colors,
            labels=aug.labels,
            label_ids=aug.label_ids,
        )
        self.publish(self.key("robot.cloud_aug", robot_id=self.params.robot_id), out)
        self.count("clouds")
        self.count("hologram_points", float(len(aug.points) - frame.points.shape[0]))


NODE = AugmentCloud
