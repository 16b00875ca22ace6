"""msgpack codec and canonical JSON form of every frame, with strict validation.

Wire form (msgpack map; the same structure is the canonical JSON)::

    {"header": {"schema": "head_pose", "version": [1, 0], "stamp": 12.5,
                "frame_id": "map", "source": "dev/node", "seq": 7},
     "human_id": "h1", "pose": {"position": [..], "orientation": [..]}, ...}

Arrays are ``{"dtype": "<f4", "shape": [n, 3], "data": <bin>}`` in msgpack and
``{"dtype": "<f4", "shape": [n, 3], "b64": "..."}`` in canonical JSON. Unknown
fields are ignored (forward compatible); an unknown schema or major version is
refused. Every decode error is a :class:`~sarw_edge.errors.ProtocolError`
naming the field.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any, TypeVar, cast

import msgpack
import numpy as np

from sarw_edge.errors import DecodeError, ProtocolError, ValidationError, VersionError
from sarw_edge.protocol.frames import REGISTRY, Frame, Header
from sarw_edge.protocol.types import ArraySpec, QuatSpec

F = TypeVar("F", bound=Frame)

ENCODING_PREFIX = "application/msgpack"


@dataclass(frozen=True)
class Limits:
    """Upper bounds applied on decode (a node can pass tighter ones)."""

    max_points: int = 4_000_000
    max_vertices: int = 2_000_000
    max_faces: int = 2_000_000
    max_pixels: int = 4096 * 4096
    max_array_bytes: int = 128 * 1024 * 1024
    max_bytes: int = 256 * 1024 * 1024
    max_items: int = 1_000_000
    max_str: int = 1 << 20

    def bound(self, limit: str | None) -> int | None:
        if limit is None:
            return None
        return int(getattr(self, f"max_{limit}"))


DEFAULT_LIMITS = Limits()

# A converter turns a wire value (already msgpack-decoded) into the Python value,
# validating it; ``path`` names the field for errors.
Decoder = Callable[[Any, str, Limits], Any]
Encoder = Callable[[Any, bool], Any]  # (value, json_form) -> plain value


# --------------------------------------------------------------------------- scalars


def _dec_float(v: Any, path: str, _lim: Limits) -> float:
    if type(v) is float:
        if math.isfinite(v):
            return v
        raise ValidationError(path, "a finite number", v, cause=f"nonfinite:{path}")
    if type(v) is int:
        return float(v)
    raise ValidationError(path, "a number", type(v).__name__)


def _dec_int(v: Any, path: str, _lim: Limits) -> int:
    if type(v) is int:
        return v
    raise ValidationError(path, "an integer", type(v).__name__)


def _dec_bool(v: Any, path: str, _lim: Limits) -> bool:
    if type(v) is bool:
        return v
    raise ValidationError(path, "a boolean", type(v).__name__)


def _dec_str(v: Any, path: str, lim: Limits) -> str:
    if type(v) is not str:
        raise ValidationError(path, "a string", type(v).__name__)
    if len(v) > lim.max_str:
        raise ValidationError(path, f"at most {lim.max_str} characters", len(v), cause=f"limit:{path}")
    return v


def _dec_bytes(v: Any, path: str, lim: Limits) -> bytes:
    if type(v) is str:  # canonical JSON carries bytes as {"b64": ...} or a base64 string
        v = _b64(v, path)
    elif isinstance(v, dict) and set(v) == {"b64"}:
        v = _b64(v["b64"], path)
    if type(v) is not bytes:
        raise ValidationError(path, "bytes", type(v).__name__)
    if len(v) > lim.max_array_bytes:
        raise ValidationError(path, f"at most {lim.max_array_bytes} bytes", len(v), cause=f"limit:{path}")
    return v


def _enc_bytes(v: bytes, as_json: bool) -> Any:
    return {"b64": base64.b64encode(v).decode("ascii")} if as_json else bytes(v)


def _b64(v: Any, path: str) -> bytes:
    if type(v) is not str:
        raise ValidationError(path, "base64 text", type(v).__name__)
    try:
        return base64.b64decode(v, validate=True)
    except (ValueError, TypeError) as err:
        raise ValidationError(path, "base64 text", v[:40]) from err


def _ident(v: Any, _as_json: bool) -> Any:
    return v


def _enc_float(v: Any, _as_json: bool) -> float:
    return float(v)


def _enc_floats(v: Any, _as_json: bool) -> list[float]:
    return [float(x) for x in v]


def _enc_int(v: Any, _as_json: bool) -> int:
    return int(v)


# --------------------------------------------------------------------------- arrays


def _array_decoder(spec: ArraySpec) -> Decoder:
    allowed = set(spec.dtypes)

    def dec(v: Any, path: str, lim: Limits) -> np.ndarray[Any, Any]:
        if not isinstance(v, dict):
            raise ValidationError(path, "an array {dtype, shape, data}", type(v).__name__)
        dtype = v.get("dtype")
        shape = v.get("shape")
        if dtype not in allowed:
            raise ValidationError(f"{path}.dtype", f"one of {sorted(allowed)}", dtype)
        if not isinstance(shape, list) or not all(type(n) is int and n >= 0 for n in shape):
            raise ValidationError(f"{path}.shape", "a list of non-negative integers", shape)
        if not any(_shape_ok(shape, s) for s in spec.shapes):
            raise ValidationError(f"{path}.shape", f"one of {_show_shapes(spec.shapes)}", shape)
        if "data" in v:
            data = v["data"]
            if type(data) is not bytes:
                raise ValidationError(f"{path}.data", "bytes", type(data).__name__)
        elif "b64" in v:
            data = _b64(v["b64"], f"{path}.b64")
        else:
            raise ValidationError(path, "a 'data' or 'b64' member", sorted(v))
        bound = lim.bound(spec.limit)
        if spec.limit == "pixels":
            n = int(np.prod(shape[:2])) if shape else 0
        else:
            n = shape[0] if shape else 0
        if bound is not None and n > bound:
            raise ValidationError(path, f"at most {bound} {spec.limit}", n, cause=f"limit:{path}")
        dt = np.dtype(dtype)
        expected = int(np.prod(shape, dtype=np.int64)) * dt.itemsize
        if expected > lim.max_array_bytes:
            raise ValidationError(path, f"at most {lim.max_array_bytes} bytes", expected, cause=f"limit:{path}")
        if len(data) != expected:
            raise ValidationError(
                f"{path}.data",
                f"{expected} bytes for {dtype} {shape}",
                f"{len(data)} bytes",
                cause=f"length:{path}",
            )
        arr = np.frombuffer(data, dtype=dt).reshape(shape)
        if dt.kind == "f" and arr.size and not np.isfinite(arr).all():
            raise ValidationError(path, "finite values", "NaN or infinity", cause=f"nonfinite:{path}")
        return arr

    return dec


def _shape_ok(shape: list[int], spec: tuple[int | None, ...]) -> bool:
    return len(shape) == len(spec) and all(s is None or s == n for n, s in zip(shape, spec, strict=True))


def _show_shapes(shapes: tuple[tuple[int | None, ...], ...]) -> str:
    return " or ".join("(" + ", ".join("n" if s is None else str(s) for s in sh) + ")" for sh in shapes)


def _array_encoder(spec: ArraySpec) -> Encoder:
    def enc(v: Any, as_json: bool) -> Any:
        arr = np.asarray(v)
        dt = arr.dtype.newbyteorder("<") if arr.dtype.byteorder == ">" else arr.dtype
        if dt.str not in spec.dtypes:
            # convert to the first accepted dtype of the same kind, else the first one
            target = next((d for d in spec.dtypes if np.dtype(d).kind == arr.dtype.kind), spec.dtypes[0])
            dt = np.dtype(target)
        arr = np.ascontiguousarray(arr, dtype=dt)
        raw = arr.tobytes()
        out: dict[str, Any] = {"dtype": dt.str, "shape": list(arr.shape)}
        if as_json:
            out["b64"] = base64.b64encode(raw).decode("ascii")
        else:
            out["data"] = raw
        return out

    return enc


# --------------------------------------------------------------------------- composites


def _quat_decoder(spec: QuatSpec) -> Decoder:
    def dec(v: Any, path: str, lim: Limits) -> tuple[float, float, float, float]:
        q = _fixed_floats(v, 4, path, lim)
        n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        if abs(n - 1.0) > spec.tol:
            raise ValidationError(
                path, f"a unit quaternion (norm within {spec.tol} of 1)", f"norm {n:.6g}", cause=f"quat:{path}"
            )
        if n == 1.0:
            return (q[0], q[1], q[2], q[3])
        return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)

    return dec


def _fixed_floats(v: Any, n: int, path: str, lim: Limits) -> Any:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise ValidationError(path, f"{n} numbers", v)
    return tuple(_dec_float(x, f"{path}[{i}]", lim) for i, x in enumerate(v))


def _list_decoder(item: Decoder) -> Decoder:
    def dec(v: Any, path: str, lim: Limits) -> list[Any]:
        if not isinstance(v, list):
            raise ValidationError(path, "a list", type(v).__name__)
        if len(v) > lim.max_items:
            raise ValidationError(path, f"at most {lim.max_items} items", len(v), cause=f"limit:{path}")
        return [item(x, f"{path}[{i}]", lim) for i, x in enumerate(v)]

    return dec


def _list_encoder(item: Encoder) -> Encoder:
    if item is _ident:
        return lambda v, j: list(v)
    return lambda v, j: [item(x, j) for x in v]


def _dict_decoder(item: Decoder) -> Decoder:
    def dec(v: Any, path: str, lim: Limits) -> dict[str, Any]:
        if not isinstance(v, dict):
            raise ValidationError(path, "a map", type(v).__name__)
        if len(v) > lim.max_items:
            raise ValidationError(path, f"at most {lim.max_items} items", len(v), cause=f"limit:{path}")
        out = {}
        for k, x in v.items():
            if type(k) is not str:
                raise ValidationError(f"{path}.<key>", "a string key", type(k).__name__)
            out[k] = item(x, f"{path}.{k}", lim)
        return out

    return dec


def _dict_encoder(item: Encoder) -> Encoder:
    if item is _ident:
        return lambda v, j: dict(v)
    return lambda v, j: {k: item(x, j) for k, x in v.items()}


def _optional(dec: Decoder, enc: Encoder) -> tuple[Decoder, Encoder]:
    def d(v: Any, path: str, lim: Limits) -> Any:
        return None if v is None else dec(v, path, lim)

    def e(v: Any, j: bool) -> Any:
        return None if v is None else enc(v, j)

    return d, e


def _enum_codec(cls: type[Enum]) -> tuple[Decoder, Encoder]:
    values = {m.value: m for m in cls}
    kind = str if issubclass(cls, str) else int

    def dec(v: Any, path: str, _lim: Limits) -> Enum:
        if type(v) is kind and v in values:
            return values[v]
        raise ValidationError(path, f"one of {sorted(values)}", v)

    return dec, lambda v, j: v.value


@dataclass
class _Struct:
    cls: type
    fields: list[tuple[str, Decoder, Encoder, bool, Any]]  # name, dec, enc, required, default


_STRUCTS: dict[type, _Struct] = {}


def _struct(cls: type) -> _Struct:
    st = _STRUCTS.get(cls)
    if st is not None:
        return st
    hints = typing.get_type_hints(cls, include_extras=True)
    fields = []
    for f in dataclasses.fields(cls):
        if f.name == "header" and issubclass(cls, Frame):
            continue
        dec, enc = _codec_for(hints[f.name], cls.__name__ + "." + f.name)
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        default: Any = f.default if f.default is not dataclasses.MISSING else f.default_factory
        fields.append((f.name, dec, enc, required, default))
    st = _Struct(cls, fields)
    _STRUCTS[cls] = st
    return st


def _struct_codec(cls: type) -> tuple[Decoder, Encoder]:
    def dec(v: Any, path: str, lim: Limits) -> Any:
        if not isinstance(v, dict):
            raise ValidationError(path, "a map", type(v).__name__)
        return _build(_struct(cls), v, path, lim)

    def enc(v: Any, j: bool) -> Any:
        return {name: e(getattr(v, name), j) for name, _d, e, _r, _df in _struct(cls).fields}

    return dec, enc


def _build(st: _Struct, v: dict[str, Any], path: str, lim: Limits, header: Header | None = None) -> Any:
    kwargs: dict[str, Any] = {}
    if header is not None:
        kwargs["header"] = header
    for name, dec, _enc, required, default in st.fields:
        sub = f"{path}.{name}" if path else name
        if name in v:
            kwargs[name] = dec(v[name], sub, lim)
        elif required:
            raise ValidationError(sub, "a value (required field)", "nothing", cause=f"missing:{sub}")
        else:
            kwargs[name] = default() if callable(default) else default
    return st.cls(**kwargs)


def _codec_for(tp: Any, where: str) -> tuple[Decoder, Encoder]:
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        base, *meta = typing.get_args(tp)
        for m in meta:
            if isinstance(m, ArraySpec):
                return _array_decoder(m), _array_encoder(m)
            if isinstance(m, QuatSpec):
                return _quat_decoder(m), _enc_floats
            if m == "vec3":
                return (lambda v, p, lim: _fixed_floats(v, 3, p, lim)), _enc_floats
        return _codec_for(base, where)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) != 1:
            raise TypeError(f"{where}: only Optional[T] unions are supported")
        return _optional(*_codec_for(args[0], where))
    if origin is list:
        (item,) = typing.get_args(tp)
        d, e = _codec_for(item, where)
        return _list_decoder(d), _list_encoder(e)
    if origin is dict:
        k, item = typing.get_args(tp)
        if k is not str:
            raise TypeError(f"{where}: dict keys must be str")
        d, e = _codec_for(item, where)
        return _dict_decoder(d), _dict_encoder(e)
    if origin is tuple:
        targs = typing.get_args(tp)
        if all(a is float for a in targs):
            n = len(targs)
            return (lambda v, p, lim: _fixed_floats(v, n, p, lim)), _enc_floats
        raise TypeError(f"{where}: only tuples of floats are supported")
    if isinstance(tp, type):
        if issubclass(tp, Enum):
            return _enum_codec(tp)
        if dataclasses.is_dataclass(tp):
            return _struct_codec(tp)
        simple: dict[type, tuple[Decoder, Encoder]] = {
            float: (_dec_float, _enc_float),
            int: (_dec_int, _enc_int),
            bool: (_dec_bool, _ident),
            str: (_dec_str, _ident),
        }
        if tp in simple:
            return simple[tp]
        if tp is bytes:
            return _dec_bytes, _enc_bytes
    raise TypeError(f"{where}: unsupported field type {tp!r}")


# --------------------------------------------------------------------------- frames


def to_plain(frame: Frame, *, as_json: bool = False) -> dict[str, Any]:
    """The frame as plain msgpack/JSON-ready values."""
    st = _struct(type(frame))
    h = frame.header
    out: dict[str, Any] = {
        "header": {
            "schema": frame.SCHEMA,
            "version": list(frame.VERSION),
            "stamp": float(h.stamp),
            "frame_id": h.frame_id,
            "source": h.source,
            "seq": int(h.seq),
        }
    }
    for name, _d, enc, _r, _df in st.fields:
        out[name] = enc(getattr(frame, name), as_json)
    return out


def _header(v: Any, lim: Limits, expected: type[Frame] | None) -> tuple[type[Frame], Header]:
    if not isinstance(v, dict):
        raise ValidationError("header", "a map", type(v).__name__)
    schema = v.get("schema")
    if type(schema) is not str:
        raise ValidationError("header.schema", "a schema name", schema)
    cls = REGISTRY.get(schema)
    if cls is None:
        raise VersionError(
            f"field 'header.schema': unknown schema {schema!r}", field="header.schema", cause="unknown_schema"
        )
    if expected is not None and cls is not expected:
        raise ValidationError("header.schema", repr(expected.SCHEMA), schema, cause="wrong_schema")
    version = v.get("version")
    if not isinstance(version, list) or len(version) != 2 or not all(type(x) is int for x in version):
        raise ValidationError("header.version", "[major, minor]", version)
    if version[0] != cls.VERSION[0]:
        raise VersionError(
            f"field 'header.version': {schema} major version {version[0]} is not supported "
            f"(this build speaks {cls.VERSION[0]}.{cls.VERSION[1]})",
            field="header.version",
            cause="unknown_version",
        )
    hdr = Header(
        stamp=_dec_float(v.get("stamp", 0.0), "header.stamp", lim),
        frame_id=_dec_str(v.get("frame_id", ""), "header.frame_id", lim),
        source=_dec_str(v.get("source", ""), "header.source", lim),
        seq=_dec_int(v.get("seq", 0), "header.seq", lim),
    )
    return cls, hdr


def from_plain(obj: Any, expected: type[F] | None = None, limits: Limits = DEFAULT_LIMITS) -> F:
    """Validate plain values (from msgpack or canonical JSON) into a frame."""
    if not isinstance(obj, dict):
        raise DecodeError(f"a frame is a map, got {type(obj).__name__}", cause="not_a_map")
    cls, hdr = _header(obj.get("header"), limits, expected)
    return cast(F, _build(_struct(cls), obj, "", limits, header=hdr))


def encode(frame: Frame) -> bytes:
    """Frame -> msgpack bytes."""
    return cast(bytes, msgpack.packb(to_plain(frame), use_bin_type=True))


def decode(data: bytes | bytearray | memoryview, expected: type[F] | None = None, limits: Limits = DEFAULT_LIMITS) -> F:
    """msgpack bytes -> validated frame. Raises only :class:`ProtocolError`."""
    if len(data) > limits.max_bytes:
        raise DecodeError(f"frame of {len(data)} bytes exceeds the limit of {limits.max_bytes}", cause="too_large")
    try:
        obj = msgpack.unpackb(data, raw=False, strict_map_key=False, use_list=True)
    except (ValueError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError, TypeError) as err:
        raise DecodeError(f"not msgpack: {err}", cause="msgpack") from err
    except Exception as err:  # msgpack raises a few others on hostile input
        raise DecodeError(f"not msgpack: {type(err).__name__}: {err}", cause="msgpack") from err
    try:
        return from_plain(obj, expected, limits)
    except ProtocolError:
        raise
    except (TypeError, ValueError, KeyError, AttributeError) as err:
        raise DecodeError(f"malformed frame: {err}", cause="malformed") from err


def to_json(frame: Frame) -> str:
    """The canonical JSON form: sorted keys, no spaces, arrays as base64."""
    return json.dumps(to_plain(frame, as_json=True), sort_keys=True, separators=(",", ":"), allow_nan=False)


def from_json(text: str | bytes, expected: type[F] | None = None, limits: Limits = DEFAULT_LIMITS) -> F:
    """Canonical JSON -> validated frame."""
    try:
        obj = json.loads(text)
    except (ValueError, UnicodeDecodeError) as err:
        raise DecodeError(f"not JSON: {err}", cause="json") from err
    try:
        return from_plain(obj, expected, limits)
    except ProtocolError:
        raise
    except (TypeError, ValueError, KeyError, AttributeError) as err:
        raise DecodeError(f"malformed frame: {err}", cause="malformed") from err


def encoding_for(frame: Frame) -> str:
    """The Zenoh Encoding string of a frame: ``application/msgpack;sarw.<schema>.v<major>``."""
    return f"{ENCODING_PREFIX};sarw.{frame.SCHEMA}.v{frame.VERSION[0]}"
