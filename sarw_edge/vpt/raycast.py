"""Ray casting against a triangle mesh: one interface, two backends.

:class:`RayCaster` is what the VPT core needs from a mesh: the distance to the
first surface along rays, and whether segments are blocked. Two backends
implement it:

* :class:`EmbreeCaster` — Intel Embree 4 through ``embreex`` (the library
  ``trimesh.ray.ray_pyembree`` wraps); built once per mesh, float32 inside.
  The fast path: about 10 M short occlusion rays per second on one core.
* :class:`NumpyCaster` — pure numpy Möller–Trumbore under a two-level box
  hierarchy (triangles sorted along a Morton curve, clusters of 4, groups of
  16 clusters). Exact in float64; about 50 k occlusion rays per second
  against a 11 k-face room on one core, so meshes are decimated to 20 k faces
  for it and its region maps want coarse voxels (0.2 m).

:func:`make_caster` picks Embree when ``embreex`` imports, numpy otherwise.
Coordinates are whatever frame the mesh is in; directions are unit vectors,
distances in the mesh's units (metres).
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import GeometryError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class Backend(StrEnum):
    AUTO = "auto"
    EMBREE = "embree"
    NUMPY = "numpy"


class RayCaster(Protocol):
    """What the VPT core asks of a mesh."""

    @property
    def face_count(self) -> int: ...

    def first_hit_distance(self, origins: ArrayLike, directions: ArrayLike) -> FloatArray:
        """``origins`` (n, 3) or (3,), ``directions`` (n, 3) unit -> (n,) distance
        to the first surface hit, ``inf`` where none."""
        ...

    def occluded(self, origins: ArrayLike, targets: ArrayLike, margin: float = 0.0) -> BoolArray:
        """``origins`` (n, 3) or (3,), ``targets`` (n, 3) -> (n,) whether a surface
        lies on the segment, closer to the origin than ``|target - origin| - margin``."""
        ...

    def occluded_rays(self, origins: ArrayLike, directions: ArrayLike, limits: ArrayLike) -> BoolArray:
        """``directions`` (n, 3) unit, ``limits`` (n,) -> (n,) whether a surface lies
        along each ray closer than its limit (rays with ``limit <= 0`` are free).
        For callers that already hold the directions (the region map)."""
        ...


def embree_available() -> bool:
    """Whether ``embreex`` imports (checked once)."""
    global _EMBREE
    if _EMBREE is None:
        try:
            import embreex  # noqa: F401
        except ImportError:
            _EMBREE = False
        else:
            _EMBREE = True
    return _EMBREE


_EMBREE: bool | None = None


def check_mesh(vertices: ArrayLike, faces: ArrayLike) -> tuple[FloatArray, NDArray[np.int64]]:
    """``vertices`` (V, 3) float, ``faces`` (F, 3) int in range -> float64, int64."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3) if np.size(vertices) else np.zeros((0, 3))
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3) if np.size(faces) else np.zeros((0, 3), np.int64)
    if not np.all(np.isfinite(v)):
        raise GeometryError("mesh vertices: expected finite values, got nan or inf", field="vertices")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise GeometryError(f"mesh faces: expected indices in [0, {len(v)}), got [{f.min()}, {f.max()}]", field="faces")
    return v, f


def make_caster(vertices: ArrayLike, faces: ArrayLike, backend: Backend | str = Backend.AUTO) -> RayCaster:
    """A caster for the mesh ``vertices`` (V, 3), ``faces`` (F, 3)."""
    b = Backend(backend)
    if b is Backend.AUTO:
        b = Backend.EMBREE if embree_available() else Backend.NUMPY
    if b is Backend.EMBREE:
        return EmbreeCaster(vertices, faces)
    return NumpyCaster(vertices, faces)


def _rays(origins: ArrayLike, other: ArrayLike) -> tuple[FloatArray, FloatArray]:
    b = np.asarray(other, dtype=np.float64).reshape(-1, 3)
    a = np.broadcast_to(np.asarray(origins, dtype=np.float64), b.shape)
    return a, b


def _segments(origins: ArrayLike, targets: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """-> origins (n, 3), unit directions (n, 3), lengths (n,)."""
    o, t = _rays(origins, targets)
    d = t - o
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    safe = np.where(length > 0.0, length, 1.0)
    return o, d / safe[:, None], length


# --------------------------------------------------------------------------- embree


class EmbreeCaster:
    """Embree 4 scene of one mesh (built in the constructor, never rebuilt)."""

    def __init__(self, vertices: ArrayLike, faces: ArrayLike) -> None:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        v, f = check_mesh(vertices, faces)
        self._n = len(f)
        self._scene: Any = None
        if self._n:
            self._scene = rtcore_scene.EmbreeScene()
            TriangleMesh(scene=self._scene, vertices=v.astype(np.float32), indices=f.astype(np.int32))

    @property
    def face_count(self) -> int:
        return self._n

    def first_hit_distance(self, origins: ArrayLike, directions: ArrayLike) -> FloatArray:
        o, d = _rays(origins, directions)
        if self._scene is None or len(o) == 0:
            return np.full(len(o), np.inf)
        t = self._scene.run(
            np.ascontiguousarray(o, dtype=np.float32), np.ascontiguousarray(d, dtype=np.float32), query="DISTANCE"
        )
        out = np.asarray(t, dtype=np.float64)
        out[out >= 1e36] = np.inf  # embreex reports a miss as tfar = float32(1e37)
        return out

    def occluded(self, origins: ArrayLike, targets: ArrayLike, margin: float = 0.0) -> BoolArray:
        # float32 throughout: what Embree takes, and half the memory traffic
        t = np.asarray(targets, dtype=np.float32).reshape(-1, 3)
        o = np.broadcast_to(np.asarray(origins, dtype=np.float32), t.shape)
        d = t - o
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        d /= np.where(length > 0.0, length, np.float32(1.0))[:, None]
        return self.occluded_rays(o, d, length - np.float32(margin))

    def occluded_rays(self, origins: ArrayLike, directions: ArrayLike, limits: ArrayLike) -> BoolArray:
        d = np.asarray(directions, dtype=np.float32).reshape(-1, 3)
        o = np.asarray(origins, dtype=np.float32)
        limit = np.asarray(limits, dtype=np.float32).reshape(-1)
        out = np.zeros(len(d), dtype=bool)
        live = limit > 0.0
        if self._scene is None or not live.any():
            return out
        if o.ndim == 1:
            o = np.broadcast_to(o, d.shape)
        if not live.all():
            o, d, limit = o[live], d[live], limit[live]
        r = self._scene.run(
            np.ascontiguousarray(o), np.ascontiguousarray(d), dists=np.ascontiguousarray(limit), query="OCCLUDED"
        )
        # embreex answers the hit geometry's id (0) when blocked, -1 when free
        out[live] = np.asarray(r) >= 0
        return out


# --------------------------------------------------------------------------- numpy


def _morton(cells: NDArray[np.int64]) -> NDArray[np.int64]:
    """Interleave the bits of (n, 3) cell indices in [0, 1024) -> (n,) codes."""
    code = np.zeros(len(cells), dtype=np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    return code


def _slab(o: FloatArray, inv: FloatArray, lo: FloatArray, hi: FloatArray, tmax: FloatArray) -> BoolArray:
    """Ray-box test, axis by axis (no (..., 3) temporaries): ``o``, ``inv``
    (..., 3) broadcast against boxes ``lo``, ``hi`` (..., 3); ``tmax`` (...)."""
    near = (lo[..., 0] - o[..., 0]) * inv[..., 0]
    far = (hi[..., 0] - o[..., 0]) * inv[..., 0]
    near, far = np.minimum(near, far), np.maximum(near, far)
    for a in (1, 2):
        t0 = (lo[..., a] - o[..., a]) * inv[..., a]
        t1 = (hi[..., a] - o[..., a]) * inv[..., a]
        np.maximum(near, np.minimum(t0, t1), out=near)
        np.minimum(far, np.maximum(t0, t1), out=far)
    out: BoolArray = (near <= far) & (far >= 0.0) & (near <= tmax)
    return out


class NumpyCaster:
    """Pure numpy ray casting over a two-level box hierarchy.

    Triangles are sorted along a Morton curve and cut into clusters of
    ``leaf``; clusters into groups of ``group``, each level with its
    axis-aligned boxes. Rays are tested against every group box, then against
    the cluster boxes of the groups they enter, then (Möller–Trumbore) against
    the triangles of the clusters they enter. Exact in float64.

    ``budget`` bounds the size of the temporary (rays x groups) arrays.
    """

    def __init__(
        self, vertices: ArrayLike, faces: ArrayLike, leaf: int = 4, group: int = 16, budget: int = 2_000_000
    ) -> None:
        v, f = check_mesh(vertices, faces)
        self._n = len(f)
        self._budget = budget
        self.leaf = leaf
        self.group = group
        tri = v[f]  # (F, 3, 3)
        if self._n:
            cent = tri.mean(axis=1)
            lo, hi = cent.min(axis=0), cent.max(axis=0)
            cells = ((cent - lo) / np.maximum(hi - lo, 1e-12) * 1023).astype(np.int64)
            tri = tri[np.argsort(_morton(cells), kind="stable")]
        n_clusters = -(-self._n // leaf)
        n_groups = -(-n_clusters // group)
        pad = n_groups * group * leaf - self._n
        if pad and self._n:
            # degenerate padding triangles (zero edges, never hit) on the last
            # vertex: they stay inside the last real box
            tri = np.concatenate([tri, np.repeat(tri[-1:, -1:, :], 3, axis=1).repeat(pad, axis=0)])
        tri = tri.reshape(n_groups * group, leaf, 3, 3)
        self._v0 = tri[:, :, 0, :]
        self._e1 = tri[:, :, 1, :] - self._v0
        self._e2 = tri[:, :, 2, :] - self._v0
        lo_c = tri.min(axis=(1, 2)) if n_groups else np.zeros((0, 3))
        hi_c = tri.max(axis=(1, 2)) if n_groups else np.zeros((0, 3))
        self._lo = lo_c.reshape(n_groups, group, 3)
        self._hi = hi_c.reshape(n_groups, group, 3)
        self._glo = self._lo.min(axis=1) if n_groups else np.zeros((0, 3))
        self._ghi = self._hi.max(axis=1) if n_groups else np.zeros((0, 3))

    @property
    def face_count(self) -> int:
        return self._n

    def first_hit_distance(self, origins: ArrayLike, directions: ArrayLike) -> FloatArray:
        o, d = _rays(origins, directions)
        return self._cast(o, d, np.full(len(o), np.inf))

    def occluded(self, origins: ArrayLike, targets: ArrayLike, margin: float = 0.0) -> BoolArray:
        o, d, length = _segments(origins, targets)
        return self.occluded_rays(o, d, length - margin)

    def occluded_rays(self, origins: ArrayLike, directions: ArrayLike, limits: ArrayLike) -> BoolArray:
        o, d = _rays(origins, directions)
        limit = np.asarray(limits, dtype=np.float64).reshape(-1)
        live = limit > 0.0
        out = np.zeros(len(o), dtype=bool)
        if live.any():
            t = self._cast(o[live], d[live], limit[live])
            out[live] = np.isfinite(t)
        return out

    def _cast(self, o: FloatArray, d: FloatArray, tmax: FloatArray) -> FloatArray:
        """First hit in (0, tmax) per ray; ``inf`` where none."""
        n = len(o)
        out = np.full(n, np.inf)
        n_groups = len(self._glo)
        if n == 0 or n_groups == 0:
            return out
        chunk = max(1, self._budget // n_groups)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for s in range(0, n, chunk):
                out[s : s + chunk] = self._cast_chunk(o[s : s + chunk], d[s : s + chunk], tmax[s : s + chunk])
        return out

    def _cast_chunk(self, o: FloatArray, d: FloatArray, tmax: FloatArray) -> FloatArray:
        out = np.full(len(o), np.inf)
        inv = 1.0 / np.where(d == 0.0, 1e-300, d)
        # level 1: rays x group boxes
        r1, g1 = np.nonzero(_slab(o[:, None, :], inv[:, None, :], self._glo[None], self._ghi[None], tmax[:, None]))
        if len(r1) == 0:
            return out
        # level 0: (ray, group) pairs x the group's cluster boxes
        m0 = _slab(o[r1][:, None, :], inv[r1][:, None, :], self._lo[g1], self._hi[g1], tmax[r1][:, None])
        p, k = np.nonzero(m0)
        if len(p) == 0:
            return out
        ray_i = r1[p]  # sorted: nonzero is row-major and r1 is sorted
        clu_i = g1[p] * self.group + k
        # Möller–Trumbore, pairs (P,) x leaf triangles
        dd = d[ray_i][:, None, :]
        e1, e2 = self._e1[clu_i], self._e2[clu_i]
        pv = np.cross(dd, e2)
        det = np.einsum("pkj,pkj->pk", e1, pv)
        ok = np.abs(det) > 1e-12
        inv_det = 1.0 / np.where(ok, det, 1.0)
        sv = o[ray_i][:, None, :] - self._v0[clu_i]
        u = np.einsum("pkj,pkj->pk", sv, pv) * inv_det
        q = np.cross(sv, e1)
        v = np.einsum("pkj,pkj->pk", dd, q) * inv_det
        t = np.einsum("pkj,pkj->pk", e2, q) * inv_det
        hit = ok & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t > 1e-9) & (t < tmax[ray_i][:, None])
        tmin = np.where(hit, t, np.inf).min(axis=1)
        starts = np.flatnonzero(np.r_[True, ray_i[1:] != ray_i[:-1]])
        out[ray_i[starts]] = np.minimum.reduceat(tmin, starts)
        return out
