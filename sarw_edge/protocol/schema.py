"""The machine-readable schema of the wire protocol, built from the frame registry.

:func:`build` walks :data:`~sarw_edge.protocol.frames.REGISTRY` and the key
table :data:`~sarw_edge.protocol.keys.STREAMS` and returns one JSON-ready map;
:func:`render` gives its text as committed in ``protocols/schema.json``
(``tools/gen_protocol.py`` writes it, and a test checks the committed file is
what this module renders, so the file never drifts from the code).

Type notation (the ``type`` of every field)::

    "str" | "float" | "int" | "bool" | "bytes"
    {"vec3": true}                          3 finite floats
    {"quat_xyzw": {"tol": 0.01}}            4 floats, unit norm within tol
    {"floats": n}                           n finite floats
    {"array": {"dtypes": [...], "shapes": [[null, 3]], "limit": "points"}}
    {"list": T}  {"map": T} (string keys)  {"optional": T}
    {"struct": "Pose"}  (in "structs")      {"enum": "AgentKind"} (in "enums")
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import types
import typing
from enum import Enum
from typing import Any

from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import DEFAULT_LIMITS, ENCODING_PREFIX, INT_MAX, INT_MIN, to_json
from sarw_edge.protocol.fieldcodec import JSON, QUAT_EXACT, codec_for
from sarw_edge.protocol.frames import REGISTRY, Frame, Header, RegionCode
from sarw_edge.protocol.types import ArraySpec, QuatSpec

SCHEMA_FORMAT = 1


class _Walker:
    def __init__(self) -> None:
        self.structs: dict[str, Any] = {}
        self.enums: dict[str, Any] = {}

    def type_of(self, tp: Any) -> Any:
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            base, *meta = typing.get_args(tp)
            for m in meta:
                if isinstance(m, ArraySpec):
                    return {
                        "array": {
                            "dtypes": list(m.dtypes),
                            "shapes": [list(s) for s in m.shapes],
                            "limit": m.limit,
                        }
                    }
                if isinstance(m, QuatSpec):
                    return {"quat_xyzw": {"tol": m.tol}}
                if m == "vec3":
                    return {"vec3": True}
            return self.type_of(base)
        if origin in (typing.Union, types.UnionType):
            (arg,) = [a for a in typing.get_args(tp) if a is not type(None)]
            return {"optional": self.type_of(arg)}
        if origin is list:
            return {"list": self.type_of(typing.get_args(tp)[0])}
        if origin is dict:
            return {"map": self.type_of(typing.get_args(tp)[1])}
        if origin is tuple:
            return {"floats": len(typing.get_args(tp))}
        if isinstance(tp, type):
            if issubclass(tp, Enum):
                self.enums[tp.__name__] = {
                    "kind": "str" if issubclass(tp, str) else "int",
                    "values": {m.name: m.value for m in tp},
                }
                return {"enum": tp.__name__}
            if dataclasses.is_dataclass(tp):
                if tp.__name__ not in self.structs:
                    self.structs[tp.__name__] = {}  # placeholder: recursion
                    self.structs[tp.__name__] = self.struct(tp)
                return {"struct": tp.__name__}
            for simple in (str, float, bool, int, bytes):
                if tp is simple:
                    return simple.__name__
        raise TypeError(f"no schema notation for {tp!r}")

    def struct(self, cls: type) -> dict[str, Any]:
        hints = typing.get_type_hints(cls, include_extras=True)
        fields = []
        for f in dataclasses.fields(cls):
            if f.name == "header" and issubclass(cls, Frame):
                continue
            entry: dict[str, Any] = {"name": f.name, "type": self.type_of(hints[f.name])}
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                entry["required"] = True
            else:
                value = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
                entry["required"] = False
                entry["default"] = _plain_default(hints[f.name], value, f"{cls.__name__}.{f.name}")
            fields.append(entry)
        return {"doc": _doc(cls), "fields": fields}


def _plain_default(tp: Any, value: Any, where: str) -> Any:
    _dec, enc = codec_for(tp, where)
    return value if enc is None or value is None else json.loads(json.dumps(enc(value, JSON)))


def _doc(cls: type) -> str:
    doc = inspect.getdoc(cls) or ""
    if doc.startswith(f"{cls.__name__}(") or cls.__doc__ is None:  # dataclass's generated signature
        return ""
    return " ".join(doc.split())


def build() -> dict[str, Any]:
    """The whole schema as JSON-ready values (deterministic: sorted by name)."""
    walker = _Walker()
    frames = {}
    for name in sorted(REGISTRY):
        cls = REGISTRY[name]
        body = walker.struct(cls)
        carried_by = [s for s, (_t, schemas) in keys.STREAMS.items() if name in schemas]
        frames[name] = {
            "class": cls.__name__,
            "version": list(cls.VERSION),
            "encoding": f"{ENCODING_PREFIX};sarw.{name}.v{cls.VERSION[0]}",
            "doc": body["doc"],
            "streams": sorted(carried_by),
            "fields": body["fields"],
        }
    walker.type_of(RegionCode)  # the values of VptRegions' grid and floor
    header = walker.struct(Header)
    header["fields"] = [
        {"name": "schema", "type": "str", "required": True},
        {"name": "version", "type": {"list": "int"}, "required": True},
        *header["fields"],
    ]
    streams: dict[str, Any] = {}
    for stream, (template, schemas) in keys.STREAMS.items():
        streams[stream] = {
            "key": f"{keys.ROOT}/{{workspace}}/{template}",
            "ids": [part[1:-1] for part in template.split("/") if part.startswith("{")],
            "schemas": list(schemas),
        }
    limits = {f.name: getattr(DEFAULT_LIMITS, f.name) for f in dataclasses.fields(DEFAULT_LIMITS)}
    return {
        "format": SCHEMA_FORMAT,
        "encoding": {
            "msgpack": f"{ENCODING_PREFIX};sarw.<schema>.v<major>",
            "array_msgpack": {"dtype": "str", "shape": {"list": "int"}, "data": "bytes"},
            "array_json": {"dtype": "str", "shape": {"list": "int"}, "b64": "str"},
            "bytes_json": {"b64": "str"},
            "int_range": [INT_MIN, INT_MAX],
            "quat_exact": QUAT_EXACT,
        },
        "id_pattern": keys._ID.pattern,
        "header": header,
        "limits": limits,
        "streams": dict(sorted(streams.items())),
        "frames": frames,
        "structs": dict(sorted(walker.structs.items())),
        "enums": dict(sorted(walker.enums.items())),
    }


def render() -> str:
    """The text of ``protocols/schema.json``: 2-space indented, sorted keys, newline at end."""
    return json.dumps(build(), indent=2, sort_keys=True) + "\n"


def generated_files() -> dict[str, bytes]:
    """Every generated file under ``protocols/`` (path relative to it -> content):
    ``schema.json`` and, for every example frame, ``vectors/<schema>.msgpack`` and
    ``vectors/<schema>.json`` (canonical JSON, newline at end)."""
    from sarw_edge.protocol.codec import encode
    from sarw_edge.protocol.examples import examples

    out = {"schema.json": render().encode()}
    for name, frame in examples().items():
        out[f"vectors/{name}.msgpack"] = encode(frame)
        out[f"vectors/{name}.json"] = (to_json(frame) + "\n").encode()
    return out
