"""A slow, independent reference decoder: the oracle for the fast codec.

It reads ``protocols/schema.json`` (not the codec's compiled tables) and walks
plain ``msgpack.unpackb`` output by hand, checking every rule of
``protocols/SPEC.md`` on the way. It returns a normalised plain tree: arrays as
``("array", dtype, shape, bytes)``, vectors as tuples of floats, enums as their
values, so two trees compare with ``==``.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path
from typing import Any

import msgpack

SCHEMA_PATH = Path(__file__).resolve().parents[2] / "protocols" / "schema.json"


class RefError(Exception):
    """The reference decoder refuses the input."""


def load_schema() -> dict[str, Any]:
    return json.loads(SCHEMA_PATH.read_text())


def ref_decode(data: bytes, schema: dict[str, Any]) -> dict[str, Any]:
    obj = msgpack.unpackb(data, raw=False, strict_map_key=False)
    return ref_plain(obj, schema)


def ref_plain(obj: Any, schema: dict[str, Any]) -> dict[str, Any]:
    """Check and normalise a decoded frame map (from msgpack or JSON)."""
    if not isinstance(obj, dict):
        raise RefError("frame is not a map")
    header = obj.get("header")
    if not isinstance(header, dict):
        raise RefError("header is not a map")
    name = header.get("schema")
    if name not in schema["frames"]:
        raise RefError(f"unknown schema {name!r}")
    spec = schema["frames"][name]
    version = header.get("version")
    if not (isinstance(version, list) and len(version) == 2 and all(type(v) is int for v in version)):
        raise RefError("bad version")
    if version[0] != spec["version"][0]:
        raise RefError("unknown major")
    out_header = {"schema": name, "version": list(spec["version"])}
    for f in schema["header"]["fields"][2:]:
        out_header[f["name"]] = _value(header.get(f["name"], f.get("default")), f["type"], schema, f["name"])
    out = {"header": out_header}
    out.update(_fields(obj, spec["fields"], schema))
    return out


def _fields(obj: dict[str, Any], fields: list[dict[str, Any]], schema: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for f in fields:
        if f["name"] in obj:
            out[f["name"]] = _value(obj[f["name"]], f["type"], schema, f["name"])
        elif f["required"]:
            raise RefError(f"missing {f['name']}")
        else:
            out[f["name"]] = _value(f["default"], f["type"], schema, f["name"])
    for f in fields:  # an index array's values must name rows of its sibling
        tp = f["type"]
        if isinstance(tp, dict) and "array" in tp and tp["array"].get("indexes"):
            import numpy as np

            _, dtype, _shape, data = out[f["name"]]
            rows = out[tp["array"]["indexes"]][2][0]
            idx = np.frombuffer(data, dtype=dtype)
            if idx.size and (idx.min() < 0 or idx.max() >= rows):
                raise RefError(f"{f['name']}: index outside [0, {rows})")
    return out


def _float(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise RefError(f"{where}: not a number")
    x = float(v)
    if math.isnan(x) or math.isinf(x):
        raise RefError(f"{where}: not finite")
    return x


def _value(v: Any, tp: Any, schema: dict[str, Any], where: str) -> Any:
    if tp == "str":
        if not isinstance(v, str):
            raise RefError(f"{where}: not a str")
        return v
    if tp == "float":
        return _float(v, where)
    if tp == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise RefError(f"{where}: not an int")
        return v
    if tp == "bool":
        if not isinstance(v, bool):
            raise RefError(f"{where}: not a bool")
        return v
    if tp == "bytes":
        if isinstance(v, dict) and set(v) == {"b64"}:
            v = base64.b64decode(v["b64"], validate=True)
        if not isinstance(v, bytes):
            raise RefError(f"{where}: not bytes")
        return v
    ((kind, arg),) = tp.items()
    if kind == "range":
        got = _value(v, arg["of"], schema, where)
        lo, hi = arg["min"], arg["max"]
        for x in got if isinstance(got, tuple) else (got,):
            if lo is not None and (x <= lo if arg["min_exclusive"] else x < lo):
                raise RefError(f"{where}: {x} below {lo}")
            if hi is not None and x > hi:
                raise RefError(f"{where}: {x} above {hi}")
        return got
    if kind in ("vec3", "floats", "quat_xyzw"):
        n = 3 if kind == "vec3" else 4 if kind == "quat_xyzw" else arg
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise RefError(f"{where}: not {n} numbers")
        q = tuple(_float(x, where) for x in v)
        if kind == "quat_xyzw":
            norm = math.sqrt(sum(x * x for x in q))
            if abs(norm - 1.0) > arg["tol"]:
                raise RefError(f"{where}: not a unit quaternion")
            if abs(sum(x * x for x in q) - 1.0) > schema["encoding"]["quat_exact"]:
                q = tuple(x / norm for x in q)
        return q
    if kind == "optional":
        return None if v is None else _value(v, arg, schema, where)
    if kind == "list":
        if not isinstance(v, (list, tuple)):
            raise RefError(f"{where}: not a list")
        return [_value(x, arg, schema, where) for x in v]
    if kind == "map":
        if not isinstance(v, dict) or not all(isinstance(k, str) for k in v):
            raise RefError(f"{where}: not a map with str keys")
        return {k: _value(x, arg, schema, where) for k, x in v.items()}
    if kind == "enum":
        enum = schema["enums"][arg]
        if v not in list(enum["values"].values()) or isinstance(v, bool):
            raise RefError(f"{where}: not one of {arg}")
        return v
    if kind == "struct":
        if not isinstance(v, dict):
            raise RefError(f"{where}: not a map")
        return _fields(v, schema["structs"][arg]["fields"], schema)
    if kind == "array":
        if not isinstance(v, dict):
            raise RefError(f"{where}: array is not a map")
        dtype, shape = v.get("dtype"), v.get("shape")
        if dtype not in arg["dtypes"]:
            raise RefError(f"{where}: dtype {dtype!r}")
        if not isinstance(shape, list) or not all(type(n) is int and n >= 0 for n in shape):
            raise RefError(f"{where}: shape")
        if not any(
            len(s) == len(shape) and all(a is None or a == b for a, b in zip(s, shape, strict=True))
            for s in arg["shapes"]
        ):
            raise RefError(f"{where}: shape {shape} not allowed")
        data = v["data"] if "data" in v else base64.b64decode(v["b64"], validate=True)
        itemsize = int(dtype[2:]) if dtype[1] in "fiu" else 1
        count = 1
        for n in shape:
            count *= n
        if len(data) != count * itemsize:
            raise RefError(f"{where}: {len(data)} bytes for {dtype} {shape}")
        if dtype[1] == "f":
            import numpy as np

            if not np.isfinite(np.frombuffer(data, dtype=dtype)).all():
                raise RefError(f"{where}: not finite")
        return ("array", dtype, tuple(shape), bytes(data))
    raise RefError(f"{where}: unknown type {tp!r}")


def normalise(plain: Any) -> Any:
    """A codec ``to_plain`` tree in the reference's normal form (for ``==``)."""
    if isinstance(plain, dict):
        if set(plain) == {"dtype", "shape", "data"}:
            return ("array", plain["dtype"], tuple(plain["shape"]), bytes(plain["data"]))
        return {k: normalise(v) for k, v in plain.items()}
    if isinstance(plain, tuple):
        return tuple(normalise(x) for x in plain)
    if isinstance(plain, list):
        return [normalise(x) for x in plain]
    return plain
