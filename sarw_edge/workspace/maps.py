"""Map sources: what a robot plans on, as an occupancy grid of the floor.

* a **scenario** (the simulation's room): its surfaces between the robot's
  heights, and its furniture's footprints as solid;
* a **room mesh** (GLB, PLY, OBJ: an exported spatial-mapping or RTAB-Map
  mesh, in ``map`` with the floor at z = 0): its triangles between the
  robot's heights;
* a **ROS map_server map** (the YAML + image pair that Nav2's map_saver and
  RTAB-Map write): read with the map_server's own rules
  (:func:`map_server_values`) into the grid the planner uses as is, at the
  map's resolution, origin and yaw;
* the **live spatial-mapping mesh** from the headsets, which ``robot-agent``
  builds its grid from as it comes (``map_source: spatial-mesh``).

Pure: the files are read by :mod:`sarw_edge.workspace.files`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import ConfigError
from sarw_edge.planning.grid import OccupancyGrid


class MapKind(StrEnum):
    SCENARIO = "scenario"
    MESH = "mesh"
    MAP_SERVER = "map-server"


class MapMode(StrEnum):
    """map_server's ways of reading a pixel."""

    TRINARY = "trinary"
    SCALE = "scale"
    RAW = "raw"


#: nav_msgs/OccupancyGrid's cell values
UNKNOWN, FREE, OCCUPIED = -1, 0, 100


@dataclass(frozen=True)
class MapServerYaml:
    """A map_server map's YAML: ``image`` (relative to the YAML file unless
    absolute), ``resolution`` (m per pixel), ``origin`` (x, y, yaw: the pose in
    ``map`` of the lower-left pixel's corner), ``negate``, ``occupied_thresh``,
    ``free_thresh`` and ``mode`` (trinary by default). ``free_thresh <
    occupied_thresh``, as map_saver requires."""

    image: str
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: MapMode = MapMode.TRINARY


def _number(data: dict[str, Any], key: str, where: str) -> float:
    v = data[key]
    if type(v) not in (int, float) or not math.isfinite(v):
        raise ConfigError(f"{where}.{key}: expected a number, got {v!r}", field=key)
    return float(v)


def parse_map_server_yaml(data: Any, where: str) -> MapServerYaml:
    """Check a map_server YAML as map_server reads it: ``image``,
    ``resolution``, ``origin``, ``negate``, ``occupied_thresh`` and
    ``free_thresh`` required, ``mode`` optional, other keys ignored (other
    tools add their own). ``negate`` is 0/1 or a boolean."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}", field="map")
    for key in ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"):
        if key not in data:
            raise ConfigError(f"{where}.{key}: required field missing (a map_server map)", field=key)
    image = data["image"]
    if not isinstance(image, str) or not image:
        raise ConfigError(f"{where}.image: expected a file name, got {image!r}", field="image")
    resolution = _number(data, "resolution", where)
    if resolution <= 0:
        raise ConfigError(f"{where}.resolution: expected > 0, got {resolution}", field="resolution")
    origin = data["origin"]
    if (
        not isinstance(origin, list)
        or len(origin) != 3
        or not all(type(v) in (int, float) and math.isfinite(v) for v in origin)
    ):
        raise ConfigError(f"{where}.origin: expected [x, y, yaw], got {origin!r}", field="origin")
    negate = data["negate"]
    if negate not in (0, 1) or type(negate) not in (int, bool):
        raise ConfigError(f"{where}.negate: expected 0, 1, true or false, got {negate!r}", field="negate")
    occ = _number(data, "occupied_thresh", where)
    free = _number(data, "free_thresh", where)
    for key, v in (("occupied_thresh", occ), ("free_thresh", free)):
        if not 0.0 <= v <= 1.0:
            raise ConfigError(f"{where}.{key}: expected a probability in [0, 1], got {v}", field=key)
    if not free < occ:
        raise ConfigError(
            f"{where}.free_thresh: expected below occupied_thresh ({occ}), got {free}", field="free_thresh"
        )
    mode = data.get("mode", "trinary")
    try:
        mode = MapMode(mode)
    except ValueError:
        raise ConfigError(f"{where}.mode: expected one of trinary, scale, raw, got {mode!r}", field="mode") from None
    return MapServerYaml(
        image, resolution, (float(origin[0]), float(origin[1]), float(origin[2])), bool(negate), occ, free, mode
    )


def map_server_values(
    pixels: NDArray[Any], maxval: int, meta: MapServerYaml, alpha: NDArray[Any] | None = None
) -> NDArray[np.int8]:
    """The cell values map_server (Nav2's ``map_io``) gives an image, in the
    image's own layout (row 0 at the top).

    ``pixels``: (h, w) grey or (h, w, 3) colour samples of ``0..maxval``;
    ``alpha``: (h, w) opacity samples (``maxval`` opaque) or None. Per pixel:
    ``shade`` is the mean of the colour channels over ``maxval`` (in trinary
    mode the alpha joins the mean); ``occ = shade`` if ``negate`` else
    ``1 - shade``. Trinary: 100 if ``occ > occupied_thresh``, 0 if ``occ <
    free_thresh``, else -1. Scale: -1 where not opaque, else 100 / 0 by the
    same thresholds and in between ``rint(99-ish linear)``: ``rint((occ - free)
    / (occupied - free) * 100)``. Raw: ``round(shade * 255)`` when in
    ``0..100``, else -1 (``negate`` plays no part).
    """
    p = np.asarray(pixels, dtype=np.float64)
    channels = [p, p, p] if p.ndim == 2 else [p[..., k] for k in range(p.shape[2])]
    if meta.mode is MapMode.TRINARY and alpha is not None:
        channels.append(np.asarray(alpha, dtype=np.float64))
    shade = (sum(channels[1:], channels[0]) / len(channels)) / float(maxval)
    occ = shade if meta.negate else 1.0 - shade
    out = np.full(shade.shape, UNKNOWN, dtype=np.int8)
    if meta.mode is MapMode.RAW:
        v = np.floor(shade * 255.0 + 0.5)  # std::round: half away from zero (shade >= 0)
        ok = (v >= FREE) & (v <= OCCUPIED)
        out[ok] = v[ok].astype(np.int8)
        return out
    occupied = meta.occupied_thresh < occ
    free = occ < meta.free_thresh
    out[occupied] = OCCUPIED
    out[free & ~occupied] = FREE
    if meta.mode is MapMode.SCALE:
        between = ~occupied & ~free
        scaled = np.rint((occ[between] - meta.free_thresh) / (meta.occupied_thresh - meta.free_thresh) * 100.0)
        out[between] = scaled.astype(np.int8)
        if alpha is not None:
            out[np.asarray(alpha) != maxval] = UNKNOWN
    return out


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """A nav_msgs/OccupancyGrid: ``values`` (width, height) int8 indexed
    ``[i, j]`` (x first, row 0 at the origin), -1 unknown, 0..100 occupied."""

    origin: tuple[float, float, float]
    resolution: float
    values: NDArray[np.int8]

    @classmethod
    def from_image_values(cls, rows: NDArray[np.int8], meta: MapServerYaml) -> OccupancyMap:
        """From :func:`map_server_values` (row 0 at the top of the image): the
        image's bottom row is the map's row 0, as map_server lays it out."""
        return cls(meta.origin, meta.resolution, np.ascontiguousarray(rows[::-1].T))

    def grid(self, occupied_at: int = 65, unknown_blocks: bool = True) -> OccupancyGrid:
        """The planner's grid, cell for cell: a cell blocks when its value is at
        least ``occupied_at`` (map_saver's default occupied threshold, 0.65)
        or, with ``unknown_blocks``, when it is unknown
        (:meth:`OccupancyGrid.from_occupancy`, as for a map on the bus)."""
        x, y, yaw = self.origin
        return OccupancyGrid.from_occupancy((x, y), self.resolution, self.values.T, occupied_at, unknown_blocks, yaw)


@dataclass(frozen=True, eq=False)
class RoomMap:
    """A loaded map source (not the live mesh): a mesh in ``map`` with solid
    floor boxes, or an occupancy map used as is."""

    kind: MapKind
    source: str
    bounds: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    vertices: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    faces: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    #: (n, 4) floor boxes (xmin, ymin, xmax, ymax) that block inside too
    solid: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)))
    occupancy: OccupancyMap | None = None

    @classmethod
    def of_mesh(cls, vertices: NDArray[np.float64], faces: NDArray[np.int64], source: str) -> RoomMap:
        """A room mesh in ``map``; its bounds are the grid's."""
        v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if len(f) == 0:
            raise ConfigError(f"map {source!r}: the mesh has no triangles", field="map")
        if not np.isfinite(v).all():
            raise ConfigError(f"map {source!r}: the mesh has non-finite vertices", field="map")
        lo, hi = v.min(axis=0), v.max(axis=0)
        return cls(MapKind.MESH, source, (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])), v, f)

    def grid(self, resolution: float, z_band: tuple[float, float]) -> OccupancyGrid:
        """The raw (not yet inflated) grid: a map_server map's own cells, else
        the mesh's triangles within ``z_band`` at ``resolution``, with the solid
        boxes filled."""
        if self.occupancy is not None:
            return self.occupancy.grid()
        raw = OccupancyGrid.from_mesh(self.bounds, resolution, self.vertices, self.faces, z_band)
        if len(self.solid):
            raw = raw.union(OccupancyGrid.from_boxes(self.bounds, resolution, self.solid))
        return raw


#: how a y-up mesh (glTF's convention) turns into ``map`` (z up): +90 deg about x
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def mesh_up_axis(suffix: str, up: str) -> str:
    """``up`` (``auto``, ``y`` or ``z``) for a mesh file: ``auto`` is ``y`` for
    glTF (its specification) and ``z`` otherwise (RTAB-Map's PLY and OBJ)."""
    if up not in ("auto", "y", "z"):
        raise ConfigError(f"mesh_up: expected auto, y or z, got {up!r}", field="mesh_up")
    if up != "auto":
        return up
    return "y" if suffix.lower() in (".glb", ".gltf") else "z"
