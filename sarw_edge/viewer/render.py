"""Scene-view outputs as Foxglove well-known messages in JSON (pure).

:func:`render` turns one :mod:`sarw_edge.sceneview` output into ``(schema
name, message)``; :func:`encode` gives the bytes a JSON channel carries. A
:class:`~sarw_edge.sceneview.SceneFrame` replaces its topic whole: its
``SceneUpdate`` deletes every entity of the topic, then adds the frame's
(Foxglove applies deletions first).
"""

from __future__ import annotations

import base64
import json
import math
from typing import Any

import numpy as np
from foxglove.messages import LinePrimitiveLineType, PackedElementFieldNumericType, SceneEntityDeletionType
from numpy.typing import NDArray

from sarw_edge.sceneview.primitives import (
    CloudFrame,
    Color,
    Entity,
    GridFrame,
    ImageFrame,
    LineMode,
    LogFrame,
    Mesh,
    Output,
    Pose3,
    SceneFrame,
    ShapeKind,
    TopicKind,
    TransformFrame,
    kind_of,
    topic_kind,
)

Msg = dict[str, Any]

#: topic kind -> the Foxglove schema its messages have
SCHEMA_OF: dict[TopicKind, str] = {
    TopicKind.SCENE: "foxglove.SceneUpdate",
    TopicKind.TRANSFORMS: "foxglove.FrameTransforms",
    TopicKind.GRID: "foxglove.Grid",
    TopicKind.CLOUD: "foxglove.PointCloud",
    TopicKind.IMAGE: "foxglove.RawImage",
    TopicKind.LOG: "foxglove.Log",
}

#: decimals kept in coordinates (0.1 mm) and colours: JSON stays compact
_DIGITS = 4


def schema_of_topic(topic: str) -> str:
    return SCHEMA_OF[topic_kind(topic)]


def time_of(stamp: float) -> Msg:
    if not math.isfinite(stamp) or stamp <= 0:
        return {"sec": 0, "nsec": 0}
    ns = round(stamp * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _r(v: float) -> float:
    return round(float(v), _DIGITS)


def vec3(v: tuple[float, float, float] | NDArray[Any]) -> Msg:
    return {"x": _r(v[0]), "y": _r(v[1]), "z": _r(v[2])}


def quat(q: tuple[float, float, float, float]) -> Msg:
    return {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}


def pose(p: Pose3) -> Msg:
    return {"position": vec3(p.position), "orientation": quat(p.orientation)}


IDENTITY_POSE = pose(Pose3())


def color(c: Color) -> Msg:
    return {"r": _r(c.r), "g": _r(c.g), "b": _r(c.b), "a": _r(c.a)}


def _points(pts: NDArray[Any]) -> list[Msg]:
    rounded = np.round(np.asarray(pts, dtype=np.float64), _DIGITS).tolist()
    return [{"x": x, "y": y, "z": z} for x, y, z in rounded]


def _vertex_colors(vc: NDArray[np.uint8]) -> list[Msg]:
    rgb = np.round(np.asarray(vc, dtype=np.float64) / 255.0, 3).tolist()
    return [{"r": r, "g": g, "b": b, "a": 1.0} for r, g, b in rgb]


def _triangles(m: Mesh) -> Msg:
    own = not m.override_color and len(m.vertex_colors) == len(m.vertices) and len(m.vertices) > 0
    return {
        "pose": pose(m.pose),
        "points": _points(m.vertices),
        "color": color(m.color),
        "colors": _vertex_colors(m.vertex_colors) if own else [],
        "indices": np.asarray(m.faces, dtype=np.int64).reshape(-1).tolist(),
    }


_LINE_TYPE = {
    LineMode.STRIP: LinePrimitiveLineType.LineStrip.value,
    LineMode.LOOP: LinePrimitiveLineType.LineLoop.value,
    LineMode.LIST: LinePrimitiveLineType.LineList.value,
}
_UINT8, _FLOAT32 = PackedElementFieldNumericType.Uint8.value, PackedElementFieldNumericType.Float32.value


def entity(e: Entity, stamp: float) -> Msg:
    cubes, spheres, cylinders = [], [], []
    for s in e.shapes:
        shape = {"pose": pose(s.pose), "size": vec3(s.size), "color": color(s.color)}
        if s.kind is ShapeKind.CUBE:
            cubes.append(shape)
        elif s.kind is ShapeKind.SPHERE:
            spheres.append(shape)
        else:
            cylinders.append({**shape, "bottom_scale": 1.0, "top_scale": 1.0})
    return {
        "timestamp": time_of(stamp),
        "frame_id": e.frame_id,
        "id": e.id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": e.frame_locked,
        "metadata": [{"key": k, "value": v} for k, v in e.metadata],
        "arrows": [],
        "cubes": cubes,
        "spheres": spheres,
        "cylinders": cylinders,
        "lines": [
            {
                "type": _LINE_TYPE[ln.mode],
                "pose": IDENTITY_POSE,
                "thickness": _r(ln.width),
                "scale_invariant": False,
                "points": _points(ln.points),
                "color": color(ln.color),
                "colors": [],
                "indices": [],
            }
            for ln in e.lines
        ],
        "triangles": [_triangles(m) for m in e.meshes],
        "texts": [
            {
                "pose": {"position": vec3(lb.position), "orientation": quat((0.0, 0.0, 0.0, 1.0))},
                "billboard": True,
                "font_size": _r(lb.size),
                "scale_invariant": False,
                "color": color(lb.color),
                "text": lb.text,
            }
            for lb in e.labels
        ],
        "models": [],
    }


def scene_update(f: SceneFrame) -> Msg:
    return {
        "deletions": [{"timestamp": time_of(f.stamp), "type": SceneEntityDeletionType.All.value, "id": ""}],
        "entities": [entity(e, f.stamp) for e in f.entities],
    }


def frame_transforms(f: TransformFrame) -> Msg:
    return {
        "transforms": [
            {
                "timestamp": time_of(t.stamp),
                "parent_frame_id": t.parent,
                "child_frame_id": t.child,
                "translation": {"x": t.translation[0], "y": t.translation[1], "z": t.translation[2]},
                "rotation": quat(t.rotation),
            }
            for t in f.transforms
        ]
    }


def _b64(data: bytes | NDArray[Any]) -> str:
    return base64.b64encode(data if isinstance(data, bytes) else np.ascontiguousarray(data).tobytes()).decode()


_RGBA_FIELDS = [("red", _UINT8), ("green", _UINT8), ("blue", _UINT8), ("alpha", _UINT8)]


def point_cloud(f: CloudFrame) -> Msg:
    """x, y, z as float32, then red, green, blue, alpha as uint8 (16 bytes a point);
    a cloud without colours is white, hologram points are opaque either way."""
    n = len(f.points)
    packed = np.zeros(n, dtype=[("xyz", "<f4", 3), ("rgba", "u1", 4)])
    packed["xyz"] = f.points
    if len(f.colors) == n:
        packed["rgba"][:, :3] = f.colors
    else:
        packed["rgba"][:, :3] = 255
    packed["rgba"][:, 3] = 255
    fields = [{"name": c, "offset": 4 * i, "type": _FLOAT32} for i, c in enumerate("xyz")]
    fields += [{"name": nm, "offset": 12 + i, "type": t} for i, (nm, t) in enumerate(_RGBA_FIELDS)]
    return {
        "timestamp": time_of(f.stamp),
        "frame_id": f.frame_id,
        "pose": IDENTITY_POSE,
        "point_stride": 16,
        "fields": fields,
        "data": _b64(packed),
    }


def grid(f: GridFrame) -> Msg:
    """Each cell: red, green, blue, alpha (the class colour) and the class code, uint8."""
    cols = f.cells.shape[1]
    cells = np.concatenate([f.rgba(), f.cells[:, :, None]], axis=2).astype(np.uint8)
    fields = [{"name": nm, "offset": i, "type": t} for i, (nm, t) in enumerate(_RGBA_FIELDS)]
    fields.append({"name": "code", "offset": 4, "type": _UINT8})
    return {
        "timestamp": time_of(f.stamp),
        "frame_id": f.frame_id,
        "pose": pose(f.origin),
        "column_count": int(cols),
        "cell_size": {"x": float(f.resolution), "y": float(f.resolution)},
        "row_stride": int(cols) * 5,
        "cell_stride": 5,
        "fields": fields,
        "data": _b64(cells),
    }


_BYTES_PER_PIXEL = {"rgb8": 3, "bgr8": 3, "mono8": 1, "16UC1": 2, "32FC1": 4}


def raw_image(f: ImageFrame) -> Msg:
    h, w = f.pixels.shape[:2]
    return {
        "timestamp": time_of(f.stamp),
        "frame_id": f.frame_id,
        "width": int(w),
        "height": int(h),
        "encoding": f.encoding,
        "step": int(w) * _BYTES_PER_PIXEL[f.encoding],
        "data": _b64(f.pixels),
    }


def log(f: LogFrame) -> Msg:
    return {
        "timestamp": time_of(f.stamp),
        "level": int(f.level),
        "message": f.message,
        "name": f.name,
        "file": "",
        "line": 0,
    }


def render(out: Output) -> tuple[str, Msg]:
    """``(schema name, message)`` of one output."""
    kind = kind_of(out)
    if isinstance(out, SceneFrame):
        msg = scene_update(out)
    elif isinstance(out, TransformFrame):
        msg = frame_transforms(out)
    elif isinstance(out, GridFrame):
        msg = grid(out)
    elif isinstance(out, CloudFrame):
        msg = point_cloud(out)
    elif isinstance(out, ImageFrame):
        msg = raw_image(out)
    else:
        msg = log(out)
    return SCHEMA_OF[kind], msg


def encode(msg: Msg) -> bytes:
    """A message's bytes on a JSON channel (compact, finite numbers only)."""
    return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()
