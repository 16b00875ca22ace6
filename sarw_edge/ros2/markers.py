"""Scene-view primitives as RViz/Foxglove messages (pure functions).

What is shown comes from :mod:`sarw_edge.sceneview` (the same module the
recordings' Foxglove channels render from); this module only writes it as
``visualization_msgs/MarkerArray`` and ``nav_msgs/OccupancyGrid``:

* a scene's meshes as ``TRIANGLE_LIST`` markers (RViz cannot resolve a
  sarw mesh URI, so the triangles travel), in the owner's colour or the
  model's own vertex colours; shapes as spheres, cubes, cylinders; labels
  (the id and owner) as ``TEXT_VIEW_FACING``; the array starts with a
  ``DELETEALL`` so a latched array is the whole scene;
* a floor grid of region codes as an OccupancyGrid (focus 0, transition
  50, blocked 100, unknown -1);
* object costs as text markers above each hologram.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from nav_msgs.msg import OccupancyGrid
from numpy.typing import NDArray
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from sarw_edge.geometry import matrix_from_pose
from sarw_edge.protocol.frames import VptObjects
from sarw_edge.ros2.convert import ros_header, ros_pose
from sarw_edge.sceneview import Color, GridFrame, Pose3, SceneFrame, ShapeKind, region_occupancy

FloatArray = NDArray[np.float64]
#: a scene entity's frame -> its pose in map (None: not known yet, the entity is left out)
Resolver = Callable[[str], FloatArray | None]

_SHAPES = {ShapeKind.SPHERE: Marker.SPHERE, ShapeKind.CUBE: Marker.CUBE, ShapeKind.CYLINDER: Marker.CYLINDER}


def _rgba(c: Color) -> ColorRGBA:
    return ColorRGBA(r=float(c.r), g=float(c.g), b=float(c.b), a=float(c.a))


def _T(p: Pose3) -> FloatArray:
    return matrix_from_pose(p.position, p.orientation)


def _marker(ns: str, mid: int, kind: int, frame_id: str, stamp: float, T: FloatArray, color: Color) -> Marker:
    m = Marker(header=ros_header(frame_id, stamp), ns=ns, id=mid, type=kind, action=Marker.ADD)
    m.pose = ros_pose(T)
    m.scale.x = m.scale.y = m.scale.z = 1.0
    m.color = _rgba(color)
    m.lifetime = Duration(sec=0, nanosec=0)
    m.frame_locked = False
    return m


def scene_markers(scene: SceneFrame, where: Resolver, map_frame: str, stamp: float) -> MarkerArray:
    """Every entity of ``scene`` (placed in ``map_frame`` by ``where``) as markers:
    namespace the entity's id, ids 0.. per primitive."""
    out = [Marker(header=ros_header(map_frame, stamp), action=Marker.DELETEALL)]
    for ent in scene.entities:
        T_map_ent = where(ent.frame_id)
        if T_map_ent is None:
            continue
        k = 0
        for mesh in ent.meshes:
            m = _marker(ent.id, k, Marker.TRIANGLE_LIST, map_frame, stamp, T_map_ent @ _T(mesh.pose), mesh.color)
            tri = np.asarray(mesh.vertices, np.float64)[np.asarray(mesh.faces, np.int64).reshape(-1)]
            m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in tri]
            if not mesh.override_color and len(mesh.vertex_colors) == len(mesh.vertices):
                vc = np.asarray(mesh.vertex_colors, np.float64)[np.asarray(mesh.faces, np.int64).reshape(-1)] / 255.0
                m.colors = [ColorRGBA(r=float(r), g=float(g), b=float(b), a=1.0) for r, g, b in vc]
            out.append(m)
            k += 1
        for shape in ent.shapes:
            m = _marker(ent.id, k, _SHAPES[shape.kind], map_frame, stamp, T_map_ent @ _T(shape.pose), shape.color)
            m.scale.x, m.scale.y, m.scale.z = (float(v) for v in shape.size)
            out.append(m)
            k += 1
        for label in ent.labels:
            T = T_map_ent @ matrix_from_pose(label.position, (0.0, 0.0, 0.0, 1.0))
            m = _marker(ent.id, k, Marker.TEXT_VIEW_FACING, map_frame, stamp, T, label.color)
            m.scale.z = float(label.size)
            m.text = label.text
            out.append(m)
            k += 1
    return MarkerArray(markers=out)


def grid_message(grid: GridFrame, stamp: float) -> OccupancyGrid:
    """A floor grid of region codes as an OccupancyGrid (rows along y, as both are)."""
    rows, cols = grid.cells.shape
    msg = OccupancyGrid(header=ros_header(grid.frame_id, stamp))
    msg.info.resolution = float(grid.resolution)
    msg.info.width, msg.info.height = int(cols), int(rows)
    msg.info.origin = ros_pose(_T(grid.origin))
    msg.data = region_occupancy(grid.cells).astype(np.int8).tobytes()
    return msg


def cost_markers(vpt: VptObjects, positions: dict[str, FloatArray], map_frame: str, stamp: float) -> MarkerArray:
    """One text marker per hologram of a human's object-level VPT, above the
    hologram (``positions``: its position in map), saying its cost for that
    human and whether it is occluded or out of view; namespace ``costs/<human>``."""
    ns = f"costs/{vpt.human_id}"
    out = [Marker(header=ros_header(map_frame, stamp), ns=ns, action=Marker.DELETEALL)]
    white = Color(1.0, 1.0, 1.0)
    for i, o in enumerate(sorted(vpt.objects, key=lambda o: o.hologram_id)):
        p = positions.get(o.hologram_id)
        if p is None:
            continue
        T = matrix_from_pose((float(p[0]), float(p[1]), float(p[2]) + 0.35), (0.0, 0.0, 0.0, 1.0))
        m = _marker(ns, i, Marker.TEXT_VIEW_FACING, map_frame, stamp, T, white)
        m.scale.z = 0.1
        seen = "occluded" if o.occluded else ("out of view" if not o.in_fov else f"{o.visible_fraction:.0%} visible")
        m.text = f"{vpt.human_id}: cost {o.cost:.2f} ({seen})"
        out.append(m)
    return MarkerArray(markers=out)
