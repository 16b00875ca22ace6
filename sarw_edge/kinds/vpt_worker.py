"""``vpt-worker``: visual perspective taking for the humans this worker owns.

Run N of them (the runtime starts ``replicas`` processes, by default one per
core). Humans are spread by the application, not by Zenoh: every worker
watches the liveliness tokens of the workspace (``sarw/<ws>/live/**``), learns
which belong to ``vpt-worker`` nodes from their presence frames (a worker
re-announces its presence when it hears a new node's presence, which that
node sends after subscribing, so a newcomer learns the others at once; and
every ``announce_s`` as a safety net), and serves the humans that rendezvous hashing over that set
gives it (:mod:`sarw_edge.vpt.assign`). Every worker computes the same
assignment, so a worker killed with SIGKILL (its token vanishes within
milliseconds) has its humans taken over at the next liveliness event, and a
joining worker takes its share.

Inputs (all workers receive all of them; only owners compute):

* ``human.head_map`` (HeadPose, ``frame_id`` ``map``): eye = head origin,
  facing = head x axis;
* ``holograms.state`` and ``hologram.state`` (HologramStates; a snapshot
  replaces the table) and, at start, the ``coord.snapshot`` query;
* models by hash: a request on ``model/<hash>`` (the coordinator's
  queryable), answered with a ModelBlob, loaded into a
  :class:`~sarw_edge.holograms.cache.ModelCache`; a hologram whose model is
  not loaded yet is left out of the VPT;
* ``human.mesh`` (SpatialMesh): pieces (``mesh_id``) of each human's spatial
  map, joined. ``frame_id`` ``map`` is used as is; any other frame (the
  headset's world, ``holo/<human_id>``) is moved into ``map`` with that
  human's latest ``human.alignment`` (T_map_holo), and waits for one. A human
  without a mesh of its own uses the most recently updated mesh of any human
  (one room, several headsets).

Outputs, for each owned human with a fresh head pose (younger than
``stale_s``): ``human.vpt.objects`` every tick (``objects_hz``) and
``human.vpt.regions`` at ``regions_hz``.

Numeric libraries are kept to one thread per worker process (one worker per
core is the plan): at start, in a real process, ``threadpoolctl`` limits
every loaded BLAS and OpenMP pool to one thread. Under the lockstep driver
nothing is changed (the process is not the worker's own). A device file may
also set ``OMP_NUM_THREADS`` and friends in the node's ``env:``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_info, threadpool_limits

from sarw_edge.coordinator.mirror import TableMirror
from sarw_edge.errors import GeometryError, ValidationError
from sarw_edge.geometry import matrix_from_pose_msg, matrix_from_quat, transform_points
from sarw_edge.holograms.cache import ModelCache
from sarw_edge.node.base import Node
from sarw_edge.node.uses import TABLE, Uses
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    Alignment,
    Frame,
    HeadPose,
    HologramState,
    HologramStates,
    ModelBlob,
    NodePresence,
    SpatialMesh,
    VptObject,
    VptObjects,
    VptRegions,
)
from sarw_edge.vpt.assign import Incarnation, WorkerSet
from sarw_edge.vpt.fov import Headset, fov_of
from sarw_edge.vpt.models import CasterCache, hologram_from_state
from sarw_edge.vpt.objects import IncrementalObjects, ObjectParams
from sarw_edge.vpt.raycast import Backend
from sarw_edge.vpt.regions import RegionMap, RegionParams, RegionStatic, VoxelGrid, room_grid
from sarw_edge.vpt.scene import StaticScene, VptHologram

KIND = "vpt-worker"


def limit_blas_threads() -> int:
    """Limit the process's loaded BLAS and OpenMP pools to one thread each,
    for good (not as a context); how many pools there are."""
    threadpool_limits(limits=1)
    return len(threadpool_info())


@dataclass(frozen=True)
class VptWorkerParams:
    """``objects_hz``: tick rate, one VptObjects per owned human per tick.
    ``regions_hz``: VptRegions per owned human per second (0: none).
    ``bounds``: the region grid's box ``[x0, y0, z0, x1, y1, z1]`` in ``map``
    (empty: the static mesh's bounds). ``max_static_faces``: decimation bound
    of the spatial mesh (0: the backend's default). ``stale_s``: head poses
    older than this are not served. ``model_retry_s``: wait before asking
    again for a model that did not come. ``announce_s``: period of this
    worker's presence re-announcement (besides the one answering a newcomer).
    ``forget_s``: a human unheard for this long is dropped with its caches.
    ``align_tol_m``, ``align_tol_deg``: how far a headset's alignment must move
    before its headset-frame mesh is moved (and its BVH rebuilt).
    Each human's objects are recomputed where they changed only (a turning
    head: angles and FoV, no rays; a moving hologram: its rays and those of
    the holograms it may hide; :class:`~sarw_edge.vpt.objects.IncrementalObjects`)."""

    objects_hz: float = 10.0
    regions_hz: float = 2.0
    headset: Headset = Headset.HOLOLENS1
    resolution: float = 0.1
    move_threshold: float = 0.05
    samples: int = 64
    occluded_below: float = 0.5
    margin: float = 0.02
    backend: Backend = Backend.AUTO
    max_static_faces: int = 0
    bounds: list[float] = field(default_factory=list)
    stale_s: float = 2.0
    model_retry_s: float = 2.0
    model_timeout_s: float = 2.0
    announce_s: float = 5.0
    forget_s: float = 60.0
    align_tol_m: float = 0.02
    align_tol_deg: float = 0.5


@dataclass
class _Human:
    eye: NDArray[np.float64]
    R: NDArray[np.float64]
    stamp: float
    received: float
    regions: RegionMap | None = None
    regions_scene: tuple[str, int] | None = None
    next_regions: float = 0.0
    last_key: tuple[object, ...] | None = None
    last_objects: list[VptObject] = field(default_factory=list)
    objects: IncrementalObjects = field(default_factory=IncrementalObjects)


@dataclass
class _MeshPart:
    frame_id: str
    vertices: NDArray[np.float32]
    faces: NDArray[np.int64]


class VptWorker(Node[VptWorkerParams]):
    KIND = KIND
    Params = VptWorkerParams
    USES = TABLE + Uses(
        publishes=("human.vpt.objects", "human.vpt.regions"),
        subscribes=("human.head_map", "human.mesh", "human.alignment", "presence"),
        queries=("model",),
        watches=("live",),
    )

    def start(self) -> None:
        p = self.params
        if not p.objects_hz > 0:
            raise ValidationError("objects_hz", "> 0", p.objects_hz)
        if p.bounds and len(p.bounds) != 6:
            raise ValidationError("bounds", "6 numbers [x0, y0, z0, x1, y1, z1] or []", p.bounds)
        if not self.ctx.simulated:
            limit_blas_threads()
        self.tick_hz = p.objects_hz
        self.fov = fov_of(p.headset)
        self.object_params = ObjectParams(p.samples, p.occluded_below, p.margin)
        self.region_params = RegionParams(p.move_threshold, p.margin)
        self.workers = WorkerSet(Incarnation(self.ctx.device_id, self.node_id, self.ctx.incarnation), KIND)
        self.humans: dict[str, _Human] = {}
        self.table = TableMirror()
        self.models = ModelCache()
        self.casters = CasterCache(p.backend)
        self._model_wait: dict[str, float] = {}  # hash -> when to ask again
        self._holo_cache: dict[str, tuple[tuple[object, ...], VptHologram]] = {}
        self._holograms: list[VptHologram] = []
        self._holo_version = 0
        self._holo_dirty = True
        self.meshes: dict[str, dict[str, _MeshPart]] = {}
        self.mesh_version: dict[str, int] = {}
        self.mesh_order: list[str] = []  # humans by latest mesh update, newest last
        self.alignments: dict[str, NDArray[np.float64]] = {}
        self._scenes: dict[str, tuple[int, StaticScene]] = {}
        self._region_static: dict[str, RegionStatic] = {}
        self._owned: set[str] = set()
        self._heard: set[Incarnation] = set()
        self._next_announce = self.clock.now() + p.announce_s

        self.subscribe(self.pattern("human.head_map"), HeadPose, self.on_head, latest=True)
        self.subscribe(self.pattern("holograms.state"), HologramStates, self.on_states)
        self.subscribe(self.pattern("hologram.state"), HologramStates, self.on_states)
        self.subscribe(self.pattern("human.mesh"), SpatialMesh, self.on_mesh)
        self.subscribe(self.pattern("human.alignment"), Alignment, self.on_alignment)
        self.subscribe(self.pattern("presence"), NodePresence, self.on_presence)
        self.watch(self.pattern("live"), self.on_token)
        self.watch(self.pattern("coord.epoch"), self.on_coordinator)
        self._ask_snapshot()

    # ------------------------------------------------------------------ membership

    def on_token(self, key: str, alive: bool) -> None:
        if self.workers.on_token(key, alive):
            self._reassigned()

    def on_presence(self, key: str, frame: NodePresence) -> None:
        inc = Incarnation(frame.device_id, frame.node_id, frame.incarnation)
        if inc not in self._heard and inc != self.workers.self_:
            # a newcomer (any node) learns that this one is a worker; its
            # presence comes after its subscriptions, so this reaches it
            self._heard.add(inc)
            self._announce()
        if self.workers.on_presence(frame.device_id, frame.node_id, frame.incarnation, frame.kind):
            self._reassigned()

    def _announce(self) -> None:
        self.publish_presence()

    def _reassigned(self) -> None:
        """Serve newly owned humans at once (failover is not held back a tick)."""
        self.count("reassignments")
        owned = {h for h in self.humans if self.workers.mine(h)}
        gained = owned - self._owned
        self._owned = owned
        now = self.clock.now()
        for h in sorted(gained):
            self._serve(h, now, regions=False)

    def owns(self, human_id: str) -> bool:
        return self.workers.mine(human_id)

    # ------------------------------------------------------------------ inputs

    def on_head(self, key: str, frame: HeadPose) -> None:
        if frame.header.frame_id != "map":
            raise ValidationError("header.frame_id", "'map' (human.head_map)", frame.header.frame_id)
        p = np.asarray(frame.pose.position, dtype=np.float64)
        if not np.all(np.isfinite(p)):
            raise GeometryError("pose.position: expected finite values", field="pose.position")
        R = matrix_from_quat(frame.pose.orientation)
        h = self.humans.get(frame.human_id)
        now = self.clock.now()
        if h is None:
            self.humans[frame.human_id] = _Human(p, R, frame.header.stamp, now)
            if self.owns(frame.human_id):
                self._owned.add(frame.human_id)
        else:
            h.eye, h.R, h.stamp, h.received = p, R, frame.header.stamp, now

    def on_snapshot(self, replies: list[tuple[str, Frame]]) -> None:
        for key, frame in replies:
            if isinstance(frame, HologramStates):
                self.on_states(key, frame)

    def _ask_snapshot(self) -> None:
        self.request(self.key("coord.snapshot"), None, self.on_snapshot, timeout=self.params.model_timeout_s)

    def on_coordinator(self, token: str, alive: bool) -> None:
        if alive and self.table.coordinator_up(keys.epoch_of(token)):
            self._ask_snapshot()

    def on_states(self, key: str, frame: HologramStates) -> None:
        if self.table.apply(frame):
            self._holo_dirty = True
            self._fetch_models()
        if self.table.wants_snapshot:
            self.table.wants_snapshot = False
            self._ask_snapshot()

    @property
    def states(self) -> dict[str, HologramState]:
        return self.table.states

    def _fetch_models(self) -> None:
        now = self.clock.now()
        for s in self.states.values():
            h = s.model_hash
            if h in self.models or h in self.models.failed or self._model_wait.get(h, -math.inf) > now:
                continue
            self._model_wait[h] = now + self.params.model_retry_s
            self.count("model_requests")
            self.request(self.key("model", model_hash=h), None, self.on_model, timeout=self.params.model_timeout_s)

    def on_model(self, replies: list[tuple[str, Frame]]) -> None:
        for _key, frame in replies:
            if isinstance(frame, ModelBlob) and frame.model_hash not in self.models:
                self.models.load_blob(frame)
                self._model_wait.pop(frame.model_hash, None)
                self._holo_dirty = True
                self.count("models_loaded")

    def on_alignment(self, key: str, frame: Alignment) -> None:
        """Keep the alignment used for a headset-frame mesh until it moves by
        more than ``align_tol_m`` / ``align_tol_deg``: alignments arrive with
        every sighting and each mesh rebuild costs a BVH build."""
        T = matrix_from_pose_msg(frame.transform)
        old = self.alignments.get(frame.human_id)
        if old is not None:
            dt = float(np.linalg.norm(T[:3, 3] - old[:3, 3]))
            cos = (float(np.trace(old[:3, :3].T @ T[:3, :3])) - 1.0) / 2.0
            da = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
            if dt <= self.params.align_tol_m and da <= self.params.align_tol_deg:
                return
        self.alignments[frame.human_id] = T
        if any(part.frame_id != "map" for part in self.meshes.get(frame.human_id, {}).values()):
            self._mesh_changed(frame.human_id)

    def on_mesh(self, key: str, frame: SpatialMesh) -> None:
        faces = np.asarray(frame.faces, dtype=np.int64)
        n = len(frame.vertices)
        if faces.size and (int(faces.min()) < 0 or int(faces.max()) >= n):
            # the codec refuses these on the wire; a mesh handed over in-process
            # must not reach the scene either (it would fail every tick)
            raise ValidationError(
                "faces", f"indices of 'vertices' in [0, {n})", f"[{faces.min()}, {faces.max()}]", cause="range:faces"
            )
        parts = self.meshes.setdefault(frame.human_id, {})
        part = _MeshPart(frame.header.frame_id or "map", np.asarray(frame.vertices), faces)
        old = parts.get(frame.mesh_id)
        if (
            old is not None
            and old.frame_id == part.frame_id
            and np.array_equal(old.vertices, part.vertices)
            and np.array_equal(old.faces, part.faces)
        ):
            return  # a headset resending an unchanged mesh rebuilds nothing
        parts[frame.mesh_id] = part
        self._mesh_changed(frame.human_id)

    def _mesh_changed(self, human_id: str) -> None:
        self.mesh_version[human_id] = self.mesh_version.get(human_id, 0) + 1
        if human_id in self.mesh_order:
            self.mesh_order.remove(human_id)
        self.mesh_order.append(human_id)

    # ------------------------------------------------------------------ scene

    def holograms(self) -> list[VptHologram]:
        """The holograms with a loaded model, as VPT sees them (rebuilt only
        for those whose state changed)."""
        if not self._holo_dirty:
            return self._holograms
        out = []
        for hid in sorted(self.states):
            s = self.states[hid]
            model = self.models.get(s.model_hash)
            if model is None:
                continue
            sig = (s.model_hash, s.pose)
            cached = self._holo_cache.get(hid)
            if cached is None or cached[0] != sig:
                cached = (sig, hologram_from_state(s, model, self.casters, self.params.samples))
                self._holo_cache[hid] = cached
            out.append(cached[1])
        self._holo_dirty = False
        if len(out) != len(self._holograms) or any(a is not b for a, b in zip(out, self._holograms, strict=False)):
            # a state frame that changes nothing (the coordinator's keepalive
            # table) leaves every human's result valid
            self._holograms = out
            self._holo_version += 1
        return self._holograms

    def _mesh_ready(self, human_id: str) -> bool:
        parts = self.meshes.get(human_id)
        if not parts:
            return False
        return human_id in self.alignments or all(p.frame_id == "map" for p in parts.values())

    def _scene_source(self, human_id: str) -> str | None:
        if self._mesh_ready(human_id):
            return human_id
        for h in reversed(self.mesh_order):
            if self._mesh_ready(h):
                return h
        return None

    def _mesh_arrays(self, human_id: str) -> tuple[NDArray[np.float64], NDArray[np.int64]] | None:
        parts = self.meshes.get(human_id)
        if not parts:
            return None
        vs, fs, base = [], [], 0
        for part in parts.values():
            v = np.asarray(part.vertices, dtype=np.float64)
            if part.frame_id != "map":
                T = self.alignments.get(human_id)
                if T is None:
                    return None
                v = transform_points(T, v)
            vs.append(v)
            fs.append(part.faces + base)
            base += len(v)
        return np.concatenate(vs), np.concatenate(fs)

    def scene_for(self, human_id: str) -> tuple[str, int, StaticScene] | None:
        src = self._scene_source(human_id)
        if src is None:
            return None
        version = self.mesh_version[src]
        cached = self._scenes.get(src)
        if cached is None or cached[0] != version:
            arrays = self._mesh_arrays(src)
            assert arrays is not None
            bound = self.params.max_static_faces or None
            cached = (version, StaticScene.build(arrays[0], arrays[1], self.params.backend, bound))
            self._scenes[src] = cached
            self.count("static_builds")
        return src, version, cached[1]

    def _grid(self, scene: StaticScene) -> VoxelGrid:
        b = self.params.bounds
        if b:
            return VoxelGrid.covering(b[:3], b[3:], self.params.resolution)
        return room_grid(scene, self.params.resolution)

    # ------------------------------------------------------------------ serving

    def tick(self, now: float) -> None:
        if now >= self._next_announce:
            # a safety net for a presence frame lost in a race
            self._next_announce = now + self.params.announce_s
            self._announce()
        if any(s.model_hash not in self.models for s in self.states.values()):
            self._fetch_models()  # a model that did not come: ask again (rate-limited)
        for hid in [h for h, v in self.humans.items() if now - v.received > self.params.forget_s]:
            del self.humans[hid]  # left the workspace: its region map goes too
            self._owned.discard(hid)
        for hid in sorted(self.humans):
            if self.owns(hid):
                self._serve(hid, now, regions=self.params.regions_hz > 0)

    def _serve(self, human_id: str, now: float, regions: bool) -> None:
        h = self.humans[human_id]
        if now - h.received > self.params.stale_s:
            return
        scene_info = self.scene_for(human_id)
        holos = self.holograms()
        scene = scene_info[2] if scene_info is not None else None
        key = (h.eye.tobytes(), h.R.tobytes(), self._holo_version, scene_info[:2] if scene_info else None)
        if key != h.last_key:
            h.last_objects = h.objects.update(scene, h.eye, h.R, holos, self.fov, self.object_params)
            h.last_key = key
            self.count("objects_computed")
        self.publish(
            self.key("human.vpt.objects", human_id=human_id),
            VptObjects(
                self.header("map", stream=f"objects/{human_id}", stamp=h.stamp),
                human_id=human_id,
                eye=(float(h.eye[0]), float(h.eye[1]), float(h.eye[2])),
                facing=(float(h.R[0, 0]), float(h.R[1, 0]), float(h.R[2, 0])),
                objects=h.last_objects,
                worker=self.node_id,
            ),
        )
        if regions and scene_info is not None and now >= h.next_regions:
            h.next_regions = now + 1.0 / self.params.regions_hz
            self._regions(human_id, h, scene_info, holos)

    def _regions(
        self, human_id: str, h: _Human, scene_info: tuple[str, int, StaticScene], holos: list[VptHologram]
    ) -> None:
        src, version, scene = scene_info
        if h.regions is None or h.regions_scene != (src, version):
            static = self._region_static.get(src)
            if static is None or static.scene is not scene:
                static = RegionStatic.build(self._grid(scene), scene, self.region_params.occupied)
                self._region_static[src] = static
                self.count("region_static_builds")
            h.regions = RegionMap(static.grid, scene, self.fov, self.region_params, static)
            h.regions_scene = (src, version)
        h.regions.set_holograms(holos)
        r = h.regions.update(h.eye, h.R)
        self.count("regions_cast" if r.cast else "regions_turn")
        g = h.regions.grid
        self.publish(
            self.key("human.vpt.regions", human_id=human_id),
            VptRegions(
                self.header("map", stream=f"regions/{human_id}", stamp=h.stamp),
                human_id=human_id,
                origin=g.origin,
                resolution=g.resolution,
                grid=r.grid,
                floor=r.floor,
                worker=self.node_id,
            ),
        )

    def health_counters(self) -> dict[str, float]:
        return {
            "humans_owned": float(sum(1 for h in self.humans if self.owns(h))),
            "workers": float(len(self.workers.members())),
            "holograms": float(len(self._holograms)),
            "models": float(len(self.models)),
            "object_rows_computed": float(sum(h.objects.rows_computed for h in self.humans.values())),
        }


NODE = VptWorker
