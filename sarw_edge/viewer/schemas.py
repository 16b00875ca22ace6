"""JSON Schemas of the Foxglove well-known message types the viewer sends.

Foxglove recognises a channel by its schema *name* (``foxglove.SceneUpdate``
...) and decodes a JSON message by its field names, as documented for each
type; the schema text lets any JSON Schema tool check a message (the tests
do). Written here from the documented fields (not copied), only for the
types and fields the viewer fills. JSON conventions of those schemas:
timestamps ``{"sec", "nsec"}``, enums as integers, ``bytes`` as base64 text.
"""

from __future__ import annotations

import json
from typing import Any

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"

Js = dict[str, Any]

NUMBER: Js = {"type": "number"}
INTEGER: Js = {"type": "integer"}
UINT32: Js = {"type": "integer", "minimum": 0, "maximum": 4294967295}
STRING: Js = {"type": "string"}
BOOLEAN: Js = {"type": "boolean"}
BYTES: Js = {"type": "string", "contentEncoding": "base64"}


def obj(title: str, props: dict[str, Js], description: str = "") -> Js:
    """An object with every property required (the viewer always sends them all)."""
    out: Js = {"title": title, "type": "object", "properties": props, "required": list(props)}
    if description:
        out["description"] = description
    return out


def array(items: Js) -> Js:
    return {"type": "array", "items": items}


def enum(title: str, values: dict[str, int]) -> Js:
    return {"title": title, "oneOf": [{"title": k, "const": v} for k, v in values.items()]}


TIME: Js = {
    "title": "time",
    "type": "object",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
    "required": ["sec", "nsec"],
}
DURATION: Js = {
    "title": "duration",
    "type": "object",
    "properties": {"sec": INTEGER, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
    "required": ["sec", "nsec"],
}
VECTOR2 = obj("foxglove.Vector2", {"x": NUMBER, "y": NUMBER})
VECTOR3 = obj("foxglove.Vector3", {"x": NUMBER, "y": NUMBER, "z": NUMBER})
POINT3 = obj("foxglove.Point3", {"x": NUMBER, "y": NUMBER, "z": NUMBER})
QUATERNION = obj("foxglove.Quaternion", {"x": NUMBER, "y": NUMBER, "z": NUMBER, "w": NUMBER})
POSE = obj("foxglove.Pose", {"position": VECTOR3, "orientation": QUATERNION})
COLOR = obj("foxglove.Color", {"r": NUMBER, "g": NUMBER, "b": NUMBER, "a": NUMBER})
KEY_VALUE = obj("foxglove.KeyValuePair", {"key": STRING, "value": STRING})

#: PackedElementField numeric types
UINT8, FLOAT32 = 1, 7
NUMERIC_TYPE = enum(
    "foxglove.NumericType",
    {"UNKNOWN": 0, "UINT8": 1, "INT8": 2, "UINT16": 3, "INT16": 4, "UINT32": 5, "INT32": 6, "FLOAT32": 7, "FLOAT64": 8},
)
PACKED_FIELD = obj("foxglove.PackedElementField", {"name": STRING, "offset": UINT32, "type": NUMERIC_TYPE})

#: LinePrimitive types
LINE_STRIP, LINE_LOOP, LINE_LIST = 0, 1, 2
LINE_TYPE = enum("foxglove.LineType", {"LINE_STRIP": 0, "LINE_LOOP": 1, "LINE_LIST": 2})
#: SceneEntityDeletion types
DELETE_MATCHING_ID, DELETE_ALL = 0, 1

_SHAPE = {"pose": POSE, "size": VECTOR3, "color": COLOR}
CUBE = obj("foxglove.CubePrimitive", dict(_SHAPE))
SPHERE = obj("foxglove.SpherePrimitive", dict(_SHAPE))
CYLINDER = obj("foxglove.CylinderPrimitive", {**_SHAPE, "bottom_scale": NUMBER, "top_scale": NUMBER})
LINE = obj(
    "foxglove.LinePrimitive",
    {
        "type": LINE_TYPE,
        "pose": POSE,
        "thickness": NUMBER,
        "scale_invariant": BOOLEAN,
        "points": array(POINT3),
        "color": COLOR,
        "colors": array(COLOR),
        "indices": array(UINT32),
    },
)
TRIANGLES = obj(
    "foxglove.TriangleListPrimitive",
    {"pose": POSE, "points": array(POINT3), "color": COLOR, "colors": array(COLOR), "indices": array(UINT32)},
)
TEXT = obj(
    "foxglove.TextPrimitive",
    {
        "pose": POSE,
        "billboard": BOOLEAN,
        "font_size": NUMBER,
        "scale_invariant": BOOLEAN,
        "color": COLOR,
        "text": STRING,
    },
)
ENTITY = obj(
    "foxglove.SceneEntity",
    {
        "timestamp": TIME,
        "frame_id": STRING,
        "id": STRING,
        "lifetime": DURATION,
        "frame_locked": BOOLEAN,
        "metadata": array(KEY_VALUE),
        "arrows": array({"type": "object"}),
        "cubes": array(CUBE),
        "spheres": array(SPHERE),
        "cylinders": array(CYLINDER),
        "lines": array(LINE),
        "triangles": array(TRIANGLES),
        "texts": array(TEXT),
        "models": array({"type": "object"}),
    },
)
DELETION = obj(
    "foxglove.SceneEntityDeletion",
    {"timestamp": TIME, "type": enum("foxglove.SceneEntityDeletionType", {"MATCHING_ID": 0, "ALL": 1}), "id": STRING},
)

SCENE_UPDATE = obj(
    "foxglove.SceneUpdate",
    {"deletions": array(DELETION), "entities": array(ENTITY)},
    "An update to the entities displayed in a 3D scene",
)
FRAME_TRANSFORM = obj(
    "foxglove.FrameTransform",
    {
        "timestamp": TIME,
        "parent_frame_id": STRING,
        "child_frame_id": STRING,
        "translation": VECTOR3,
        "rotation": QUATERNION,
    },
)
FRAME_TRANSFORMS = obj(
    "foxglove.FrameTransforms", {"transforms": array(FRAME_TRANSFORM)}, "An array of FrameTransform messages"
)
POINT_CLOUD = obj(
    "foxglove.PointCloud",
    {
        "timestamp": TIME,
        "frame_id": STRING,
        "pose": POSE,
        "point_stride": UINT32,
        "fields": array(PACKED_FIELD),
        "data": BYTES,
    },
    "A collection of N-dimensional points",
)
GRID = obj(
    "foxglove.Grid",
    {
        "timestamp": TIME,
        "frame_id": STRING,
        "pose": POSE,
        "column_count": UINT32,
        "cell_size": VECTOR2,
        "row_stride": UINT32,
        "cell_stride": UINT32,
        "fields": array(PACKED_FIELD),
        "data": BYTES,
    },
    "A 2D grid of data",
)
RAW_IMAGE = obj(
    "foxglove.RawImage",
    {
        "timestamp": TIME,
        "frame_id": STRING,
        "width": UINT32,
        "height": UINT32,
        "encoding": STRING,
        "step": UINT32,
        "data": BYTES,
    },
    "A raw image",
)
LOG_LEVEL = enum("foxglove.LogLevel", {"UNKNOWN": 0, "DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "FATAL": 5})
LOG = obj(
    "foxglove.Log",
    {"timestamp": TIME, "level": LOG_LEVEL, "message": STRING, "name": STRING, "file": STRING, "line": UINT32},
    "A log message",
)

#: schema name -> JSON Schema, for every type the viewer sends
SCHEMAS: dict[str, Js] = {s["title"]: s for s in (SCENE_UPDATE, FRAME_TRANSFORMS, POINT_CLOUD, GRID, RAW_IMAGE, LOG)}


def schema_bytes(name: str) -> bytes:
    """The schema text of ``name`` as a channel carries it."""
    return json.dumps(SCHEMAS[name], sort_keys=True, separators=(",", ":")).encode()
