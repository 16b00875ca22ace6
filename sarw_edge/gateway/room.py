"""The room and the game a gateway shows the app of a headset whose world is
``map`` (:class:`~sarw_edge.gateway.web.Room`), read from its params ``map``
and ``game`` once, at start."""

from __future__ import annotations

from typing import Any

from sarw_edge.gateway.glb import room_glb
from sarw_edge.gateway.params import GatewayParams
from sarw_edge.gateway.web import Room
from sarw_edge.workspace.files import load_game, load_map
from sarw_edge.workspace.game import DropZone


def drop_zone_json(zone: DropZone) -> dict[str, Any]:
    """A drop zone as ``config.json`` gives it (ROS axes, ``map``)."""
    return {
        "name": zone.name,
        "center": [float(zone.center[0]), float(zone.center[1])],
        "size": [float(zone.size[0]), float(zone.size[1])],
        "height": float(zone.height),
        "yaw_deg": float(zone.yaw_deg),
    }


def room_view(p: GatewayParams) -> Room:
    """The :class:`Room` of a gateway's params (an empty one where it names
    neither a map nor a game, or serves no headset in ``map``)."""
    in_map = frozenset(h.human_id for h in p.headsets if h.world_frame == "map")
    if not in_map:
        return Room()
    glb = b""
    if p.map:
        room = load_map(p.map)
        glb = room_glb(room.vertices, room.faces)
    zone = drop_zone_json(load_game(p.game).drop_zone) if p.game else None
    return Room(glb=glb, drop_zone=zone, in_map=in_map)
