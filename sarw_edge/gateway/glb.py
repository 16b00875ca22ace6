"""A stored model's bytes as GLB, for ``GET /models/<hash>.glb``.

A GLB model is served as stored (byte for byte); an OBJ, PLY or STL one is
loaded (:func:`~sarw_edge.holograms.model.load_model`, within its limits)
and written as GLB with its colours. Either way the geometry is the stored
model's, in its own frame and axes (ROS: x forward, y left, z up; metres).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import trimesh

from sarw_edge.errors import ModelError
from sarw_edge.holograms.model import content_hash, export_mesh, load_model


def as_glb(model_hash: str, fmt: str, data: bytes) -> bytes:
    """The GLB bytes of a stored model; :class:`ModelError` when its bytes do
    not hash to ``model_hash`` or do not load."""
    if content_hash(data) != model_hash:
        raise ModelError(f"the stored bytes hash to {content_hash(data)}, not {model_hash}", field="data")
    if fmt.lower().lstrip(".") == "glb":
        return data
    m = load_model(data, fmt, name=model_hash[:12])
    mesh = trimesh.Trimesh(vertices=m.vertices, faces=m.faces, process=False)
    visual: Any = mesh.visual
    alpha = np.full((1,), 255, dtype=np.uint8)
    if m.face_colors is not None:
        visual.face_colors = np.hstack([m.face_colors, np.tile(alpha, (len(m.face_colors), 1))])
    else:
        visual.vertex_colors = np.hstack([m.vertex_colors, np.tile(alpha, (len(m.vertex_colors), 1))])
    return export_mesh(mesh, "glb")


#: the room's colour in the app (RGBA): light grey, a little see-through
ROOM_RGBA = (200, 200, 205, 140)


def room_glb(vertices: np.ndarray[Any, Any], faces: np.ndarray[Any, Any]) -> bytes:
    """A room's mesh (in ``map``, ROS axes) as GLB, one colour; empty bytes
    for a room without triangles (a map_server map)."""
    if len(faces) == 0:
        return b""
    mesh = trimesh.Trimesh(vertices=np.asarray(vertices, np.float64), faces=np.asarray(faces, np.int64), process=False)
    visual: Any = mesh.visual
    visual.face_colors = np.tile(np.asarray(ROOM_RGBA, dtype=np.uint8), (len(mesh.faces), 1))
    return export_mesh(mesh, "glb")
