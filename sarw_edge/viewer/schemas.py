"""JSON Schemas of the Foxglove well-known message types the viewer sends,
derived from foxglove-sdk's own schemas of those types.

foxglove-sdk ships each well-known type (:mod:`foxglove.messages`) with its
schema in protobuf only: ``get_schema()`` is a ``FileDescriptorSet`` in
encoding ``protobuf``, and the typed messages encode protobuf and decode
nothing. The viewer's channels (live and in recordings) are JSON, because
everything that reads them back reads JSON: the recordings' readers and
their tests, the Foxglove WebSocket test client. So each schema here is the
SDK's descriptor as a JSON Schema, in Foxglove's JSON conventions: field
names as declared, timestamps and durations ``{"sec", "nsec"}``, enums as
integers, ``bytes`` as base64 text. Foxglove recognises a channel by its
schema name (``foxglove.SceneUpdate``); the schema text lets any JSON Schema
tool check a message (the tests do). Every property is required: the viewer
sends every field of the types it uses, so a field the SDK adds shows up as
a message that fails its schema.
"""

from __future__ import annotations

import json
from typing import Any

from foxglove.messages import FrameTransforms, Grid, Log, PointCloud, RawImage, SceneUpdate
from google.protobuf import descriptor_pb2
from google.protobuf.message import DecodeError

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"

Js = dict[str, Any]

NUMBER: Js = {"type": "number"}
INTEGER: Js = {"type": "integer"}
UINT32: Js = {"type": "integer", "minimum": 0, "maximum": 4294967295}
UINT64: Js = {"type": "integer", "minimum": 0}
STRING: Js = {"type": "string"}
BOOLEAN: Js = {"type": "boolean"}
BYTES: Js = {"type": "string", "contentEncoding": "base64"}
_NSEC: Js = {"type": "integer", "minimum": 0, "maximum": 999999999}
TIME: Js = {
    "title": "time",
    "type": "object",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": _NSEC},
    "required": ["sec", "nsec"],
}
DURATION: Js = {
    "title": "duration",
    "type": "object",
    "properties": {"sec": INTEGER, "nsec": _NSEC},
    "required": ["sec", "nsec"],
}

#: protobuf field type (``FieldDescriptorProto.Type``) -> its JSON form; 11 (a message) and 14 (an enum) are named
_SCALAR: dict[int, Js] = {
    1: NUMBER,  # double
    2: NUMBER,  # float
    3: INTEGER,  # int64
    4: UINT64,  # uint64
    5: INTEGER,  # int32
    6: UINT64,  # fixed64
    7: UINT32,  # fixed32
    8: BOOLEAN,
    9: STRING,
    12: BYTES,
    13: UINT32,  # uint32
    15: INTEGER,  # sfixed32
    16: INTEGER,  # sfixed64
    17: INTEGER,  # sint32
    18: INTEGER,  # sint64
}
_MESSAGE, _ENUM, _REPEATED = 11, 14, 3
_WELL_KNOWN: dict[str, Js] = {".google.protobuf.Timestamp": TIME, ".google.protobuf.Duration": DURATION}


class _Descriptors:
    """The messages and enums of a ``FileDescriptorSet`` (read with
    protobuf's own ``descriptor_pb2``), by full name (``.foxglove.Pose``): a
    message's fields as (name, label, type, type name), an enum's values as
    (name, number)."""

    def __init__(self, data: bytes) -> None:
        self.messages: dict[str, list[tuple[str, int, int, str]]] = {}
        self.enums: dict[str, list[tuple[str, int]]] = {}
        try:
            files = descriptor_pb2.FileDescriptorSet.FromString(data).file
        except DecodeError as err:
            raise ValueError(f"protobuf descriptor: {err}") from None
        for f in files:
            scope = f".{f.package}" if f.package else ""
            for m in f.message_type:
                self._message(scope, m)
            for e in f.enum_type:
                self._enum(scope, e)

    def _message(self, scope: str, m: Any) -> None:
        name = f"{scope}.{m.name}"
        self.messages[name] = [(f.name, f.label, f.type, f.type_name) for f in m.field]
        for nested in m.nested_type:
            self._message(name, nested)
        for e in m.enum_type:
            self._enum(name, e)

    def _enum(self, scope: str, e: Any) -> None:
        self.enums[f"{scope}.{e.name}"] = [(v.name, v.number) for v in e.value]

    def schema(self, name: str, description: str = "", within: tuple[str, ...] = ()) -> Js:
        """The JSON Schema of message ``name``, nested types inline."""
        if name in _WELL_KNOWN:
            return _WELL_KNOWN[name]
        if name in within:
            raise ValueError(f"protobuf descriptor: {name} contains itself")
        props: dict[str, Js] = {}
        for field, label, tp, type_name in self.messages[name]:
            if tp == _MESSAGE:
                one = self.schema(type_name, within=(*within, name))
            elif tp == _ENUM:
                one = {
                    "title": type_name[1:],
                    "oneOf": [{"title": k, "const": v} for k, v in self.enums[type_name]],
                }
            else:
                one = _SCALAR[tp]
            props[field] = {"type": "array", "items": one} if label == _REPEATED else one
        out: Js = {"title": name[1:], "type": "object", "properties": props, "required": list(props)}
        if description:
            out["description"] = description
        return out


def _sdk_schema(cls: Any) -> Js:
    """``cls``'s (a :mod:`foxglove.messages` type) schema as a JSON Schema,
    described by the first paragraph of its docstring."""
    sdk = cls.get_schema()
    if sdk.encoding != "protobuf":
        raise ValueError(f"{sdk.name}: foxglove-sdk schema in {sdk.encoding!r}, expected 'protobuf'")
    description = (cls.__doc__ or "").strip().split("\n\n")[0]
    return _Descriptors(sdk.data).schema(f".{sdk.name}", description)


#: schema name -> JSON Schema, for every type the viewer sends
SCHEMAS: dict[str, Js] = {
    s["title"]: s for s in map(_sdk_schema, (SceneUpdate, FrameTransforms, PointCloud, Grid, RawImage, Log))
}


def schema_bytes(name: str) -> bytes:
    """The schema text of ``name`` as a channel carries it."""
    return json.dumps(SCHEMAS[name], sort_keys=True, separators=(",", ":")).encode()
