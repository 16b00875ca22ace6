"""The occupancy grid a robot plans on (``map_source``), inflated by its
``robot_radius + inflation_margin``: from its prebuilt map (:func:`room_grid`),
from a spatial-mapping mesh (:func:`mesh_grid`) or from an occupancy map it
receives (:func:`map_grid`, thresholded as map_server does)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sarw_edge.geometry import yaw_from_quat
from sarw_edge.planning import OccupancyGrid
from sarw_edge.protocol.frames import OccupancyMap, SpatialMesh
from sarw_edge.robot.params import RobotAgentParams, check_map
from sarw_edge.workspace.files import load_map

FloatArray = NDArray[np.float64]


def _inflated(raw: OccupancyGrid, p: RobotAgentParams) -> OccupancyGrid:
    return raw.inflate(p.robot_radius + p.inflation_margin)


def room_grid(p: RobotAgentParams) -> tuple[OccupancyGrid, str]:
    """The grid of the map file ``map`` names (its mesh between ``z_band``), and the map's kind."""
    check_map(p.map, p)
    room = load_map(p.map, p.mesh_up)
    return _inflated(room.grid(p.grid_resolution, p.z_band), p), room.kind.value


def mesh_grid(frame: SpatialMesh, T_map_mesh: FloatArray | None, p: RobotAgentParams) -> OccupancyGrid | None:
    """The grid of a spatial-mapping mesh, its vertices moved into ``map`` by
    ``T_map_mesh`` (None: they are in ``map``); None for an empty mesh."""
    v = np.asarray(frame.vertices, dtype=np.float64)
    if T_map_mesh is not None:
        v = v @ T_map_mesh[:3, :3].T + T_map_mesh[:3, 3]
    if len(v) == 0:
        return None
    lo, hi = v.min(axis=0), v.max(axis=0)
    bounds = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
    return _inflated(OccupancyGrid.from_mesh(bounds, p.grid_resolution, v, frame.faces, p.z_band), p)


def map_grid(frame: OccupancyMap, p: RobotAgentParams) -> OccupancyGrid:
    """The grid of an occupancy map (it turns with its origin)."""
    yaw = float(yaw_from_quat(frame.origin.orientation))
    raw = OccupancyGrid.from_occupancy(frame.origin.position[:2], frame.resolution, frame.cells, yaw=yaw)
    return _inflated(raw, p)
