"""The six holograms of the resource-collection game (paper section IV), as
simple coloured primitives.

Each model's frame has its origin at the bottom centre of the object (so a
hologram's pose z is the height of the surface it rests on), x forward, z up;
sizes are life-size in metres. The checked-in files under
``sarw_edge/data/models/<name>.glb`` are written from these meshes by
``tools/make_models.py``; load those bytes (``files.load_game_models``) so that
every device agrees on the hashes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

from sarw_edge.geometry import matrix_from_pose, quat_from_axis_angle

Color = tuple[int, int, int]

RED: Color = (200, 30, 25)
DARK_RED: Color = (170, 20, 30)
GREEN: Color = (60, 150, 50)
LIGHT_GREEN: Color = (140, 200, 90)
ORANGE: Color = (240, 120, 20)
BROWN: Color = (100, 60, 30)
BLUE: Color = (40, 110, 200)
WHITE: Color = (235, 235, 235)


def _paint(mesh: trimesh.Trimesh, color: Color) -> trimesh.Trimesh:
    visual: Any = mesh.visual
    visual.face_colors = np.array([*color, 255], dtype=np.uint8)
    return mesh


def _sphere(radius: float, color: Color, scale: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> trimesh.Trimesh:
    m = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    m.apply_scale(scale)
    return _paint(m, color)


def _cylinder(radius: float, height: float, color: Color, z0: float) -> trimesh.Trimesh:
    m = trimesh.creation.cylinder(radius=radius, height=height, sections=20)
    m.apply_translation((0.0, 0.0, z0 + height / 2.0))
    return _paint(m, color)


def _about_y(angle: float) -> NDArray[np.float64]:
    return matrix_from_pose((0.0, 0.0, 0.0), quat_from_axis_angle((0.0, 1.0, 0.0), angle))


def _on_floor(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    mesh: trimesh.Trimesh = trimesh.util.concatenate(parts)  # type: ignore[assignment]
    lo = mesh.bounds[0]
    mesh.apply_translation((0.0, 0.0, -lo[2]))
    return mesh


def tomato() -> trimesh.Trimesh:
    body = _sphere(0.045, RED, (1.0, 1.0, 0.8))
    stem = _cylinder(0.006, 0.012, GREEN, 0.034)
    return _on_floor([body, stem])


def roman_tomato() -> trimesh.Trimesh:
    body = _sphere(0.032, DARK_RED, (1.0, 1.0, 1.8))
    stem = _cylinder(0.005, 0.010, GREEN, 0.055)
    return _on_floor([body, stem])


def bottle() -> trimesh.Trimesh:
    body = _cylinder(0.035, 0.18, BLUE, 0.0)
    neck = _cylinder(0.014, 0.06, BLUE, 0.18)
    cap = _cylinder(0.016, 0.015, WHITE, 0.24)
    return _on_floor([body, neck, cap])


def cabbage() -> trimesh.Trimesh:
    head = _sphere(0.09, LIGHT_GREEN, (1.0, 1.0, 0.9))
    leaf = _sphere(0.095, GREEN, (1.0, 1.0, 0.45))
    leaf.apply_translation((0.0, 0.0, -0.035))
    return _on_floor([head, leaf])


def carrot() -> trimesh.Trimesh:
    root = trimesh.creation.cone(radius=0.022, height=0.16, sections=20)
    # lying along +x, tip forward
    root.apply_transform(_about_y(np.pi / 2))
    _paint(root, ORANGE)
    top = trimesh.creation.cone(radius=0.018, height=0.06, sections=12)
    top.apply_transform(_about_y(-np.pi / 2))
    _paint(top, GREEN)
    return _on_floor([root, top])


def apple() -> trimesh.Trimesh:
    body = _sphere(0.04, (190, 40, 35), (1.0, 1.0, 0.92))
    stem = _cylinder(0.003, 0.02, BROWN, 0.033)
    return _on_floor([body, stem])


#: name -> mesh builder, in the game's order (object 6, the cabbage, is the occluded one in the paper's run)
GAME_MESHES: dict[str, Callable[[], trimesh.Trimesh]] = {
    "tomato": tomato,
    "roman_tomato": roman_tomato,
    "bottle": bottle,
    "carrot": carrot,
    "apple": apple,
    "cabbage": cabbage,
}
