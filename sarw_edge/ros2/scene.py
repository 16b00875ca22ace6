"""The shared workspace to ROS 2: what RViz or Foxglove shows with no plugin.

What is drawn comes from :class:`sarw_edge.sceneview.SceneView` (fed the
hologram table, the models, the humans' head poses and VPT); its table
follows the coordinator's ``coord/epoch/<n>`` token and takes states from
the live coordinator only, as every mirror does (a forged state is refused
and counted). This module publishes it at ``scene_hz`` when it changed,
latched (transient-local):

* ``<holograms>`` (MarkerArray): every hologram as a ``TRIANGLE_LIST`` mesh in
  its owner's colour, with its id and owner as text;
* ``<humans>/face_<id>`` (PoseStamped in ``map``): each human's head (REP-155
  names a person's face frame ``face_<id>``; x forward, z up, as sarw's head);
* ``<humans>/face_<id>/regions`` (OccupancyGrid): that human's region floor
  map (focus 0, transition 50, blocked 100);
* ``<costs>`` (MarkerArray): each human's object costs as text above the holograms.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from numpy.typing import NDArray
from visualization_msgs.msg import MarkerArray

from sarw_edge.geometry import matrix_from_pose_msg
from sarw_edge.node.base import Node
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame, HeadPose, HologramStates, ModelBlob, VptObjects, VptRegions
from sarw_edge.ros2 import convert, markers, ros_name
from sarw_edge.ros2.params import Ros2BridgeParams
from sarw_edge.ros2.stamps import StampMapper
from sarw_edge.sceneview import SCENE_HOLOGRAMS, GridFrame, SceneFrame, SceneView, hologram_frame

if TYPE_CHECKING:
    from sarw_edge.ros2.rosnode import RosSide

FloatArray = NDArray[np.float64]


def face_topic(humans: str, human_id: str) -> str:
    """``<humans>/face_<id>`` with the id as a ROS name token."""
    return f"{humans.rstrip('/')}/face_{ros_name(human_id)}"


class SceneOut:
    def __init__(self, node: Node[Ros2BridgeParams], ros: RosSide, qos: Any, stamps: StampMapper) -> None:
        self.node = node
        self.ros = ros
        self.qos = qos
        self.stamps = stamps
        p = node.params
        self.topics = p.topics
        self.map_frame = p.frames.map
        self.view = SceneView()
        self.heads: dict[str, Any] = {}
        self.grids: dict[str, Any] = {}
        self.vpt: dict[str, VptObjects] = {}
        self.dirty: set[str] = set()
        self._asked: dict[str, float] = {}
        self.period = 1.0 / p.scene_hz if p.scene_hz > 0 else 0.0
        self.sent = -1e18
        self.pub_holograms = ros.publisher(MarkerArray, p.topics.holograms, qos) if p.topics.holograms else None
        self.pub_costs = ros.publisher(MarkerArray, p.topics.costs, qos) if p.topics.costs else None
        if p.scene_hz <= 0:
            return
        if self.pub_holograms is not None:
            node.subscribe(node.pattern("holograms.state"), HologramStates, self.on_states)
            node.subscribe(node.pattern("hologram.state"), HologramStates, self.on_states)
            node.watch(node.pattern("coord.epoch"), self.on_coordinator)
            node.request(node.key("coord.snapshot"), None, self.on_snapshot)
        if p.topics.humans:
            node.subscribe(node.pattern("human.vpt.regions"), VptRegions, self.on_regions, latest=True)
        if self.pub_costs is not None:
            node.subscribe(node.pattern("human.vpt.objects"), VptObjects, self.on_vpt, latest=True)

    # ------------------------------------------------------------------ in

    def on_snapshot(self, replies: list[tuple[str, Frame]]) -> None:
        for key, frame in replies:
            if isinstance(frame, HologramStates):
                self.on_states(key, frame)

    def on_coordinator(self, token: str, alive: bool) -> None:
        epoch = keys.epoch_of(token)
        if not alive:
            self.view.coordinator_down(epoch)
        elif self.view.coordinator_up(epoch):  # a new incarnation: its table
            self.node.request(self.node.key("coord.snapshot"), None, self.on_snapshot)

    def on_states(self, key: str, frame: HologramStates) -> None:
        if self.view.ingest(key, frame):  # moved, taken or put down
            self.dirty.add("holograms")
        if self.view.table.wants_snapshot:  # a new incarnation spoke before its snapshot came
            self.view.table.wants_snapshot = False
            self.node.request(self.node.key("coord.snapshot"), None, self.on_snapshot)
        now = self.node.clock.now()
        for h in self.view.wanted_models():
            if now - self._asked.get(h, -1e18) > 5.0:
                self._asked[h] = now
                self.node.request(self.node.key("model", model_hash=h), None, self.on_model)

    def on_model(self, replies: list[tuple[str, Frame]]) -> None:
        for _key, frame in replies:
            if isinstance(frame, ModelBlob) and self.view.add_model(frame):
                self.dirty.add("holograms")

    def on_head(self, key: str, frame: HeadPose) -> None:
        pub = self.heads.get(frame.human_id)
        if pub is None:
            pub = self.heads[frame.human_id] = self.ros.publisher(
                PoseStamped, face_topic(self.topics.humans, frame.human_id), self.qos
            )
        T = matrix_from_pose_msg(frame.pose)
        pub.publish(convert.pose_stamped_out(T, self.map_frame, self.stamps.to_ros(frame.header.stamp)))
        self.node.count("ros_out:heads")

    def on_regions(self, key: str, frame: VptRegions) -> None:
        for out in self.view.ingest(key, frame):
            if isinstance(out, GridFrame):
                pub = self.grids.get(frame.human_id)
                if pub is None:
                    topic = face_topic(self.topics.humans, frame.human_id) + "/regions"
                    pub = self.grids[frame.human_id] = self.ros.publisher(OccupancyGrid, topic, self.qos)
                pub.publish(markers.grid_message(out, self.stamps.to_ros(out.stamp)))
                self.node.count("ros_out:regions")

    def on_vpt(self, key: str, frame: VptObjects) -> None:
        self.vpt[frame.human_id] = frame
        self.dirty.add("costs")

    # ------------------------------------------------------------------ out

    def _where(self, frame_id: str) -> FloatArray | None:
        for hid, s in self.view.holograms.items():
            if hologram_frame(hid) == frame_id:
                return matrix_from_pose_msg(s.pose)
        return np.eye(4) if frame_id == self.map_frame else None

    def tick(self, now: float) -> None:
        if not self.dirty or not self.period or now - self.sent < self.period:
            return
        self.sent = now
        stamp = self.stamps.to_ros(now)
        if "holograms" in self.dirty and self.pub_holograms is not None:
            scene = next(
                (o for o in self.view.snapshot() if isinstance(o, SceneFrame) and o.topic == SCENE_HOLOGRAMS), None
            )
            if scene is not None:
                self.pub_holograms.publish(markers.scene_markers(scene, self._where, self.map_frame, stamp))
                self.node.count("ros_out:holograms")
        if "costs" in self.dirty and self.pub_costs is not None:
            where = {hid: np.asarray(s.pose.position) for hid, s in self.view.holograms.items()}
            for vpt in self.vpt.values():
                self.pub_costs.publish(markers.cost_markers(vpt, where, self.map_frame, stamp))
            self.node.count("ros_out:costs")
        self.dirty.clear()
