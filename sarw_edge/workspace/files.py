"""The workspace model's file readers and writers: everything in
:mod:`sarw_edge.workspace` that touches the file system is here; the rest
parses what these read.

Sources, by name: a name without a suffix or a ``/`` (``paper-1h1r``) is a
built-in scenario (``sarw_edge/data/scenarios``); anything else is a file.

* :func:`load_scenario`: a scenario (YAML);
* :func:`load_game`: a game file, or a scenario's game;
* :func:`load_map`: a scenario's room, a ROS map_server map (its YAML, which
  names its image: PGM, PNG or BMP), or a room mesh (GLB, glTF, PLY, OBJ,
  STL, OFF);
* :func:`write_map_server`, :func:`game_document`: the other way, for
  ``sarw-edge sim export``.

Every failure is a :class:`~sarw_edge.errors.ConfigError` naming the file
and the field (``map``, ``game``, ``scenario``, or the YAML key at fault).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import trimesh
import yaml

from sarw_edge.errors import ConfigError
from sarw_edge.params import is_plain_name
from sarw_edge.planning.grid import OccupancyGrid
from sarw_edge.workspace.game import Game, parse_game
from sarw_edge.workspace.maps import (
    Y_UP_TO_Z_UP,
    MapKind,
    OccupancyMap,
    RoomMap,
    map_server_values,
    mesh_up_axis,
    parse_map_server_yaml,
)
from sarw_edge.workspace.scenario import Scenario, parse_scenario
from sarw_edge.workspace.world import footprints, room_bounds, room_mesh

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "data" / "scenarios"
MESH_SUFFIXES = (".glb", ".gltf", ".ply", ".obj", ".stl", ".off")
YAML_SUFFIXES = (".yaml", ".yml")
#: the largest map image read (pixels): 100 m x 100 m at 2.5 cm
MAX_MAP_PIXELS = 16_000_000


def builtin_scenarios() -> list[str]:
    """The names of the scenarios shipped with sarw-edge."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def is_builtin_name(source: str) -> bool:
    """Whether ``source`` names a built-in scenario rather than a file."""
    return is_plain_name(source)


def read_yaml(path: Path, field: str) -> Any:
    """A YAML file's contents; a missing, unreadable or malformed file is a
    :class:`ConfigError` naming it and ``field``."""
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(f"{field}: {str(path)!r}: cannot read: {err.strerror}", field=field) from None
    try:
        # libyaml's loader when the wheel has it: the same safe subset, ten times faster
        return yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except yaml.YAMLError as err:
        raise ConfigError(f"{field}: {path}: not valid YAML: {err}", field=field) from None


def _file(source: str, field: str) -> Path:
    path = Path(source)
    if not path.is_file():
        raise ConfigError(f"{field}: {source!r}: no such file", field=field)
    return path


def load_scenario(name_or_path: str) -> Scenario:
    """A built-in scenario by name (``paper-1h1r``) or a YAML file by path."""
    path = SCENARIO_DIR / f"{name_or_path}.yaml" if is_builtin_name(name_or_path) else Path(name_or_path)
    if not path.is_file():
        known = ", ".join(builtin_scenarios())
        raise ConfigError(f"scenario {name_or_path!r}: no such file (built in: {known})", field="scenario")
    return parse_scenario(read_yaml(path, "scenario"), where=path.name)


def _is_scenario(data: Any) -> bool:
    return isinstance(data, dict) and "room" in data and "furniture" in data


def is_scenario_source(source: str) -> bool:
    """Whether a map or game source is a scenario (a built-in name, or a YAML
    file with a room and furniture)."""
    if is_builtin_name(source):
        return True
    path = Path(source)
    return path.suffix.lower() in YAML_SUFFIXES and path.is_file() and _is_scenario(read_yaml(path, "map"))


def load_game(source: str) -> Game:
    """A game: a built-in scenario's, a scenario file's, or a game file."""
    if is_builtin_name(source):
        return load_scenario(source).game
    path = _file(source, "game")
    data = read_yaml(path, "game")
    if _is_scenario(data):
        return parse_scenario(data, where=path.name).game
    return parse_game(data, where=path.name)


def load_map(source: str, mesh_up: str = "auto") -> RoomMap:
    """A map source by name or file (see the module docstring)."""
    if is_builtin_name(source):
        return scenario_map(load_scenario(source))
    path = _file(source, "map")
    suffix = path.suffix.lower()
    if suffix in YAML_SUFFIXES:
        data = read_yaml(path, "map")
        if isinstance(data, dict) and "image" in data:
            return RoomMap(MapKind.MAP_SERVER, str(path), occupancy=read_map_server(path, data))
        if _is_scenario(data):
            return scenario_map(parse_scenario(data, where=path.name))
        raise ConfigError(
            f"map: {source!r}: expected a map_server map (with image, resolution, origin, ...) or a scenario "
            f"(with room, furniture, ...)",
            field="map",
        )
    if suffix in MESH_SUFFIXES:
        return read_mesh_map(path, mesh_up)
    raise ConfigError(
        f"map: {source!r}: expected a built-in scenario name, a YAML file (map_server map or scenario) "
        f"or a mesh ({', '.join(MESH_SUFFIXES)})",
        field="map",
    )


def scenario_map(sc: Scenario) -> RoomMap:
    """A scenario's room: its surfaces, and its furniture solid."""
    mesh = room_mesh(sc)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    return RoomMap(MapKind.SCENARIO, sc.name, room_bounds(sc), v, f, footprints(sc))


def read_mesh_map(path: Path, mesh_up: str = "auto") -> RoomMap:
    """A room mesh file, turned z-up (``mesh_up``: see :func:`mesh_up_axis`)."""
    up = mesh_up_axis(path.suffix, mesh_up)
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as err:  # trimesh raises many kinds for a bad file
        raise ConfigError(
            f"map: {str(path)!r}: not a readable mesh: {type(err).__name__}: {err}", field="map"
        ) from None
    if not isinstance(mesh, trimesh.Trimesh):
        raise ConfigError(f"map: {str(path)!r}: no triangle mesh in the file", field="map")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    if up == "y":
        v = v @ Y_UP_TO_Z_UP.T
    return RoomMap.of_mesh(v, np.asarray(mesh.faces, dtype=np.int64), str(path))


_PNM_HEADER = re.compile(rb"\AP[25]\s+(?:#[^\n]*\n\s*)*\d+\s+(?:#[^\n]*\n\s*)*\d+\s+(?:#[^\n]*\n\s*)*(\d+)\s")


def read_map_image(path: Path) -> tuple[np.ndarray[Any, Any], int, np.ndarray[Any, Any] | None]:
    """``(pixels, maxval, alpha)`` of a map image: grey (h, w) or colour
    (h, w, 3) samples of ``0..maxval`` (a PGM's own maxval, else the sample
    type's full range), and the alpha channel or None."""
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ConfigError(f"map: image {str(path)!r}: cannot read: {err.strerror}", field="image") from None
    img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ConfigError(f"map: image {str(path)!r}: not a readable image (PGM, PNG, BMP)", field="image")
    if img.size > MAX_MAP_PIXELS * (img.shape[2] if img.ndim == 3 else 1):
        raise ConfigError(
            f"map: image {str(path)!r}: {img.shape[1]} x {img.shape[0]} pixels, more than {MAX_MAP_PIXELS}",
            field="image",
        )
    m = _PNM_HEADER.match(data)
    # OpenCV hands a PGM's samples over unscaled: their range is the header's maxval
    maxval = int(m.group(1)) if m else (65535 if img.dtype == np.uint16 else 255)
    if maxval < 1:
        raise ConfigError(f"map: image {str(path)!r}: maxval {maxval}", field="image")
    alpha = None
    if img.ndim == 3:
        if img.shape[2] == 4:
            alpha = img[..., 3]
        img = img[..., :3]
    return img, maxval, alpha


def read_map_server(path: Path, data: Any | None = None) -> OccupancyMap:
    """A ROS map_server map from its YAML file (``data``: its contents when
    already read), with map_server's rules (:func:`map_server_values`)."""
    if data is None:
        data = read_yaml(path, "map")
    meta = parse_map_server_yaml(data, where=str(path))
    image = Path(meta.image)
    if not image.is_absolute():
        image = path.parent / image  # map_server: relative to the YAML file
    if not image.is_file():
        raise ConfigError(f"{path}: image: {str(image)!r}: no such file", field="image")
    pixels, maxval, alpha = read_map_image(image)
    return OccupancyMap.from_image_values(map_server_values(pixels, maxval, meta, alpha), meta)


def write_map_server(grid: OccupancyGrid, path: Path, occupied_thresh: float = 0.65, free_thresh: float = 0.25) -> None:
    """Save a grid as map_saver does in trinary mode: ``path`` (the YAML) and a
    PGM beside it (occupied 0, free 254)."""
    rows = np.where(grid.occupied.T[::-1], 0, 254).astype(np.uint8)  # image row 0 is the top
    image = path.with_suffix(".pgm")
    ok, buf = cv2.imencode(".pgm", rows)
    if not ok:
        raise ConfigError(f"{image}: cannot encode the map image", field="map")
    doc = {
        "image": image.name,
        "mode": "trinary",
        "resolution": grid.resolution,
        "origin": [grid.origin[0], grid.origin[1], grid.yaw],
        "negate": 0,
        "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh,
    }
    try:
        image.write_bytes(buf.tobytes())
        path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    except OSError as err:
        raise ConfigError(f"{path}: cannot write: {err.strerror}", field="map") from None


def game_document(game: Game) -> dict[str, Any]:
    """A game as the mapping a game file holds (:func:`load_game` reads it back)."""
    z = game.drop_zone
    doc: dict[str, Any] = {
        "name": game.name,
        "description": game.description,
        "drop_zone": {
            "name": z.name,
            "center": list(z.center),
            "size": list(z.size),
            "height": z.height,
            "yaw_deg": z.yaw_deg,
        },
    }
    if game.slots:
        doc["slots"] = game.slots
    doc["holograms"] = [
        {"id": h.id, "model": h.model, "position": list(h.position)}
        | ({"yaw_deg": h.yaw_deg} if h.yaw_deg else {})
        | ({"name": h.name} if h.name else {})
        for h in game.holograms
    ]
    return doc
