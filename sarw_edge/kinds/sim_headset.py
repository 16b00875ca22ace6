"""``sim-headset``: a simulated AR headset (HoloLens 1 by default) on a
simulated human, publishing what the gateway publishes for a real one.

* ``human/<id>/head``: the head pose in the headset's own world frame
  ``holo/<id>`` (``T_holo_head = inv(T_map_holo) @ T_map_head``) at
  ``rate_hz``, from the human's true head (``sim/human/<id>/truth``), with
  optional position noise (the headset's own tracking);
* ``human/<id>/mesh``: the spatial-mapping mesh, the room's real surfaces
  subdivided to ``mesh_edge_m`` triangles, in the headset's world, once at
  start and every ``mesh_period_s``.

``T_map_holo`` (``offset``) is where the headset's world sits in ``map``; it
is unknown to the rest of the workspace, which estimates it (the alignment
node). ``publish_map: true`` also publishes the head on ``head_map`` and the
mesh in ``map``: for a deployment without the alignment node (the lockstep
study), as if the headset were perfectly aligned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import trimesh

from sarw_edge.errors import ConfigError
from sarw_edge.geometry import invert_transform, matrix_from_pose_msg, matrix_from_yaw, pose_msg_from_matrix
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.params import file_param
from sarw_edge.protocol.frames import HeadPose, SpatialMesh
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.world import World


@dataclass(frozen=True)
class SimHeadsetParams:
    """``offset``: ``T_map_holo`` as [x, y, z, yaw_deg]; empty: the scenario's."""

    human_id: str = "h1"
    #: a built-in scenario by name, or a scenario file
    scenario: str = file_param("paper-1h1r", lambda v, p: load_scenario(v), names=True)
    rate_hz: float = 30.0
    offset: list[float] = field(default_factory=list)
    noise_m: float = 0.0
    mesh_edge_m: float = 0.5
    mesh_period_s: float = 10.0
    publish_map: bool = False


class SimHeadset(Node[SimHeadsetParams]):
    KIND = "sim-headset"
    Params = SimHeadsetParams
    USES = Uses(
        publishes=("human.head(human_id)", "human.head_map(human_id)", "human.mesh(human_id)"),
        subscribes=("sim.human(human_id)",),
    )

    def start(self) -> None:
        p = self.params
        if p.rate_hz <= 0:
            raise ConfigError(f"rate_hz: expected > 0, got {p.rate_hz}", field="rate_hz")
        world = World.build(load_scenario(p.scenario))
        spec = next((h for h in world.scenario.humans if h.id == p.human_id), None)
        if spec is None:
            raise ConfigError(f"human_id: {p.human_id!r} is not a human of scenario {p.scenario!r}", field="human_id")
        if p.offset:
            if len(p.offset) != 4:
                raise ConfigError(f"offset: expected [x, y, z, yaw_deg], got {p.offset}", field="offset")
            x, y, z, yaw = p.offset
        else:
            o = spec.headset
            x, y, z, yaw = o.x, o.y, o.z, o.yaw_deg
        self.T_map_holo = matrix_from_yaw(math.radians(yaw), (x, y, z))
        self.T_holo_map = invert_transform(self.T_map_holo)
        self.frame = f"holo/{p.human_id}"
        mesh = world.room_mesh
        v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, p.mesh_edge_m)  # type: ignore[no-untyped-call]
        self.mesh_map = (np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64))
        self.truth: np.ndarray | None = None
        self.next_mesh = self.clock.now()
        self.subscribe(self.pattern("sim.human", human_id=p.human_id), HeadPose, self.on_truth)
        self.tick_hz = p.rate_hz

    def on_truth(self, key: str, frame: HeadPose) -> None:
        self.truth = matrix_from_pose_msg(frame.pose)

    def _publish_mesh(self, now: float) -> None:
        v, f = self.mesh_map
        hid = self.params.human_id
        if self.params.publish_map:
            frame_id, verts = "map", v
        else:
            frame_id, verts = self.frame, v @ self.T_holo_map[:3, :3].T + self.T_holo_map[:3, 3]
        self.publish(
            self.key("human.mesh", human_id=hid),
            SpatialMesh(
                self.header(frame_id, stamp=now, stream="mesh"),
                hid,
                verts.astype("<f4"),
                f.astype("<u4"),
                "spatial",
            ),
        )
        self.count("meshes")

    def tick(self, now: float) -> None:
        if now >= self.next_mesh:
            self._publish_mesh(now)
            self.next_mesh = now + self.params.mesh_period_s
        if self.truth is None:
            return
        hid = self.params.human_id
        T = self.truth.copy()
        if self.params.noise_m > 0:
            T[:3, 3] += self.rng.normal(0.0, self.params.noise_m, 3)
        T_holo_head = self.T_holo_map @ T
        self.publish(
            self.key("human.head", human_id=hid),
            HeadPose(self.header(self.frame, stamp=now, stream="head"), hid, pose_msg_from_matrix(T_holo_head)),
        )
        if self.params.publish_map:
            self.publish(
                self.key("human.head_map", human_id=hid),
                HeadPose(self.header("map", stamp=now, stream="head_map"), hid, pose_msg_from_matrix(T)),
            )


NODE = SimHeadset
