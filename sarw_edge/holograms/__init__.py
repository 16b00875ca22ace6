"""Hologram models (pure): meshes loaded from bytes, named by content hash,
with their minimal enclosing sphere and cached coloured surface samples.

Quick reference::

    from sarw_edge import holograms as h
    model = h.load_model(data, "glb")            # bytes + format (glb, obj, ply, stl)
    model.model_hash                             # sha256 hex of the bytes: the name on the wire
    model.sphere.center, model.sphere.radius     # minimal enclosing sphere, model frame
    cloud = model.samples(density=1e5)           # or count=4096; cached on the model
    cloud.points (k, 3) f32, cloud.colors (k, 3) u8, cloud.normals, cloud.spacing

    model = h.model_from_trimesh(trimesh_mesh)   # tests, the simulator (exported to GLB and reloaded)
    cache = h.ModelCache(); cache.load_blob(model_blob)   # keyed by hash, checks the hash

    h.GAME_MESHES                                # the game's six meshes: name -> builder
    from sarw_edge.data.models import load_game_models, game_model_bytes   # checked-in GLBs
    h.minimal_sphere(points)                     # any (n, 3) points

A model's frame: origin as stored (the game models: bottom centre), ROS axes
(z up), metres. Errors: :class:`~sarw_edge.errors.ModelError` naming the field
(bad format, unparsable bytes, beyond :class:`ModelLimits`).
"""

from __future__ import annotations

from sarw_edge.holograms.cache import ModelCache
from sarw_edge.holograms.game import GAME_MESHES
from sarw_edge.holograms.model import (
    DEFAULT_DENSITY,
    DEFAULT_MODEL_LIMITS,
    FORMATS,
    HologramModel,
    ModelLimits,
    content_hash,
    export_mesh,
    load_model,
    model_from_trimesh,
)
from sarw_edge.holograms.sampling import SampleCloud, sample_surface
from sarw_edge.holograms.sphere import Sphere, minimal_sphere

__all__ = [
    "DEFAULT_DENSITY",
    "DEFAULT_MODEL_LIMITS",
    "FORMATS",
    "GAME_MESHES",
    "HologramModel",
    "ModelCache",
    "ModelLimits",
    "SampleCloud",
    "Sphere",
    "content_hash",
    "export_mesh",
    "load_model",
    "minimal_sphere",
    "model_from_trimesh",
    "sample_surface",
]
