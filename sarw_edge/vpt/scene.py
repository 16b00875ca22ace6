"""The scene a human looks into: the static real surfaces and the holograms.

The two are kept apart on purpose. The **static scene** (the headset's
spatial-mapping mesh, in ``map``, decimated to ``max_faces``) has one ray
caster, built once when the mesh changes. Each **hologram** is tested on its
own: segments are first tested against its circumscribed sphere (vectorised
over all holograms), and only the segments that cross a sphere are cast
against the hologram's mesh — in the *model* frame, with the caster of its
model (built once per model, shared by every hologram showing it). A moving
hologram changes only the rigid transform applied to the rays, so carrying
one never rebuilds anything.

Shapes: points and directions are (n, 3) float in ``map`` unless said;
``R_map_model`` (3, 3) and ``t_map_model`` (3,) map model points to ``map``
(``p_map = p_model @ R.T + t``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import GeometryError
from sarw_edge.vpt.raycast import Backend, BoolArray, FloatArray, RayCaster, check_mesh, make_caster

#: default bound on the static mesh's faces per backend
MAX_FACES = {Backend.EMBREE: 400_000, Backend.NUMPY: 20_000}


# --------------------------------------------------------------------------- decimation


def decimate(vertices: ArrayLike, faces: ArrayLike, max_faces: int) -> tuple[FloatArray, NDArray[np.int64]]:
    """Vertex-clustering decimation to at most ``max_faces`` faces.

    Vertices are merged per cubic cell (their mean), degenerate and duplicate
    faces dropped; the cell grows by 1.4x until the bound holds. Coarse but
    shape-preserving at the cell size, deterministic and pure numpy (a spatial
    map only needs to stop rays where its surfaces are, to within a cell).
    """
    v, f = check_mesh(vertices, faces)
    if len(f) <= max_faces:
        return v, f
    if max_faces < 1:
        raise GeometryError(f"max_faces: expected >= 1, got {max_faces}", field="max_faces")
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    cell = max(math.sqrt(2.0 * area / max_faces), 1e-6)
    for _ in range(64):
        nv, nf = _cluster(v, f, cell)
        if len(nf) <= max_faces:
            return nv, nf
        cell *= 1.4
    raise GeometryError(f"decimate: could not reach {max_faces} faces", field="max_faces")


def _cluster(v: FloatArray, f: NDArray[np.int64], cell: float) -> tuple[FloatArray, NDArray[np.int64]]:
    cells = np.floor(v / cell).astype(np.int64)
    _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    nv = np.zeros((len(counts), 3))
    np.add.at(nv, inverse, v)
    nv /= counts[:, None]
    nf = inverse[f]
    keep = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
    nf = nf[keep]
    if len(nf):
        _, first = np.unique(np.sort(nf, axis=1), axis=0, return_index=True)
        nf = nf[np.sort(first)]
    return nv, nf


# --------------------------------------------------------------------------- static scene


@dataclass(frozen=True, eq=False)
class StaticScene:
    """The real surfaces in ``map``: a (decimated) mesh and its caster.

    Build with :meth:`build`; ``bounds`` is the mesh's axis-aligned box
    ((2, 3): min, max), the *mapped space* of the region map. An empty scene
    (no mesh yet) blocks nothing and maps nothing.
    """

    vertices: FloatArray
    faces: NDArray[np.int64]
    caster: RayCaster
    source_faces: int = 0

    @classmethod
    def build(
        cls,
        vertices: ArrayLike,
        faces: ArrayLike,
        backend: Backend | str = Backend.AUTO,
        max_faces: int | None = None,
    ) -> StaticScene:
        v, f = check_mesh(vertices, faces)
        b = Backend(backend)
        bound = max_faces if max_faces is not None else MAX_FACES[_resolved(b)]
        dv, df = decimate(v, f, bound)
        caster = make_caster(dv, df, b)
        return cls(dv, df, caster, len(f))

    @classmethod
    def empty(cls, backend: Backend | str = Backend.AUTO) -> StaticScene:
        return cls.build(np.zeros((0, 3)), np.zeros((0, 3), np.int64), backend)

    @property
    def is_empty(self) -> bool:
        return len(self.faces) == 0

    @cached_property
    def bounds(self) -> FloatArray:
        if self.is_empty:
            return np.zeros((2, 3))
        used = self.vertices[np.unique(self.faces)]
        return np.stack([used.min(axis=0), used.max(axis=0)])


def _resolved(b: Backend) -> Backend:
    from sarw_edge.vpt.raycast import embree_available

    if b is Backend.AUTO:
        return Backend.EMBREE if embree_available() else Backend.NUMPY
    return b


# --------------------------------------------------------------------------- holograms


@dataclass(frozen=True, eq=False)
class VptHologram:
    """One hologram as VPT sees it.

    ``center_model`` (3,) and ``radius``: its circumscribed sphere in the model
    frame. ``samples_model`` (m, 3): surface samples in the model frame (the
    targets of visibility rays). ``caster``: ray caster of the model mesh in
    the model frame, or ``None`` to let the sphere stand for the mesh.
    """

    hologram_id: str
    R_map_model: FloatArray
    t_map_model: FloatArray
    center_model: FloatArray
    radius: float
    samples_model: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    caster: RayCaster | None = None

    @cached_property
    def center(self) -> FloatArray:
        """(3,) sphere centre in ``map``."""
        return np.asarray(self.center_model @ self.R_map_model.T + self.t_map_model, dtype=np.float64)

    def samples(self, limit: int | None = None) -> FloatArray:
        """(k, 3) surface samples in ``map`` (an even stride of at most
        ``limit``); the centre alone when the model has none."""
        s = self.samples_model
        if len(s) == 0:
            return self.center[None, :]
        if limit is not None and len(s) > limit:
            s = s[np.linspace(0, len(s) - 1, limit).astype(np.int64)]
        return np.asarray(s @ self.R_map_model.T + self.t_map_model, dtype=np.float64)

    def to_model(self, points: FloatArray) -> FloatArray:
        """(n, 3) ``map`` points -> the model frame."""
        return np.asarray((points - self.t_map_model) @ self.R_map_model, dtype=np.float64)

    @property
    def signature(self) -> tuple[object, ...]:
        """What changes when the hologram moves or changes model."""
        return (self.hologram_id, self.R_map_model.tobytes(), self.t_map_model.tobytes(), id(self.caster), self.radius)


def make_hologram(
    hologram_id: str,
    R_map_model: ArrayLike,
    t_map_model: ArrayLike,
    center_model: ArrayLike,
    radius: float,
    samples_model: ArrayLike | None = None,
    caster: RayCaster | None = None,
) -> VptHologram:
    """Build a :class:`VptHologram` from plain arrays, checking shapes."""
    R = np.asarray(R_map_model, dtype=np.float64)
    t = np.asarray(t_map_model, dtype=np.float64).reshape(-1)
    c = np.asarray(center_model, dtype=np.float64).reshape(-1)
    if R.shape != (3, 3) or t.shape != (3,) or c.shape != (3,):
        raise GeometryError(
            f"hologram {hologram_id!r}: expected R (3, 3), t (3,), centre (3,), got {R.shape}, {t.shape}, {c.shape}",
            field="pose",
        )
    s = np.zeros((0, 3)) if samples_model is None else np.asarray(samples_model, dtype=np.float64).reshape(-1, 3)
    if not (radius >= 0.0 and math.isfinite(radius)):
        raise GeometryError(f"hologram {hologram_id!r}: expected radius >= 0, got {radius!r}", field="radius")
    return VptHologram(hologram_id, R, t, c, float(radius), s, caster)


def sphere_crossings(
    eye: FloatArray, dirs: FloatArray, lengths: FloatArray, centers: FloatArray, radii: FloatArray
) -> BoolArray:
    """Which segments ``eye + s * dirs[i]``, ``0 <= s <= lengths[i]``, cross which
    balls -> (n, H) bool. ``dirs`` (n, 3) unit, ``centers`` (H, 3), ``radii`` (H,)."""
    w = centers - eye  # (H, 3)
    along = dirs @ w.T  # (n, H)
    w2 = np.einsum("ij,ij->i", w, w)
    r2 = radii * radii
    perp2 = w2[None, :] - along * along
    half = np.sqrt(np.maximum(r2[None, :] - perp2, 0.0))
    out: BoolArray = (perp2 <= r2[None, :]) & (along + half >= 0.0) & (along - half <= lengths[:, None])
    return out


def holograms_block(
    eye: ArrayLike,
    targets: ArrayLike,
    holograms: Sequence[VptHologram],
    margin: float = 0.0,
    owner: NDArray[np.int64] | None = None,
    rays: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None,
) -> BoolArray:
    """Whether a hologram lies on each segment from ``eye`` (3,) to ``targets``
    (n, 3) -> (n,) bool. ``owner[i]`` (index into ``holograms``, or -1) names a
    hologram that target ``i`` is on, which does not block it. ``rays``: the
    unit float32 directions (n, 3) and lengths (n,) from the eye to the
    targets, when the caller has them.

    A cheap float32 cone test (direction within the sphere's angular radius,
    segment long enough to reach it) picks the candidates of each hologram;
    only those are tested exactly (against the mesh, or the sphere when the
    hologram has no caster)."""
    e = np.asarray(eye, dtype=np.float64).reshape(3)
    tg = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(len(tg), dtype=bool)
    if not holograms or len(tg) == 0:
        return out
    dirs: NDArray[np.float32]
    length: NDArray[np.float32]
    if rays is None:
        d = (tg - e).astype(np.float32)
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        dirs = (d / np.where(length > 0.0, length, np.float32(1.0))[:, None]).astype(np.float32, copy=False)
    else:
        dirs, length = rays
    centers = np.stack([h.center for h in holograms])
    radii = np.array([h.radius for h in holograms])
    w = centers - e
    wn = np.linalg.norm(w, axis=1)
    inside = wn <= radii
    unit = w / np.where(wn > 0.0, wn, 1.0)[:, None]
    # cos of the angular radius, slightly loosened for float32
    cos_half = np.where(inside, -2.0, np.sqrt(np.maximum(1.0 - (radii / np.where(inside, 1.0, wn)) ** 2, 0.0)) - 1e-5)
    reach = np.maximum(wn - radii, 0.0) + margin
    coarse = (dirs @ unit.T.astype(np.float32) >= cos_half.astype(np.float32)[None, :]) & (
        length[:, None] >= reach.astype(np.float32)[None, :]
    )
    if owner is not None:
        coarse[np.arange(len(tg)), np.where(owner >= 0, owner, 0)] &= owner < 0
    for j in np.flatnonzero(coarse.any(axis=0)):
        h = holograms[int(j)]
        idx = np.flatnonzero(coarse[:, j] & ~out)
        if len(idx) == 0:
            continue
        if h.caster is None:
            di = dirs[idx].astype(np.float64)
            li = length[idx].astype(np.float64) - margin
            out[idx] = sphere_crossings(e, di, li, centers[j : j + 1], radii[j : j + 1])[:, 0]
            continue
        out[idx] = h.caster.occluded(h.to_model(e[None, :])[0], h.to_model(tg[idx]), margin)
    return out
