"""Hologram models: a mesh loaded from bytes, named by its content hash.

A model lives in its own frame (``T_map_model`` is the hologram's pose), in
ROS axes (z up), metres, as stored in the file. Loading is pure: bytes and a
format in, a :class:`HologramModel` out (trimesh parses; nothing reads files
here: :func:`sarw_edge.data.models.read_model_file` reads a file).
"""

from __future__ import annotations

import hashlib
import io
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

from sarw_edge.errors import ModelError
from sarw_edge.holograms.sampling import SampleCloud, sample_surface
from sarw_edge.holograms.sphere import Sphere, minimal_sphere

FORMATS = ("glb", "obj", "ply", "stl")

#: colour of a model without colours (light grey)
DEFAULT_COLOR = (180, 180, 180)

#: default surface sampling density, samples per square metre (about 3.2 mm spacing)
DEFAULT_DENSITY = 100_000.0


@dataclass(frozen=True)
class ModelLimits:
    """What a model may hold; beyond these, loading raises :class:`ModelError`."""

    max_bytes: int = 32 * 1024 * 1024
    max_vertices: int = 200_000
    max_faces: int = 200_000
    max_extent: float = 20.0  # metres, largest side of the bounding box
    max_samples: int = 65_536
    min_samples: int = 64


DEFAULT_MODEL_LIMITS = ModelLimits()


def content_hash(data: bytes) -> str:
    """sha256 of ``data``, hex: the model's name on the wire."""
    return hashlib.sha256(data).hexdigest()


@dataclass(eq=False)
class HologramModel:
    """A loaded mesh with what the workspace needs of it.

    ``vertices`` (n, 3) float64 and ``faces`` (m, 3) int64 in the model frame;
    ``vertex_colors`` (n, 3) uint8; ``face_colors`` (m, 3) uint8 when the file
    coloured faces (then samples take their face's colour); ``sphere`` the
    minimal enclosing sphere; ``area`` the surface area (m^2).
    """

    model_hash: str
    format: str
    data: bytes
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    vertex_colors: NDArray[np.uint8]
    face_colors: NDArray[np.uint8] | None
    sphere: Sphere
    area: float
    name: str = ""
    limits: ModelLimits = DEFAULT_MODEL_LIMITS
    _samples: dict[tuple[str, float], SampleCloud] = field(default_factory=dict, repr=False)

    @property
    def size_bytes(self) -> int:
        return len(self.data)

    @property
    def bounds(self) -> NDArray[np.float64]:
        """(2, 3): min corner, max corner."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def samples(self, density: float | None = None, count: int | None = None) -> SampleCloud:
        """Area-weighted surface samples with colours, computed once per
        (density or count) and cached on the model. ``count`` wins over
        ``density`` (samples per m^2); the count is clipped to the limits.
        Deterministic: seeded by the content hash."""
        if count is not None:
            key = ("count", float(count))
            n = int(count)
        else:
            dens = DEFAULT_DENSITY if density is None else float(density)
            if not dens > 0.0:
                raise ModelError(f"density: expected > 0 samples per m^2, got {dens}", field="density")
            key = ("density", dens)
            n = round(self.area * dens)
        n = max(self.limits.min_samples, min(self.limits.max_samples, n))
        cached = self._samples.get(key)
        if cached is None:
            rng = np.random.default_rng(int(self.model_hash[:16], 16))
            cached = sample_surface(self.vertices, self.faces, self.vertex_colors, self.face_colors, n, rng)
            self._samples[key] = cached
        return cached


# --------------------------------------------------------------------------- loading


def _as_mesh(loaded: Any, fmt: str) -> trimesh.Trimesh:
    if isinstance(loaded, trimesh.Scene):
        geoms = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)]
        if not geoms:
            raise ModelError(f"model ({fmt}): the scene holds no triangle mesh", field="data")
        loaded = trimesh.util.concatenate(geoms)
    if not isinstance(loaded, trimesh.Trimesh):
        raise ModelError(f"model ({fmt}): expected a triangle mesh, got {type(loaded).__name__}", field="data")
    return loaded


def _colors(mesh: trimesh.Trimesh) -> tuple[NDArray[np.uint8], NDArray[np.uint8] | None]:
    n, m = len(mesh.vertices), len(mesh.faces)
    default_v = np.tile(np.array(DEFAULT_COLOR, dtype=np.uint8), (n, 1))
    visual: Any = mesh.visual
    kind = getattr(visual, "kind", None)
    try:
        if kind == "texture":
            visual = visual.to_color()
            kind = visual.kind
        if kind == "face":
            fc = np.asarray(visual.face_colors, dtype=np.uint8)[:, :3]
            vc = np.asarray(visual.vertex_colors, dtype=np.uint8)[:, :3]
            if fc.shape == (m, 3) and vc.shape == (n, 3):
                return np.ascontiguousarray(vc), np.ascontiguousarray(fc)
        if kind == "vertex":
            vc = np.asarray(visual.vertex_colors, dtype=np.uint8)[:, :3]
            if vc.shape == (n, 3):
                return np.ascontiguousarray(vc), None
    except (ValueError, AttributeError, IndexError, TypeError):  # a texture without an image, odd visuals
        pass
    return default_v, None


def _check_counts(n: int, m: int, limits: ModelLimits, fmt: str) -> None:
    if n > limits.max_vertices:
        raise ModelError(
            f"model ({fmt}) vertices: expected at most {limits.max_vertices}, got {n}",
            field="vertices",
            cause="model:size",
        )
    if m > limits.max_faces:
        raise ModelError(
            f"model ({fmt}) faces: expected at most {limits.max_faces}, got {m}", field="faces", cause="model:size"
        )
    if m == 0:
        raise ModelError(f"model ({fmt}) faces: expected at least one triangle, got 0", field="faces")


def load_model(data: bytes, fmt: str, name: str = "", limits: ModelLimits = DEFAULT_MODEL_LIMITS) -> HologramModel:
    """Parse model ``data`` (``fmt`` one of :data:`FORMATS`) into a :class:`HologramModel`.

    Raises :class:`ModelError` naming the field for an unknown format, bytes
    that do not parse, an empty mesh, or a mesh beyond ``limits``.
    """
    f = fmt.lower().lstrip(".")
    if f not in FORMATS:
        raise ModelError(f"format: expected one of {', '.join(FORMATS)}, got {fmt!r}", field="format")
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ModelError(f"data: expected bytes, got {type(data).__name__}", field="data")
    data = bytes(data)
    if len(data) > limits.max_bytes:
        raise ModelError(
            f"model data: expected at most {limits.max_bytes} bytes, got {len(data)}", field="data", cause="model:size"
        )
    if not data:
        raise ModelError("model data: expected bytes, got an empty payload", field="data")
    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=f, process=False)
    except ModelError:
        raise
    except Exception as err:  # trimesh raises many kinds; translate at the boundary
        raise ModelError(f"model ({f}): cannot parse: {type(err).__name__}: {err}", field="data") from err
    try:
        # a file that parses may still hold nonsense (faces past its vertices,
        # degenerate arrays) that trimesh or numpy trip over only here
        return _build(_as_mesh(loaded, f), data, f, name, limits)
    except ModelError:
        raise
    except Exception as err:
        raise ModelError(f"model ({f}): not a usable mesh: {type(err).__name__}: {err}", field="data") from err


def _build(mesh: trimesh.Trimesh, data: bytes, fmt: str, name: str, limits: ModelLimits) -> HologramModel:
    v = np.asarray(mesh.vertices, dtype=np.float64)
    fc = np.asarray(mesh.faces, dtype=np.int64)
    _check_counts(len(v), len(fc), limits, fmt)
    if not np.all(np.isfinite(v)):
        raise ModelError(f"model ({fmt}) vertices: expected finite values", field="vertices")
    if fc.min() < 0 or fc.max() >= len(v):
        raise ModelError(f"model ({fmt}) faces: index out of range 0..{len(v) - 1}", field="faces")
    extent = float(np.max(v.max(axis=0) - v.min(axis=0)))
    if extent > limits.max_extent:
        raise ModelError(
            f"model ({fmt}) extent: expected at most {limits.max_extent} m, got {extent:.3f} m",
            field="vertices",
            cause="model:size",
        )
    tri = v[fc]
    area = float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())
    if not area > 0.0:
        raise ModelError(f"model ({fmt}) faces: expected a surface of positive area, got {area}", field="faces")
    vcol, fcol = _colors(mesh)
    return HologramModel(
        model_hash=content_hash(data),
        format=fmt,
        data=data,
        vertices=v,
        faces=fc,
        vertex_colors=vcol,
        face_colors=fcol,
        sphere=minimal_sphere(_hull_points(v, fc)),
        area=area,
        name=name,
        limits=limits,
    )


def _hull_points(v: NDArray[np.float64], f: NDArray[np.int64]) -> NDArray[np.float64]:
    """The convex hull's vertices (same ball, fewer points); all vertices when
    the hull is degenerate (a flat model)."""
    used = v[np.unique(f)]
    try:
        from scipy.spatial import ConvexHull

        hull = ConvexHull(used)
        out: NDArray[np.float64] = used[hull.vertices]
        return out
    except Exception:  # QhullError for flat or tiny sets: the ball is the same without the hull
        return used


def export_mesh(mesh: trimesh.Trimesh, fmt: str = "glb") -> bytes:
    """The bytes of ``mesh`` in ``fmt`` (what a model file would hold)."""
    f = fmt.lower()
    if f not in FORMATS:
        raise ModelError(f"format: expected one of {', '.join(FORMATS)}, got {fmt!r}", field="format")
    out = mesh.export(file_type=f)
    return out.encode() if isinstance(out, str) else bytes(out)


def model_from_trimesh(
    mesh: trimesh.Trimesh, fmt: str = "glb", name: str = "", limits: ModelLimits = DEFAULT_MODEL_LIMITS
) -> HologramModel:
    """A model built from a ``trimesh.Trimesh`` directly (tests, the simulator).

    The mesh is exported to ``fmt`` and loaded back, so the model, its hash and
    its colours are exactly what a node that fetches the bytes will get.
    """
    return load_model(export_mesh(mesh, fmt), fmt, name, limits)
