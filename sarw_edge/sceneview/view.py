"""The scene view: workspace frames in, renderer-neutral primitives out.

A :class:`SceneView` keeps what a viewer needs to draw the workspace (the
hologram table, models, spatial meshes, heads, alignments, robot frames,
paths) and turns each frame into the outputs it changes::

    view = SceneView()
    for out in view.ingest(key, frame):      # any frame of the workspace
        render(out)                          # SceneFrame, TransformFrame, GridFrame, ...
    for h in view.wanted_models():           # model hashes seen and not loaded
        ...query sarw/<ws>/model/<h>... ; view.add_model(blob)
    view.snapshot()                          # the latest output of every topic (a late viewer)

Frames are dispatched on their key's stream (:data:`sarw_edge.protocol.keys.STREAMS`),
so any key of any workspace works; frames of streams a view does not draw give
nothing. Pure: no I/O, no clock (stamps come from the frames).

What each stream gives (topics in :mod:`sarw_edge.sceneview.primitives`):

* hologram states (batched, per hologram, the coordinator's snapshot), by
  the mirror's rules (:class:`~sarw_edge.coordinator.mirror.TableMirror`: a
  viewer that tells the view of the coordinator's token, with
  :meth:`SceneView.coordinator_up`, draws states of the live coordinator
  only; a forged one raises the mirror's ``ValidationError``):
  ``map -> hologram/<id>`` on ``/tf/holograms`` when a pose changes; the
  holograms (mesh in the owner's colour, or their own colours when free; the
  id, and the owner, as a label) on ``/scene/holograms`` when the set, an
  owner or a model changes. A model not yet loaded is a sphere of its
  ``model_ref`` radius (or 5 cm) until :meth:`SceneView.add_model`;
* spatial meshes: ``/scene/room`` (one entity per human and mesh id, in the
  mesh's frame; an unchanged mesh sent again gives nothing);
* alignments and head poses: ``map -> holo/<human>`` and ``map -> <human>/head``
  on ``/tf/humans``; a new human adds its FoV frustum (``/scene/fov``, in its
  head frame) and a head marker (``/scene/agents``);
* robot poses and the ``tf`` stream: ``/tf/robots``; a new robot adds its
  base marker (``/scene/agents``);
* robot commands: the path as a line on ``/scene/paths`` (an empty path removes it);
* scene-level VPT: the floor region map on ``/regions/<human>``;
* augmented clouds and colour images: ``/cloud_aug/<robot>``, ``/color_aug/<robot>``;
* game events and node health: ``/log``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from sarw_edge.coordinator.mirror import TableMirror
from sarw_edge.errors import ModelError, SarwError
from sarw_edge.geometry import matrix_from_pose_msg
from sarw_edge.holograms import ModelCache
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    Alignment,
    Frame,
    GameEvent,
    HeadPose,
    HologramState,
    HologramStates,
    Image,
    ModelBlob,
    ModelRef,
    NodeHealth,
    PointCloud,
    RobotCommand,
    RobotPose,
    SpatialMesh,
    Transforms,
    VptRegions,
)
from sarw_edge.sceneview import colors
from sarw_edge.sceneview.primitives import (
    LOG,
    SCENE_AGENTS,
    SCENE_FOV,
    SCENE_HOLOGRAMS,
    SCENE_PATHS,
    SCENE_ROOM,
    TF_HOLOGRAMS,
    TF_HUMANS,
    TF_ROBOTS,
    CloudFrame,
    Entity,
    GridFrame,
    ImageFrame,
    Label,
    LineMode,
    Lines,
    LogFrame,
    LogLevel,
    Mesh,
    Output,
    Pose3,
    SceneFrame,
    Shape,
    ShapeKind,
    Transform,
    TransformFrame,
    cloud_topic,
    head_frame,
    headset_frame,
    hologram_frame,
    image_topic,
    regions_topic,
)
from sarw_edge.sceneview.shapes import (
    frustum_points,
    model_mesh,
    tinted,
    transform_from_matrix,
    transform_from_msg,
    transform_of,
)
from sarw_edge.vpt.fov import HOLOLENS1, Fov

IMAGE_ENCODINGS = ("rgb8", "bgr8", "mono8", "16UC1", "32FC1")


@dataclass(frozen=True)
class ViewConfig:
    """How the scene is drawn. ``fov``: the headsets' field of view (the
    HoloLens 1's by default); ``frustum_m``: how far a frustum reaches;
    ``cloud_max_points``: clouds are thinned to at most this many points
    (0: all); ``robot_radius_m``, ``robot_height_m``: the base marker (a
    TurtleBot2); ``label_m``: text height."""

    fov: Fov = HOLOLENS1
    frustum_m: float = 2.0
    cloud_max_points: int = 0
    robot_radius_m: float = 0.18
    robot_height_m: float = 0.45
    label_m: float = 0.12
    path_width_m: float = 0.03


@dataclass
class _Mesh:
    digest: str
    frame_id: str
    mesh: Mesh


@dataclass
class _Health:
    incarnation: str
    state: str
    rejected: dict[str, int] = field(default_factory=dict)


class SceneView:
    """The state behind the derived channels; see the module docstring."""

    def __init__(self, config: ViewConfig | None = None) -> None:
        self.config = config or ViewConfig()
        #: the coordinator's table by its rules (epochs, then versions; from
        #: the live coordinator only, once told of it: :meth:`coordinator_up`)
        self.table = TableMirror()
        self.holograms: dict[str, HologramState] = self.table.states  # updated in place
        self.models = ModelCache()
        self._radius: dict[str, float] = {}  # model hash -> bounding radius (from model refs)
        self._mesh_of: dict[str, Mesh] = {}  # model hash -> mesh in its own colours
        self._looks: dict[str, tuple[object, ...]] = {}
        self._rooms: dict[tuple[str, str], _Mesh] = {}
        self._humans_tf: dict[str, Transform] = {}
        self._robots_tf: dict[str, Transform] = {}
        self._alignment: dict[str, np.ndarray] = {}  # human -> T_map_holo
        self._head_map_seen: set[str] = set()
        self._humans: set[str] = set()
        self._robots: set[str] = set()
        self._paths: dict[str, Entity] = {}
        self._health: dict[str, _Health] = {}
        self._latest: dict[str, Output] = {}
        self._frustum = frustum_points(self.config.fov, self.config.frustum_m)

    # ------------------------------------------------------------------ API

    def ingest(self, key: str | keys.ParsedKey, frame: Frame) -> list[Output]:
        """The outputs ``frame`` on ``key`` changes (often none). A key that
        is not a workspace stream gives nothing."""
        try:
            parsed = keys.parse(key) if isinstance(key, str) else key
        except SarwError:
            return []
        handler = _HANDLERS.get(parsed.stream)
        if handler is None:
            return []
        outs = handler(self, parsed, frame)
        for o in outs:
            if not isinstance(o, LogFrame):
                self._latest[o.topic] = o
        return outs

    def add_model(self, blob: ModelBlob) -> list[Output]:
        """A model's bytes (the answer to a model query); redraws the holograms
        that show it. A model that does not load is remembered as failed."""
        if blob.model_hash in self.models:
            return []
        try:
            model = self.models.load_blob(blob)
        except ModelError:
            return []
        self._mesh_of[model.model_hash] = model_mesh(model, colors.FREE)
        return self._holograms_scene(blob.header.stamp)

    def wanted_models(self) -> list[str]:
        """Hashes of models that holograms show and that are neither loaded nor failed."""
        want = {s.model_hash for s in self.holograms.values()}
        return sorted(h for h in want if h not in self.models and h not in self.models.failed)

    def coordinator_up(self, epoch: int) -> bool:
        """The coordinator of ``epoch`` is alive (its ``coord/epoch/<n>``
        token appeared): from now on the table takes a newer epoch's states
        only while its token is live. Returns whether to ask that coordinator
        for its snapshot (a new incarnation)."""
        return self.table.coordinator_up(epoch)

    def coordinator_down(self, epoch: int) -> None:
        """The token of ``epoch`` went (the table stays as it is)."""
        self.table.coordinator_down(epoch)

    def snapshot(self) -> list[Output]:
        """The latest output of every topic (logs excepted), for a viewer that joins late."""
        return list(self._latest.values())

    # ------------------------------------------------------------------ holograms

    def _on_states(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, HologramStates)
        before = {h: s.pose for h, s in self.holograms.items()}
        self.table.apply(frame)  # a snapshot's missing holograms are gone; a new epoch's table wins
        moved = {h: s.pose for h, s in self.holograms.items()} != before
        stamp = frame.header.stamp
        outs: list[Output] = []
        if moved:
            tfs = tuple(
                transform_of("map", hologram_frame(h), stamp, s.pose) for h, s in sorted(self.holograms.items())
            )
            outs.append(TransformFrame(TF_HOLOGRAMS, stamp, tfs))
        looks = {h: self._look(s) for h, s in self.holograms.items()}
        if looks != self._looks:
            outs += self._holograms_scene(stamp)
        return outs

    def _look(self, s: HologramState) -> tuple[object, ...]:
        return (s.model_hash, s.owner, s.model_hash in self._mesh_of)

    def _holograms_scene(self, stamp: float) -> list[Output]:
        self._looks = {h: self._look(s) for h, s in self.holograms.items()}
        ents = tuple(self._hologram_entity(h, s) for h, s in sorted(self.holograms.items()))
        return [SceneFrame(SCENE_HOLOGRAMS, stamp, ents)]

    def _hologram_entity(self, hid: str, s: HologramState) -> Entity:
        cfg = self.config
        color = colors.agent_color(s.owner) if s.owner else colors.FREE
        mesh = self._mesh_of.get(s.model_hash)
        meshes: tuple[Mesh, ...] = ()
        shapes: tuple[Shape, ...] = ()
        if mesh is not None:
            meshes = (tinted(mesh, color, override=bool(s.owner)),)
            model = self.models.get(s.model_hash)
            top = float(model.bounds[1, 2]) if model is not None else 0.1
        else:
            r = self._radius.get(s.model_hash, 0.05)
            shapes = (Shape(ShapeKind.SPHERE, Pose3((0.0, 0.0, r)), (2 * r, 2 * r, 2 * r), color.with_alpha(0.6)),)
            top = 2 * r
        text = f"{hid} [{s.owner}]" if s.owner else hid
        label = Label(text, (0.0, 0.0, top + 0.06), color if s.owner else colors.TEXT, cfg.label_m)
        meta = (("owner", s.owner), ("model_hash", s.model_hash), ("version", str(s.version)))
        return Entity(hid, hologram_frame(hid), meshes, shapes, (label,), (), True, meta)

    def _on_model_ref(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, ModelRef)
        if frame.sphere_radius > 0 and frame.model_hash not in self._radius:
            self._radius[frame.model_hash] = float(frame.sphere_radius)
        return []

    def _on_model(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, ModelBlob)
        return self.add_model(frame)

    # ------------------------------------------------------------------ the room

    def _on_mesh(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, SpatialMesh)
        h = hashlib.sha1(frame.vertices.tobytes())
        h.update(frame.faces.tobytes())
        h.update(frame.header.frame_id.encode())
        digest = h.hexdigest()
        k = (frame.human_id, frame.mesh_id)
        old = self._rooms.get(k)
        if old is not None and old.digest == digest:
            return []
        mesh = Mesh(
            np.ascontiguousarray(frame.vertices, dtype=np.float32),
            np.ascontiguousarray(frame.faces, dtype=np.uint32),
            colors.ROOM,
        )
        self._rooms[k] = _Mesh(digest, frame.header.frame_id or "map", mesh)
        ents = tuple(
            Entity(f"{hid}/{mid}", m.frame_id, (m.mesh,), frame_locked=True, metadata=(("human_id", hid),))
            for (hid, mid), m in sorted(self._rooms.items())
        )
        return [SceneFrame(SCENE_ROOM, frame.header.stamp, ents)]

    # ------------------------------------------------------------------ humans

    def _on_alignment(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, Alignment)
        hid = frame.human_id
        self._alignment[hid] = matrix_from_pose_msg(frame.transform)
        stamp = frame.header.stamp
        self._humans_tf[headset_frame(hid)] = transform_of("map", headset_frame(hid), stamp, frame.transform)
        return [self._humans_frame(stamp)]

    def _on_head(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, HeadPose)
        hid = frame.human_id
        stamp = frame.header.stamp
        fid = frame.header.frame_id
        if parsed.stream == "human.head_map":
            self._head_map_seen.add(hid)
        elif hid in self._head_map_seen:
            return []  # the aligned stream is there: it wins over the headset's own
        if fid in ("map", ""):
            t = transform_of("map", head_frame(hid), stamp, frame.pose)
        else:
            T_map_holo = self._alignment.get(hid)
            if T_map_holo is None or fid != headset_frame(hid):
                return []  # not placeable in map yet
            t = transform_from_matrix("map", head_frame(hid), stamp, T_map_holo @ matrix_from_pose_msg(frame.pose))
        self._humans_tf[head_frame(hid)] = t
        outs: list[Output] = [self._humans_frame(stamp)]
        if hid not in self._humans:
            self._humans.add(hid)
            outs += [self._fov_scene(stamp), self._agents_scene(stamp)]
        return outs

    def _humans_frame(self, stamp: float) -> TransformFrame:
        return TransformFrame(TF_HUMANS, stamp, tuple(t for _, t in sorted(self._humans_tf.items())))

    def _fov_scene(self, stamp: float) -> SceneFrame:
        ents = tuple(
            Entity(
                f"fov/{hid}",
                head_frame(hid),
                lines=(Lines(self._frustum, colors.agent_color(hid), LineMode.LIST, 0.01),),
                metadata=(
                    ("human_id", hid),
                    ("fov_deg", f"{self.config.fov.horizontal_deg} x {self.config.fov.vertical_deg}"),
                ),
            )
            for hid in sorted(self._humans)
        )
        return SceneFrame(SCENE_FOV, stamp, ents)

    def _agents_scene(self, stamp: float) -> SceneFrame:
        cfg = self.config
        ents: list[Entity] = []
        for hid in sorted(self._humans):
            c = colors.agent_color(hid)
            head = Shape(ShapeKind.SPHERE, Pose3(), (0.2, 0.16, 0.22), c.with_alpha(0.8))
            ents.append(
                Entity(
                    f"human/{hid}", head_frame(hid), shapes=(head,), labels=(Label(hid, (0, 0, 0.25), c, cfg.label_m),)
                )
            )
        for rid in sorted(self._robots):
            c = colors.agent_color(rid)
            d, h = 2 * cfg.robot_radius_m, cfg.robot_height_m
            body = Shape(ShapeKind.CYLINDER, Pose3((0.0, 0.0, h / 2)), (d, d, h), c.with_alpha(0.8))
            nose = Shape(ShapeKind.CUBE, Pose3((cfg.robot_radius_m, 0.0, h)), (0.08, 0.04, 0.04), colors.TEXT)
            ents.append(
                Entity(
                    f"robot/{rid}",
                    f"{rid}/base_link",
                    shapes=(body, nose),
                    labels=(Label(rid, (0, 0, h + 0.15), c, cfg.label_m),),
                )
            )
        return SceneFrame(SCENE_AGENTS, stamp, tuple(ents))

    def _on_regions(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, VptRegions)
        cells = np.ascontiguousarray(np.asarray(frame.floor, dtype=np.uint8).T)  # (nx, ny) -> rows along y
        x, y, z = frame.origin
        grid = GridFrame(
            regions_topic(frame.human_id),
            frame.header.stamp,
            frame.header.frame_id or "map",
            Pose3((float(x), float(y), float(z) + 0.01)),
            float(frame.resolution),
            cells,
            colors.REGION_COLORS,
            colors.REGION_NAMES,
        )
        return [grid]

    # ------------------------------------------------------------------ robots

    def _robot_seen(self, rid: str, stamp: float) -> list[Output]:
        if rid in self._robots:
            return []
        self._robots.add(rid)
        return [self._agents_scene(stamp)]

    def _on_robot_pose(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, RobotPose)
        rid = frame.robot_id
        child = f"{rid}/base_link"
        self._robots_tf[child] = transform_of(frame.header.frame_id or "map", child, frame.header.stamp, frame.pose)
        return [self._robots_frame(frame.header.stamp), *self._robot_seen(rid, frame.header.stamp)]

    def _on_tf(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, Transforms)
        for t in frame.transforms:
            self._robots_tf[t.child] = transform_from_msg(t)
        return [self._robots_frame(frame.header.stamp)]

    def _robots_frame(self, stamp: float) -> TransformFrame:
        return TransformFrame(TF_ROBOTS, stamp, tuple(t for _, t in sorted(self._robots_tf.items())))

    def _on_cmd(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, RobotCommand)
        rid = frame.robot_id
        if frame.path:
            pts = np.asarray(frame.path, dtype=np.float64).reshape(-1, 3).copy()
            pts[:, 2] = np.maximum(pts[:, 2], 0.02)  # just above the floor
            line = Lines(pts, colors.agent_color(rid), LineMode.STRIP, self.config.path_width_m)
            goal = Label(frame.goal_id or "goal", tuple(map(float, pts[-1] + (0, 0, 0.1))), colors.TEXT, 0.08)  # type: ignore[arg-type]
            meta = (("robot_id", rid), ("goal_id", frame.goal_id), ("max_speed", str(frame.max_speed)))
            self._paths[rid] = Entity(
                f"path/{rid}", frame.header.frame_id or "map", lines=(line,), labels=(goal,), metadata=meta
            )
        elif self._paths.pop(rid, None) is None:
            return self._robot_seen(rid, frame.header.stamp)
        ents = tuple(e for _, e in sorted(self._paths.items()))
        return [SceneFrame(SCENE_PATHS, frame.header.stamp, ents), *self._robot_seen(rid, frame.header.stamp)]

    def _on_cloud(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, PointCloud)
        pts, cols, labels = frame.points, frame.colors, frame.labels
        n, cap = len(pts), self.config.cloud_max_points
        if cap and n > cap:
            idx = np.linspace(0, n - 1, cap).astype(np.int64)  # even thinning, deterministic
            pts = pts[idx]
            cols = cols[idx] if len(cols) == n else cols[:0]
            labels = labels[idx] if len(labels) == n else labels[:0]
        rid = frame.robot_id
        return [
            CloudFrame(
                cloud_topic(rid), frame.header.stamp, frame.header.frame_id, pts, cols, labels, tuple(frame.label_ids)
            )
        ]

    def _on_image(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, Image)
        if frame.encoding not in IMAGE_ENCODINGS:
            return []
        return [
            ImageFrame(
                image_topic(frame.robot_id), frame.header.stamp, frame.header.frame_id, frame.encoding, frame.pixels
            )
        ]

    # ------------------------------------------------------------------ logs

    def _on_game(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, GameEvent)
        parts = [frame.kind]
        if frame.hologram_id:
            parts.append(frame.hologram_id)
        if frame.agent_id:
            parts.append(f"by {frame.agent_id}")
        if frame.detail:
            parts.append(f"({frame.detail})")
        if frame.value:
            parts.append(f"value {frame.value:g}")
        return [LogFrame(LOG, frame.header.stamp, LogLevel.INFO, "game", " ".join(parts))]

    def _on_health(self, parsed: keys.ParsedKey, frame: Frame) -> list[Output]:
        assert isinstance(frame, NodeHealth)
        who = f"{frame.device_id}/{frame.node_id}"
        old = self._health.get(who)
        self._health[who] = _Health(frame.incarnation, frame.state, dict(frame.rejected))
        stamp = frame.header.stamp
        if old is None or old.incarnation != frame.incarnation:
            text = f"{frame.kind} incarnation {frame.incarnation} {frame.state}"
            return [LogFrame(LOG, stamp, LogLevel.INFO, who, text)]
        more = {c: n - old.rejected.get(c, 0) for c, n in frame.rejected.items() if n > old.rejected.get(c, 0)}
        if more:
            causes = ", ".join(f"{c} +{n}" for c, n in sorted(more.items()))
            return [LogFrame(LOG, stamp, LogLevel.WARNING, who, f"rejected input: {causes}")]
        if frame.state != old.state:
            level = LogLevel.INFO if frame.state == "running" else LogLevel.WARNING
            return [LogFrame(LOG, stamp, level, who, f"state {old.state} -> {frame.state}")]
        counters = " ".join(f"{k}={v:g}" for k, v in sorted(frame.counters.items()))
        text = f"{frame.state} up {frame.uptime_s:.0f} s {counters}".rstrip()
        return [LogFrame(LOG, stamp, LogLevel.DEBUG, who, text)]


_HANDLERS = {
    "holograms.state": SceneView._on_states,
    "hologram.state": SceneView._on_states,
    "coord.snapshot": SceneView._on_states,
    "hologram.model": SceneView._on_model_ref,
    "model": SceneView._on_model,
    "human.mesh": SceneView._on_mesh,
    "human.alignment": SceneView._on_alignment,
    "human.head": SceneView._on_head,
    "human.head_map": SceneView._on_head,
    "human.vpt.regions": SceneView._on_regions,
    "robot.pose": SceneView._on_robot_pose,
    "tf": SceneView._on_tf,
    "robot.cmd": SceneView._on_cmd,
    "robot.cloud_aug": SceneView._on_cloud,
    "robot.color_aug": SceneView._on_image,
    "game.events": SceneView._on_game,
    "health": SceneView._on_health,
}

#: the streams a view draws: a viewer need subscribe to no other
STREAMS = tuple(sorted(_HANDLERS))


__all__ = ["IMAGE_ENCODINGS", "STREAMS", "SceneView", "ViewConfig"]
