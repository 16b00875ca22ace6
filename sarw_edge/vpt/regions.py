"""Scene-level VPT: the region map of the room from one human's eye.

A :class:`VoxelGrid` (10 cm by default) covers the room; voxel ``(i, j, k)``
has its min corner at ``origin + resolution * (i, j, k)`` and is judged by its
centre. Each voxel gets a :class:`~sarw_edge.protocol.frames.RegionCode`:

* ``UNKNOWN``: outside the mapped space (the static mesh's bounding box), or
  no mesh yet;
* ``OCCUPIED``: a real surface passes through it (static, computed once per
  mesh; ``RegionParams.occupied=False`` turns this class off);
* ``BLOCKED``: the segment from the eye to its centre hits a real surface or a
  hologram (more than ``margin`` before the centre): the body must move;
* ``TRANSITION``: visible, outside the FoV: a head turn shows it;
* ``FOCUS``: visible and inside the FoV.

Visibility depends on the eye's position and the scene only, so it is cached
(per voxel: visible or not, and the unit direction from the eye). It is
recomputed when the eye has moved more than ``move_threshold`` (default 5 cm,
half a voxel) since the last cast, when the static scene is replaced, or when
a hologram moved (then only the hologram layer is recast, for the voxels the
static scene leaves visible). A head turn alone costs one (Nv, 3) @ (3, 3)
product and the FoV test: no ray casting.

The floor projection (``floor[i, j]``) takes the most visible class of each
column: FOCUS, then TRANSITION, BLOCKED, OCCUPIED, UNKNOWN.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import GeometryError
from sarw_edge.protocol.frames import RegionCode
from sarw_edge.vpt.fov import HOLOLENS1, Fov
from sarw_edge.vpt.objects import check_eye
from sarw_edge.vpt.raycast import BoolArray, FloatArray
from sarw_edge.vpt.scene import StaticScene, VptHologram, holograms_block

U8Array = NDArray[np.uint8]

#: floor projection priority (lower wins), indexed by RegionCode value
_RANK = np.array([4, 0, 1, 2, 3], dtype=np.uint8)  # UNKNOWN, FOCUS, TRANSITION, BLOCKED, OCCUPIED
_UNRANK = np.array(
    [RegionCode.FOCUS, RegionCode.TRANSITION, RegionCode.BLOCKED, RegionCode.OCCUPIED, RegionCode.UNKNOWN],
    dtype=np.uint8,
)


@dataclass(frozen=True)
class VoxelGrid:
    """``shape`` (nx, ny, nz) voxels of ``resolution`` metres from ``origin`` (min corner)."""

    origin: tuple[float, float, float]
    resolution: float
    shape: tuple[int, int, int]

    def __post_init__(self) -> None:
        if not self.resolution > 0.0:
            raise GeometryError(f"resolution: expected > 0, got {self.resolution!r}", field="resolution")
        if any(n < 1 for n in self.shape):
            raise GeometryError(f"grid shape: expected >= 1 voxels per axis, got {self.shape}", field="shape")

    @classmethod
    def covering(cls, lo: ArrayLike, hi: ArrayLike, resolution: float = 0.1) -> VoxelGrid:
        """The grid of ``resolution`` whose voxels cover the box [lo, hi]."""
        a = np.asarray(lo, dtype=np.float64).reshape(3)
        b = np.asarray(hi, dtype=np.float64).reshape(3)
        shape = np.maximum(np.ceil((b - a) / resolution - 1e-9).astype(np.int64), 1)
        return cls(
            (float(a[0]), float(a[1]), float(a[2])), float(resolution), (int(shape[0]), int(shape[1]), int(shape[2]))
        )

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1] * self.shape[2]

    def centers(self) -> FloatArray:
        """(N, 3) voxel centres in C order (``grid.reshape(-1)`` order)."""
        idx = np.indices(self.shape, dtype=np.float64).reshape(3, -1).T
        return np.asarray(np.asarray(self.origin) + (idx + 0.5) * self.resolution, dtype=np.float64)

    def index_of(self, points: ArrayLike) -> tuple[NDArray[np.int64], BoolArray]:
        """(n, 3) points -> flat voxel indices (n,) and whether each is inside."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        ijk = np.floor((p - np.asarray(self.origin)) / self.resolution).astype(np.int64)
        inside = np.all((ijk >= 0) & (ijk < np.asarray(self.shape)), axis=1)
        ijk = np.clip(ijk, 0, np.asarray(self.shape) - 1)
        return np.ravel_multi_index(ijk.T, self.shape).astype(np.int64), inside


@dataclass(frozen=True)
class RegionParams:
    """``move_threshold``: metres the eye may move before visibility is recast.
    ``margin``: metres before a voxel centre a surface may lie without blocking
    it. ``occupied``: mark voxels crossed by real surfaces OCCUPIED."""

    move_threshold: float = 0.05
    margin: float = 0.02
    occupied: bool = True


@dataclass(frozen=True, eq=False)
class Regions:
    """One update: ``grid`` (nx, ny, nz) and ``floor`` (nx, ny) RegionCode values,
    the ``eye`` visibility was cast from, and whether this update cast rays."""

    grid: U8Array
    floor: U8Array
    eye: FloatArray
    cast: bool


def floor_projection(grid: U8Array) -> U8Array:
    """(nx, ny, nz) codes -> (nx, ny): the most visible class of each column."""
    return np.asarray(_UNRANK[_RANK[grid].min(axis=2)], dtype=np.uint8)


def surface_points(vertices: FloatArray, faces: NDArray[np.int64], spacing: float) -> FloatArray:
    """Points on every triangle no farther than ``spacing`` apart (a barycentric
    lattice per triangle, its level set by the longest edge) -> (m, 3)."""
    if len(faces) == 0:
        return np.zeros((0, 3))
    tri = vertices[faces]
    edge = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    level = np.clip(np.ceil(edge / spacing), 1, 256).astype(np.int64)
    out = []
    for n in np.unique(level):
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        a, b = i[keep] / n, j[keep] / n
        w = np.stack([1.0 - a - b, a, b], axis=1)  # (k, 3)
        out.append(np.einsum("kc,tcj->tkj", w, tri[level == n]).reshape(-1, 3))
    return np.concatenate(out)


@dataclass(frozen=True, eq=False)
class RegionStatic:
    """The eye-independent part of a region map: which voxels are mapped and
    occupied, for one grid and static scene. Build once and share it between
    the region maps of every human in the same room.

    ``base`` (N,): UNKNOWN or OCCUPIED per voxel; ``candidates`` (M,): flat
    indices of mapped, unoccupied voxels (the ones rays are cast to);
    ``centers`` (M, 3) their centres.
    """

    grid: VoxelGrid
    scene: StaticScene
    base: U8Array
    candidates: NDArray[np.int64]
    centers: FloatArray

    @classmethod
    def build(cls, grid: VoxelGrid, scene: StaticScene, occupied: bool = True) -> RegionStatic:
        n = grid.size
        centers = grid.centers()
        mapped = np.zeros(n, dtype=bool)
        occ = np.zeros(n, dtype=bool)
        if not scene.is_empty:
            lo, hi = scene.bounds
            mapped = np.all((centers >= lo) & (centers <= hi), axis=1)
            if occupied:
                pts = surface_points(scene.vertices, scene.faces, grid.resolution / 2)
                idx, inside = grid.index_of(pts)
                occ[idx[inside]] = True
                occ &= mapped
        base = np.full(n, RegionCode.UNKNOWN, dtype=np.uint8)
        base[occ] = RegionCode.OCCUPIED
        cand = np.flatnonzero(mapped & ~occ)
        return cls(grid, scene, base, cand, centers[cand])


class RegionMap:
    """The cached region map of one human (see the module docstring).

    ``update(eye, R_map_head)`` returns the map; call ``set_holograms`` when the
    holograms changed and ``set_scene`` when the static mesh was replaced.
    ``casts`` and ``turns`` count updates that cast rays and those that did not.
    """

    def __init__(
        self,
        grid: VoxelGrid,
        scene: StaticScene,
        fov: Fov = HOLOLENS1,
        params: RegionParams = RegionParams(),
        static: RegionStatic | None = None,
    ) -> None:
        self.grid = grid
        self.fov = fov
        self.params = params
        self.casts = 0
        self.turns = 0
        self._holograms: Sequence[VptHologram] = ()
        self._holo_sig: tuple[object, ...] = ()
        self._holo_dirty = False
        self.set_scene(scene, static)

    # ------------------------------------------------------------------ scene

    def set_scene(self, scene: StaticScene, static: RegionStatic | None = None) -> None:
        """Replace the static scene: the voxel classes and visibility are redone
        (``static``: its voxel classes, when already built for this grid)."""
        if static is None or static.scene is not scene or static.grid != self.grid:
            static = RegionStatic.build(self.grid, scene, self.params.occupied)
        self.scene = scene
        self.static = static
        self._static_base = static.base
        self._cand = static.candidates
        self._cand_centers = static.centers
        self._eye: FloatArray | None = None

    def set_holograms(self, holograms: Sequence[VptHologram]) -> None:
        """The holograms that may block voxels; only a change re-casts (their layer)."""
        sig = tuple(h.signature for h in holograms)
        if sig != self._holo_sig:
            self._holograms = tuple(holograms)
            self._holo_sig = sig
            self._holo_dirty = True

    def invalidate(self) -> None:
        """Force a full recast at the next update."""
        self._eye = None

    # ------------------------------------------------------------------ update

    def update(self, eye: ArrayLike, R_map_head: ArrayLike) -> Regions:
        e, R = check_eye(eye, R_map_head)
        cast = False
        if self._eye is None or float(np.linalg.norm(e - self._eye)) > self.params.move_threshold:
            self._cast_static(e)
            self._cast_holograms()
            cast = True
        elif self._holo_dirty:
            self._cast_holograms()
            cast = True
        if cast:
            self.casts += 1
        else:
            self.turns += 1
        codes = self._base.copy()
        codes[self._vis_idx[self.fov.contains_head(self._vis_dirs @ R.astype(np.float32))]] = RegionCode.FOCUS
        grid = codes.reshape(self.grid.shape)
        assert self._eye is not None
        return Regions(grid, floor_projection(grid), self._eye.copy(), cast)

    def _cast_static(self, eye: FloatArray) -> None:
        self._eye = eye
        d = (self._cand_centers - eye).astype(np.float32)
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        d /= np.where(length > 0.0, length, np.float32(1.0))[:, None]
        self._dirs, self._lengths = d, length
        if self.scene.is_empty or len(d) == 0:
            self._static_vis = np.zeros(len(d), dtype=bool)
        else:
            limits = length - np.float32(self.params.margin)
            self._static_vis = ~self.scene.caster.occluded_rays(eye.astype(np.float32), d, limits)

    def _cast_holograms(self) -> None:
        assert self._eye is not None
        vis = self._static_vis.copy()
        idx = np.flatnonzero(vis)
        if self._holograms and len(idx):
            rays = (self._dirs[idx], self._lengths[idx])
            blocked = holograms_block(
                self._eye, self._cand_centers[idx], self._holograms, self.params.margin, rays=rays
            )
            vis[idx] = ~blocked
        self._holo_dirty = False
        base = self._static_base.copy()
        base[self._cand] = np.where(vis, RegionCode.TRANSITION, RegionCode.BLOCKED)
        self._base = base
        self._vis_idx = self._cand[vis]
        self._vis_dirs = self._dirs[vis]


def full_regions(
    grid: VoxelGrid,
    scene: StaticScene,
    eye: ArrayLike,
    R_map_head: ArrayLike,
    holograms: Sequence[VptHologram] = (),
    fov: Fov = HOLOLENS1,
    params: RegionParams = RegionParams(),
) -> Regions:
    """A region map computed from scratch (no cache): the reference for the cached one."""
    rm = RegionMap(grid, scene, fov, params)
    rm.set_holograms(holograms)
    return rm.update(eye, R_map_head)


def room_grid(scene: StaticScene, resolution: float = 0.1) -> VoxelGrid:
    """A grid covering the static scene's bounds (one voxel when it is empty)."""
    if scene.is_empty:
        return VoxelGrid((0.0, 0.0, 0.0), resolution, (1, 1, 1))
    lo, hi = scene.bounds
    lo = np.floor(lo / resolution) * resolution
    return VoxelGrid.covering(lo, hi, resolution)
