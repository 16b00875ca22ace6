"""Shared perception (pure, paper III-B): holograms in a robot's clouds and images.

Frames: a robot's ``camera`` frame is the optical frame (z forward, x right,
y down; :mod:`sarw_edge.geometry.camera`); hologram states are poses in
``map``; ``T_cam_map = inv(T_map_base @ T_base_cam)``.

Quick reference::

    from sarw_edge import perception as pc
    placed, missing = pc.place_holograms(states, models_by_hash, T_cam_map, pc.SampleSpec(count=4096))
    aug = pc.augment_cloud(points, colors, placed)   # points/colors/labels/label_ids
    img = pc.project_holograms(placed, camera, rgb, depth_m)   # image, labels (h, w) u16, label_ids

Labels everywhere: 0 real (or no hologram), ``i`` for ``label_ids[i - 1]``.
"""

from __future__ import annotations

from sarw_edge.perception.cloud import REAL_COLOR, AugmentedCloud, augment_cloud
from sarw_edge.perception.image import AugmentedImage, SplatParams, project_holograms
from sarw_edge.perception.scene import PlacedHologram, SampleSpec, place_holograms

__all__ = [
    "REAL_COLOR",
    "AugmentedCloud",
    "AugmentedImage",
    "PlacedHologram",
    "SampleSpec",
    "SplatParams",
    "augment_cloud",
    "place_holograms",
    "project_holograms",
]
