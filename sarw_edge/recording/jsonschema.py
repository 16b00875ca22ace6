"""JSON Schemas of the wire frames, generated from the protocol's
machine-readable schema (``protocols/schema.json``, which
:func:`sarw_edge.protocol.schema.build` renders and a test keeps in step).

A recording's raw channel carries a frame's own msgpack bytes; its schema
describes that frame's canonical JSON form (the same map, with arrays and
bytes as base64: ``protocols/SPEC.md``), so a reader that decodes the
msgpack and converts it to canonical JSON can check it with any JSON Schema
tool. Unknown fields are allowed, as the codec allows them (a newer minor
version decodes).
"""

from __future__ import annotations

import json
from functools import cache
from typing import Any

from sarw_edge.errors import ConfigError

Js = dict[str, Any]

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "msgpack"
DIALECT = "https://json-schema.org/draft/2020-12/schema"


def schema_name(frame_schema: str) -> str:
    """The name of a frame type's schema in a recording (``sarw.head_pose``)."""
    return f"sarw.{frame_schema}"


@cache
def _protocol() -> Js:
    from sarw_edge.protocol.schema import build

    doc: Js = build()
    return doc


def _number_array(n: int) -> Js:
    return {"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n}


_B64 = {"type": "string", "contentEncoding": "base64"}


def _type(t: Any, enums: Js) -> Js:
    if isinstance(t, str):
        simple = {"str": "string", "float": "number", "int": "integer", "bool": "boolean"}
        if t in simple:
            return {"type": simple[t]}
        if t == "bytes":
            return {"type": "object", "properties": {"b64": _B64}, "required": ["b64"]}
        raise ConfigError(f"protocol schema: unknown field type {t!r}", field="type")
    ((tag, arg),) = t.items()
    if tag == "range":  # a number, or each component of a vector, within bounds
        bounds: Js = {}
        if arg["min"] is not None:
            bounds["exclusiveMinimum" if arg["min_exclusive"] else "minimum"] = arg["min"]
        if arg["max"] is not None:
            bounds["maximum"] = arg["max"]
        inner = _type(arg["of"], enums)
        if inner.get("type") == "array":
            return {**inner, "items": {**inner["items"], **bounds}}
        return {**inner, **bounds}
    if tag == "vec3":
        return _number_array(3)
    if tag == "quat_xyzw":
        return _number_array(4)
    if tag == "floats":
        return _number_array(int(arg))
    if tag == "array":
        ranks = sorted({len(s) for s in arg["shapes"]})
        return {
            "type": "object",
            "properties": {
                "dtype": {"enum": list(arg["dtypes"])},
                "shape": {
                    "type": "array",
                    "items": {"type": "integer", "minimum": 0},
                    "minItems": ranks[0],
                    "maxItems": ranks[-1],
                },
                "b64": _B64,
            },
            "required": ["dtype", "shape", "b64"],
        }
    if tag == "list":
        return {"type": "array", "items": _type(arg, enums)}
    if tag == "map":
        return {"type": "object", "additionalProperties": _type(arg, enums)}
    if tag == "optional":
        return {"anyOf": [_type(arg, enums), {"type": "null"}]}
    if tag == "struct":
        return {"$ref": f"#/$defs/{arg}"}
    if tag == "enum":
        return {"enum": list(enums[arg]["values"].values())}
    raise ConfigError(f"protocol schema: unknown field type {tag!r}", field="type")


def _object(fields: list[Js], enums: Js, doc: str = "") -> Js:
    props = {f["name"]: _type(f["type"], enums) for f in fields}
    for f in fields:
        if not f["required"]:
            props[f["name"]]["default"] = f["default"]
    out: Js = {"type": "object", "properties": props, "required": [f["name"] for f in fields if f["required"]]}
    if doc:
        out["description"] = doc
    return out


@cache
def frame_schema(frame_schema_name: str) -> Js:
    """The JSON Schema of one frame type (by its protocol name, e.g. ``head_pose``)."""
    proto = _protocol()
    frame = proto["frames"].get(frame_schema_name)
    if frame is None:
        raise ConfigError(f"frame schema {frame_schema_name!r}: not in the protocol", field="schema")
    enums = proto["enums"]
    header = _object(proto["header"]["fields"], enums, proto["header"]["doc"])
    header["properties"]["schema"] = {"const": frame_schema_name}
    header["properties"]["version"] = {
        "type": "array",
        "items": {"type": "integer"},
        "minItems": 2,
        "maxItems": 2,
        "prefixItems": [{"const": frame["version"][0]}, {"type": "integer"}],
    }
    body = _object(frame["fields"], enums, frame["doc"])
    body["properties"] = {"header": {"$ref": "#/$defs/Header"}, **body["properties"]}
    body["required"] = ["header", *body["required"]]
    defs = {"Header": header}
    defs.update({name: _object(s["fields"], enums, s["doc"]) for name, s in proto["structs"].items()})
    return {
        "$schema": DIALECT,
        "title": schema_name(frame_schema_name),
        "$comment": f"sarw frame {frame['class']} v{frame['version'][0]}.{frame['version'][1]}: msgpack on the wire, "
        "checked here in its canonical JSON form",
        **body,
        "$defs": defs,
    }


def frame_schema_bytes(frame_schema_name: str) -> bytes:
    return json.dumps(frame_schema(frame_schema_name), sort_keys=True, separators=(",", ":")).encode()
