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
        "indexes": "vertices" in an array: its values index that field's rows
    {"range": {"of": T, "min": lo, "max": hi, "min_exclusive": bool}}
                                            T (a number, or each component of a
                                            vec3) within [lo, hi]; null: unbounded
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
from sarw_edge.protocol.fieldcodec import JSON, QUAT_EXACT
from sarw_edge.protocol.frames import REGISTRY, Frame, Header, RegionCode
from sarw_edge.protocol.structcodec import codec_for
from sarw_edge.protocol.types import ArraySpec, Bound, QuatSpec

SCHEMA_FORMAT = 1


class _Walker:
    def __init__(self) -> None:
        self.structs: dict[str, Any] = {}
        self.enums: dict[str, Any] = {}

    def type_of(self, tp: Any) -> Any:
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            base, *meta = typing.get_args(tp)
            got: Any = None
            for m in meta:
                if isinstance(m, ArraySpec):
                    got = {
                        "array": {
                            "dtypes": list(m.dtypes),
                            "shapes": [list(s) for s in m.shapes],
                            "limit": m.limit,
                            **({"indexes": m.indexes} if m.indexes else {}),
                        }
                    }
                elif isinstance(m, QuatSpec):
                    got = {"quat_xyzw": {"tol": m.tol}}
                elif m == "vec3":
                    got = {"vec3": True}
                if got is not None:
                    break
            if got is None:
                got = self.type_of(base)
            for m in meta:
                if isinstance(m, Bound):
                    got = {"range": {"of": got, "min": m.lo, "max": m.hi, "min_exclusive": m.lo_open}}
            return got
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


SPEC_BEGIN = "<!-- generated:tables:begin (tools/gen_protocol.py) -->"
SPEC_END = "<!-- generated:tables:end -->"


def type_text(tp: Any) -> str:
    """A schema type in the compact notation of the SPEC's tables."""
    if isinstance(tp, str):
        return tp
    ((kind, arg),) = tp.items()
    if kind == "vec3":
        return "vec3"
    if kind == "quat_xyzw":
        return "quat_xyzw"
    if kind == "floats":
        return f"float[{arg}]"
    if kind == "range":
        lo = "-inf" if arg["min"] is None else f"{arg['min']:g}"
        hi = "inf" if arg["max"] is None else f"{arg['max']:g}"
        opening = "(" if arg["min_exclusive"] or arg["min"] is None else "["
        return f"{type_text(arg['of'])} in {opening}{lo}, {hi}{')' if arg['max'] is None else ']'}"
    if kind == "array":
        shapes = " or ".join("(" + ", ".join("n" if d is None else str(d) for d in sh) + ")" for sh in arg["shapes"])
        bound = f", {arg['limit']}" if arg["limit"] else ""
        idx = f", indexes `{arg['indexes']}`" if arg.get("indexes") else ""
        return f"array {'/'.join(arg['dtypes'])} {shapes}{bound}{idx}"
    if kind == "list":
        return f"list[{type_text(arg)}]"
    if kind == "map":
        return f"map[str, {type_text(arg)}]"
    if kind == "optional":
        return f"{type_text(arg)} or null"
    return str(arg)  # struct and enum names


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def spec_tables() -> str:
    """The generated part of ``protocols/SPEC.md``: streams, frames, structs, enums."""
    sch = build()
    out = ["### Streams (`keys.STREAMS`)", "", "| stream | key | frames |", "| --- | --- | --- |"]
    for name, st in sch["streams"].items():
        frames = ", ".join(f"`{f}`" for f in st["schemas"]) or "liveliness token (no payload)"
        out.append(f"| `{name}` | `{st['key']}` | {frames} |")
    out += ["", "### Frames (`frames.REGISTRY`)", ""]
    out += ["Every frame map also holds `header` (above). Fields marked * are required; others show their default.", ""]
    for name, fr in sch["frames"].items():
        version = ".".join(map(str, fr["version"]))
        out.append(f"#### `{name}` v{version} ({fr['class']})")
        out.append("")
        if fr["doc"]:
            out += [fr["doc"], ""]
        streams = ", ".join(f"`{s}`" for s in fr["streams"]) or "none (request payload or reply only)"
        out += [f"Streams: {streams}.", ""]
        out += _field_table(fr["fields"])
    out += ["### Structs", ""]
    for name, body in sch["structs"].items():
        out.append(f"#### {name}")
        out.append("")
        if body["doc"]:
            out += [body["doc"], ""]
        out += _field_table(body["fields"])
    out += ["### Enums", "", "| enum | wire kind | values |", "| --- | --- | --- |"]
    for name, en in sch["enums"].items():
        values = ", ".join(f"`{json.dumps(v)}` ({k})" for k, v in en["values"].items())
        out.append(f"| {name} | {en['kind']} | {values} |")
    return "\n".join(out) + "\n"


def _field_table(fields: list[dict[str, Any]]) -> list[str]:
    rows = ["| field | type | default |", "| --- | --- | --- |"]
    for f in fields:
        default = "*" if f["required"] else _cell(json.dumps(f["default"], sort_keys=True, separators=(",", ":")))
        rows.append(f"| `{f['name']}` | {_cell(type_text(f['type']))} | {default} |")
    return [*rows, ""]


def splice_spec(text: str) -> str:
    """``text`` (SPEC.md) with its generated section replaced by :func:`spec_tables`."""
    head, sep, rest = text.partition(SPEC_BEGIN)
    _old, sep2, tail = rest.partition(SPEC_END)
    if not sep or not sep2:
        raise ValueError(f"SPEC.md lacks the markers {SPEC_BEGIN!r} ... {SPEC_END!r}")
    return f"{head}{SPEC_BEGIN}\n\n{spec_tables()}\n{SPEC_END}{tail}"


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
