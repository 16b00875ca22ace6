"""Visual perspective taking (pure core; paper section III-C).

What a human can see of the workspace, inferred from the eye's pose in
``map``, the real surfaces (the headset's spatial-mapping mesh) and the
holograms. Two levels:

* **object level** (:mod:`~sarw_edge.vpt.objects`): per hologram, the angles
  from the facing direction to its centre and to its circumscribed sphere,
  ``cost = angle_sphere / pi`` in [0, 1], the visible fraction of its surface
  samples, ``occluded`` (visible fraction under a threshold, default 0.5) and
  ``in_fov``;
* **scene level** (:mod:`~sarw_edge.vpt.regions`): a voxel grid of
  FOCUS / TRANSITION / BLOCKED / UNKNOWN / OCCUPIED and its floor
  projection, cached so a head turn casts no rays.

Rays go through one :class:`~sarw_edge.vpt.raycast.RayCaster` interface with
an Embree backend (``embreex``) and a pure numpy one. The static scene (one
caster for the spatial mesh) is kept apart from the holograms (one caster per
model, rays moved into the model frame), so a moving hologram rebuilds
nothing.

Use (everything in ``map``; ``R_map_head`` (3, 3) has the facing direction as
its first column)::

    from sarw_edge.vpt import (StaticScene, make_hologram, object_vpt, RegionMap,
                               RegionStatic, room_grid, HOLOLENS1, make_caster)

    scene = StaticScene.build(room_vertices, room_faces)        # backend="auto"
    cup = make_hologram("cup", R_map_model, t_map_model, sphere_center_model,
                        sphere_radius, samples_model,           # (m, 3) model frame
                        make_caster(model_vertices, model_faces))
    objs = object_vpt(scene, eye, R_map_head, [cup], HOLOLENS1)  # list[VptObject]

    regions = RegionMap(room_grid(scene, 0.1), scene, HOLOLENS1)
    regions.set_holograms([cup])                # only a change recasts (holograms)
    r = regions.update(eye, R_map_head)         # r.grid (nx, ny, nz), r.floor (nx, ny)
    # several humans in one room: build the eye-independent part once
    static = RegionStatic.build(grid, scene)
    maps = {h: RegionMap(grid, scene, HOLOLENS1, static=static) for h in humans}

Backends: ``make_caster(v, f, "embree" | "numpy" | "auto")``; a caster answers
``first_hit_distance(origins, dirs)``, ``occluded(origins, targets, margin)``
and ``occluded_rays(origins, dirs, limits)``. Any object with those methods
(a :class:`~sarw_edge.vpt.raycast.RayCaster`) can stand in for either.

From the hologram table: :func:`~sarw_edge.vpt.models.hologram_from_state`
(a HologramState and its loaded HologramModel, with a
:class:`~sarw_edge.vpt.models.CasterCache`). Worker assignment for the
``vpt-worker`` node: :mod:`~sarw_edge.vpt.assign`.
"""

from __future__ import annotations

from sarw_edge.vpt.assign import WorkerSet, owner
from sarw_edge.vpt.fov import FOVS, HOLOLENS1, HOLOLENS2, Fov, Headset, fov_of
from sarw_edge.vpt.models import CasterCache, hologram_from_state
from sarw_edge.vpt.objects import ObjectParams, angles, object_vpt
from sarw_edge.vpt.raycast import Backend, EmbreeCaster, NumpyCaster, RayCaster, embree_available, make_caster
from sarw_edge.vpt.regions import (
    RegionMap,
    RegionParams,
    Regions,
    RegionStatic,
    VoxelGrid,
    floor_projection,
    full_regions,
    room_grid,
)
from sarw_edge.vpt.scene import StaticScene, VptHologram, decimate, holograms_block, make_hologram

__all__ = [
    "FOVS",
    "HOLOLENS1",
    "HOLOLENS2",
    "Backend",
    "CasterCache",
    "EmbreeCaster",
    "Fov",
    "Headset",
    "NumpyCaster",
    "ObjectParams",
    "RayCaster",
    "RegionMap",
    "RegionParams",
    "RegionStatic",
    "Regions",
    "StaticScene",
    "VoxelGrid",
    "VptHologram",
    "WorkerSet",
    "angles",
    "decimate",
    "embree_available",
    "floor_projection",
    "fov_of",
    "full_regions",
    "hologram_from_state",
    "holograms_block",
    "make_caster",
    "make_hologram",
    "object_vpt",
    "owner",
    "room_grid",
]
