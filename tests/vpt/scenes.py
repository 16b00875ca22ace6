"""Small scenes with known answers for the VPT tests (meshes as arrays)."""

from __future__ import annotations

import numpy as np
import trimesh
from numpy.typing import NDArray

from sarw_edge.holograms.model import HologramModel, model_from_trimesh
from sarw_edge.vpt.raycast import Backend, make_caster
from sarw_edge.vpt.scene import StaticScene, VptHologram, make_hologram

Mesh = tuple[NDArray[np.float64], NDArray[np.int64]]

#: the table of the test room: top 1.6 x 0.8 m at 0.73..0.77 m, centred at (2, 0)
TABLE_CENTER = (2.0, 0.0)
TABLE_TOP_Z = 0.75


def box(size: tuple[float, float, float], center: tuple[float, float, float]) -> trimesh.Trimesh:
    m = trimesh.creation.box(size)
    m.apply_translation(center)
    return m


def join(*meshes: trimesh.Trimesh) -> Mesh:
    m = trimesh.util.concatenate(list(meshes))
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def room_parts(half: float = 3.0, height: float = 2.5) -> list[trimesh.Trimesh]:
    """Floor, ceiling and four walls of a (2 half) x (2 half) x height room
    centred on the origin, floor at z = 0."""
    t = 0.02
    s = 2 * half
    return [
        box((s, s, t), (0, 0, -t / 2)),
        box((s, s, t), (0, 0, height + t / 2)),
        box((t, s, height), (half + t / 2, 0, height / 2)),
        box((t, s, height), (-half - t / 2, 0, height / 2)),
        box((s, t, height), (0, half + t / 2, height / 2)),
        box((s, t, height), (0, -half - t / 2, height / 2)),
    ]


def table() -> trimesh.Trimesh:
    x, y = TABLE_CENTER
    return box((1.6, 0.8, 0.04), (x, y, TABLE_TOP_Z))


def room_with_table() -> Mesh:
    return join(*room_parts(), table())


def static(mesh: Mesh, backend: Backend | str = Backend.AUTO) -> StaticScene:
    return StaticScene.build(mesh[0], mesh[1], backend)


def sphere_model(radius: float = 0.1) -> HologramModel:
    return model_from_trimesh(trimesh.creation.icosphere(subdivisions=2, radius=radius), "ply")


def ball(
    hologram_id: str,
    at: tuple[float, float, float],
    radius: float = 0.1,
    backend: Backend | str = Backend.AUTO,
    n_samples: int = 64,
) -> VptHologram:
    """A ball hologram at ``at`` (identity rotation), samples on its surface."""
    m = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    rng = np.random.default_rng(7)
    d = rng.normal(size=(n_samples, 3))
    samples = radius * d / np.linalg.norm(d, axis=1, keepdims=True)
    return make_hologram(
        hologram_id, np.eye(3), at, np.zeros(3), radius, samples, make_caster(m.vertices, m.faces, backend)
    )


def block(
    hologram_id: str,
    at: tuple[float, float, float],
    size: tuple[float, float, float],
    backend: Backend | str = Backend.AUTO,
) -> VptHologram:
    """A box hologram (a virtual wall) at ``at``; samples at its vertices."""
    m = trimesh.creation.box(size)
    radius = float(np.linalg.norm(np.asarray(size)) / 2)
    return make_hologram(
        hologram_id,
        np.eye(3),
        at,
        np.zeros(3),
        radius,
        np.asarray(m.vertices),
        make_caster(m.vertices, m.faces, backend),
    )


def yaw_pitch(yaw: float, pitch: float = 0.0) -> NDArray[np.float64]:
    """R_map_head for a head turned by ``yaw`` (about z) then pitched down by ``pitch``."""
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    Ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
    return Rz @ Ry


def look_at(eye: tuple[float, float, float], target: tuple[float, float, float]) -> NDArray[np.float64]:
    d = np.asarray(target, dtype=np.float64) - np.asarray(eye, dtype=np.float64)
    yaw = float(np.arctan2(d[1], d[0]))
    pitch = float(np.arctan2(-d[2], np.hypot(d[0], d[1])))
    return yaw_pitch(yaw, pitch)
