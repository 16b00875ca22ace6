"""Per-type codecs of the wire protocol, compiled once from a dataclass's annotations.

A *decoder* ``dec(value, limits) -> python value`` validates one already
unpacked value (msgpack or JSON); an *encoder* ``enc(python value, mode) ->
plain value`` turns it back (``mode``: :data:`MSGPACK`, :data:`JSON` or
:data:`PLAIN`). :func:`struct_codec` compiles a dataclass's codec from its field
types (:mod:`sarw_edge.protocol.types`) and caches it.

How it is fast (the pose round trip must beat plain ``json``): each struct's
decoder and encoder is generated Python source, one straight-line statement per
field with the common case (a str, a finite float, an int in range) checked
inline; vec3 and quaternion decoders check plain finite floats (and a norm
already 1) first. Field paths for errors are built only when an error travels
up: a struct that sees a ``ValidationError`` re-runs its fields one by one to
find the failing one and prefixes its name, so a valid frame pays nothing for
them. Decoded structs are made without the dataclass ``__init__`` (frozen
dataclasses assign each field through ``object.__setattr__``, which costs more
than all the checks). Arrays decode zero-copy (``np.frombuffer``, read-only)
and encode from a memoryview of the array.

Errors: every decoder raises :class:`~sarw_edge.errors.ValidationError` whose
field is relative to the value it was given; ``cause`` is ``<kind>:<path>`` with
list indices elided (``nonfinite:states[].pose.position``), so counters per
cause stay few.
"""

from __future__ import annotations

import base64
import binascii
import dataclasses
import math
import re
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any, cast

import numpy as np

from sarw_edge.errors import ValidationError
from sarw_edge.protocol.frames import Frame, Header
from sarw_edge.protocol.types import ArraySpec, QuatSpec

#: integers on the wire are msgpack integers: int64 or uint64
INT_MIN = -(1 << 63)
INT_MAX = (1 << 64) - 1

#: a quaternion whose squared norm is this close to 1 is kept bit for bit
QUAT_EXACT = 1e-12


@dataclass(frozen=True)
class Limits:
    """Upper bounds applied on decode (a node can pass tighter ones).

    ``max_points``/``max_vertices``/``max_faces`` bound the first axis of the
    arrays that declare them, ``max_pixels`` the ``h * w`` of images and grids,
    ``max_array_bytes`` every array and bytes field, ``max_bytes`` a whole
    encoded frame, ``max_items`` every list and map, ``max_str`` every string.
    """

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

# A decoder turns a wire value (already msgpack- or JSON-decoded) into the Python
# value, validating it. It raises ValidationError whose field is relative to the
# value ("" for the value itself); enclosing structs and lists prefix their part.
Decoder = Callable[[Any, Limits], Any]
# An encoder turns a Python value into plain values; the int says which form.
Encoder = Callable[[Any, int], Any]

MSGPACK = 0  # arrays' data as a memoryview (packed without a copy)
JSON = 1  # arrays and bytes as base64 text
PLAIN = 2  # arrays' data as bytes

_MISSING: Any = object()

#: decoder -> an expression over ``x`` true when ``x`` is valid and already its
#: decoded value: generated struct decoders check it inline and call the decoder
#: only when it is false (to convert, or to raise the error)
_INLINE: dict[Any, str] = {}
_QUAT_INLINE = (
    "type(x) is tuple and len(x) == 4 and type(x[0]) is float and type(x[1]) is float"
    " and type(x[2]) is float and type(x[3]) is float"
    " and -QUAT_EXACT <= x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3] - 1.0 <= QUAT_EXACT"
)
_INDEX = re.compile(r"\[\d+\]")


# --------------------------------------------------------------------------- errors


def _show(v: Any) -> str:
    """A short description of a bad value: its type, and the value when small."""
    if isinstance(v, (list, tuple)):  # msgpack and JSON say "array"
        return f"an array of length {len(v)}"
    if isinstance(v, dict):
        return f"a map of {len(v)} entries"
    if isinstance(v, (bytes, bytearray, memoryview)):
        return f"bytes of length {len(v)}"
    if isinstance(v, str):
        return f"str {v[:40]!r}" + ("..." if len(v) > 40 else "")
    if isinstance(v, (int, float, bool)) or v is None:
        text = repr(v)
        return f"{type(v).__name__} {text[:40]}" + ("..." if len(text) > 40 else "")
    return type(v).__name__


def _join(prefix: str, sub: str) -> str:
    if not sub:
        return prefix
    if not prefix:
        return sub[1:] if sub.startswith(".") else sub
    return prefix + sub if sub.startswith("[") else f"{prefix}.{sub}"


def _within(err: ValidationError, prefix: str) -> ValidationError:
    """The same error one level up: ``prefix`` joined before its field."""
    field = _join(prefix, err.field or "")
    kind = err.cause.split(":", 1)[0]
    return ValidationError(field, err.expected, err.actual, cause=f"{kind}:{_INDEX.sub('[]', field)}")


def _bad(expected: str, v: Any, kind: str = "invalid") -> ValidationError:
    return ValidationError("", expected, _show(v), cause=f"{kind}:")


# --------------------------------------------------------------------------- scalars


def _dec_float(v: Any, _lim: Limits) -> float:
    if type(v) is float:
        if v - v == 0.0:  # false for NaN and infinities
            return v
        raise ValidationError("", "a finite number", repr(v), cause="nonfinite:")
    if type(v) is int:
        try:
            return float(v)
        except OverflowError:
            raise _bad("a finite number", v, "nonfinite") from None
    raise _bad("a number", v)


def _dec_int(v: Any, _lim: Limits) -> int:
    if type(v) is int:
        if INT_MIN <= v <= INT_MAX:
            return v
        raise _bad(f"an integer in [{INT_MIN}, {INT_MAX}]", v, "range")
    raise _bad("an integer", v)


def _dec_bool(v: Any, _lim: Limits) -> bool:
    if v is True or v is False:
        return bool(v)
    raise _bad("a boolean", v)


def _dec_str(v: Any, lim: Limits) -> str:
    if type(v) is not str:
        raise _bad("a string", v)
    if len(v) > lim.max_str:
        raise ValidationError("", f"at most {lim.max_str} characters", f"{len(v)} characters", cause="limit:")
    return v


def _b64(v: Any) -> bytes:
    if type(v) is not str:
        raise _bad("base64 text", v)
    try:
        return base64.b64decode(v, validate=True)
    except (ValueError, TypeError, binascii.Error):
        raise _bad("base64 text", v) from None


def _dec_bytes(v: Any, lim: Limits) -> bytes:
    if type(v) is not bytes:
        if type(v) is dict and len(v) == 1 and "b64" in v:  # canonical JSON
            v = _b64(v["b64"])
        elif type(v) is str:  # a bare base64 string is accepted from JSON too
            v = _b64(v)
        else:
            raise _bad("bytes", v)
    if len(v) > lim.max_array_bytes:
        raise ValidationError("", f"at most {lim.max_array_bytes} bytes", f"{len(v)} bytes", cause="limit:")
    return cast(bytes, v)


def _enc_bytes(v: Any, mode: int) -> Any:
    if mode == JSON:
        return {"b64": base64.b64encode(v).decode("ascii")}
    return v if type(v) is bytes else bytes(v)


def _enc_float(v: Any, _mode: int) -> float:
    return v if type(v) is float else float(v)


def _enc_int(v: Any, _mode: int) -> int:
    return v if type(v) is int else int(v)


def _enc_bool(v: Any, _mode: int) -> bool:
    return v if v is True or v is False else bool(v)


# --------------------------------------------------------------------------- fixed vectors


def _floats_slow(v: Any, n: int) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise _bad(f"{n} numbers", v)
    out = []
    for i, x in enumerate(v):
        try:
            out.append(_dec_float(x, DEFAULT_LIMITS))
        except ValidationError as err:
            raise _within(err, f"[{i}]") from None
    return tuple(out)


def _dec_vec3(v: Any, _lim: Limits) -> Any:
    tv = type(v)
    if (tv is tuple or tv is list) and len(v) == 3:
        x, y, z = v
        if type(x) is float and type(y) is float and type(z) is float and (x + y + z) * 0.0 == 0.0:
            return v if tv is tuple else (x, y, z)  # the sum is NaN if any is NaN or infinite (or it overflows)
    return _floats_slow(v, 3)


def _floats_decoder(n: int) -> Decoder:
    if n == 3:
        return _dec_vec3

    def dec(v: Any, _lim: Limits) -> Any:
        return _floats_slow(v, n)

    return dec


def _quat_decoder(spec: QuatSpec) -> Decoder:
    tol = spec.tol

    def dec(v: Any, _lim: Limits) -> Any:
        tv = type(v)
        if (tv is tuple or tv is list) and len(v) == 4:
            x, y, z, w = v
            if type(x) is float and type(y) is float and type(z) is float and type(w) is float:
                n2 = x * x + y * y + z * z + w * w
                if -QUAT_EXACT <= n2 - 1.0 <= QUAT_EXACT:  # False for NaN and infinities
                    return v if tv is tuple else (x, y, z, w)
        return _quat_slow(v, tol)

    _INLINE[dec] = _QUAT_INLINE
    return dec


def _quat_slow(v: Any, tol: float) -> tuple[float, float, float, float]:
    x, y, z, w = _floats_slow(v, 4)
    n2 = x * x + y * y + z * z + w * w
    n = math.sqrt(n2) if math.isfinite(n2) else math.inf
    if not abs(n - 1.0) <= tol:
        raise ValidationError("", f"a unit quaternion (norm within {tol} of 1)", f"norm {n:.6g}", cause="quat:")
    if -QUAT_EXACT <= n2 - 1.0 <= QUAT_EXACT:
        return (x, y, z, w)
    return (x / n, y / n, z / n, w / n)


def _enc_floats(v: Any, _mode: int) -> Any:
    if type(v) is tuple:
        for x in v:
            if type(x) is not float:
                break
        else:
            return v
    return tuple([float(x) for x in v])


# --------------------------------------------------------------------------- arrays


def _array_decoder(spec: ArraySpec) -> Decoder:
    allowed = frozenset(spec.dtypes)
    dtypes = {d: np.dtype(d) for d in spec.dtypes}
    shapes = [(len(s), s) for s in spec.shapes]
    shown_shapes = _show_shapes(spec.shapes)
    limit = spec.limit
    limit_attr = f"max_{limit}" if limit else ""
    pixels = limit == "pixels"

    def dec(v: Any, lim: Limits) -> np.ndarray[Any, Any]:
        if type(v) is not dict:
            raise _bad("an array {dtype, shape, data}", v)
        dtype = v.get("dtype")
        if type(dtype) is not str or dtype not in allowed:
            raise ValidationError("dtype", f"one of {sorted(allowed)}", _show(dtype), cause="dtype:")
        shape = v.get("shape")
        if type(shape) is not list and type(shape) is not tuple:
            raise ValidationError("shape", "a list of non-negative integers", _show(shape), cause="shape:")
        for n in shape:
            if type(n) is not int or n < 0:
                raise ValidationError("shape", "a list of non-negative integers", _show(n), cause="shape:")
        ndim = len(shape)
        if not any(
            nd == ndim and all(s is None or s == n for n, s in zip(shape, sp, strict=True)) for nd, sp in shapes
        ):
            raise ValidationError("shape", f"one of {shown_shapes}", list(shape), cause="shape:")
        data = v.get("data", _MISSING)
        if data is _MISSING:
            if "b64" not in v:
                raise ValidationError("", "a 'data' or 'b64' member", sorted(map(str, v)), cause="invalid:")
            try:
                data = _b64(v["b64"])
            except ValidationError as err:
                raise _within(err, "b64") from None
        elif type(data) is not bytes:
            raise ValidationError("data", "bytes", _show(data), cause="invalid:")
        if limit:
            bound = getattr(lim, limit_attr)
            count = (shape[0] * shape[1] if ndim >= 2 else (shape[0] if ndim else 0)) if pixels else shape[0]
            if count > bound:
                raise ValidationError("", f"at most {bound} {limit}", f"{count} {limit}", cause="limit:")
        dt = dtypes[dtype]
        expected = math.prod(shape) * dt.itemsize  # Python ints: no overflow on hostile shapes
        if expected > lim.max_array_bytes:
            raise ValidationError("", f"at most {lim.max_array_bytes} bytes", f"{expected} bytes", cause="limit:")
        if len(data) != expected:
            raise ValidationError(
                "data", f"{expected} bytes for {dtype} {list(shape)}", f"{len(data)} bytes", cause="length:"
            )
        arr = np.frombuffer(data, dtype=dt).reshape(shape)
        if dt.kind == "f" and arr.size and not np.isfinite(arr).all():
            raise ValidationError("", "finite values", "NaN or infinity", cause="nonfinite:")
        return arr

    return dec


def _show_shapes(shapes: tuple[tuple[int | None, ...], ...]) -> str:
    return " or ".join("(" + ", ".join("n" if s is None else str(s) for s in sh) + ")" for sh in shapes)


def _bytes_view(arr: np.ndarray[Any, Any]) -> memoryview:
    """The raw bytes of a C-contiguous array, without a copy."""
    return memoryview(arr.reshape(-1).view(np.uint8))  # type: ignore[arg-type]


def _array_encoder(spec: ArraySpec) -> Encoder:
    accepted = {np.dtype(d): d for d in spec.dtypes}

    def enc(v: Any, mode: int) -> Any:
        arr = v if type(v) is np.ndarray else np.asarray(v)
        target = accepted.get(arr.dtype)
        if target is None:
            # convert to the first accepted dtype of the same kind, else the first one
            kind = arr.dtype.kind
            target = next((d for d in spec.dtypes if np.dtype(d).kind == kind), spec.dtypes[0])
        dt = np.dtype(target)
        if arr.dtype != dt or not arr.flags.c_contiguous:
            arr = np.ascontiguousarray(arr, dtype=dt)
        if mode == JSON:
            data: Any = base64.b64encode(_bytes_view(arr) if arr.size else b"").decode("ascii")
            return {"dtype": target, "shape": list(arr.shape), "b64": data}
        if mode == MSGPACK:
            data = _bytes_view(arr) if arr.size else b""
        else:
            data = arr.tobytes()
        return {"dtype": target, "shape": list(arr.shape), "data": data}

    return enc


# --------------------------------------------------------------------------- containers


def _list_decoder(item: Decoder) -> Decoder:
    def dec(v: Any, lim: Limits) -> list[Any]:
        if type(v) is not list and type(v) is not tuple:
            raise _bad("a list", v)
        if len(v) > lim.max_items:
            raise ValidationError("", f"at most {lim.max_items} items", f"{len(v)} items", cause="limit:")
        try:
            return [item(x, lim) for x in v]
        except ValidationError:
            for i, x in enumerate(v):
                try:
                    item(x, lim)
                except ValidationError as err:
                    raise _within(err, f"[{i}]") from None
            raise

    return dec


def _list_encoder(item: Encoder | None) -> Encoder:
    if item is None:
        return lambda v, m: list(v)
    return lambda v, m: [item(x, m) for x in v]


def _dict_decoder(item: Decoder) -> Decoder:
    def dec(v: Any, lim: Limits) -> dict[str, Any]:
        if type(v) is not dict:
            raise _bad("a map", v)
        if len(v) > lim.max_items:
            raise ValidationError("", f"at most {lim.max_items} items", f"{len(v)} items", cause="limit:")
        out = {}
        for k, x in v.items():
            if type(k) is not str:
                raise ValidationError("<key>", "a string key", _show(k), cause="invalid:")
            try:
                out[k] = item(x, lim)
            except ValidationError as err:
                raise _within(err, f"[{k!r}]") from None
        return out

    return dec


def _dict_encoder(item: Encoder | None) -> Encoder:
    """Maps are written with sorted keys, so equal maps give equal bytes."""
    if item is None:
        return lambda v, m: {k: v[k] for k in sorted(v)}
    return lambda v, m: {k: item(v[k], m) for k in sorted(v)}


def _optional(dec: Decoder, enc: Encoder | None) -> tuple[Decoder, Encoder | None]:
    def d(v: Any, lim: Limits) -> Any:
        return None if v is None else dec(v, lim)

    if enc is None:
        return d, None

    def e(v: Any, m: int) -> Any:
        return None if v is None else enc(v, m)

    return d, e


def _enum_codec(cls: type[Enum]) -> tuple[Decoder, Encoder]:
    values = {m.value: m for m in cls}
    kind = str if issubclass(cls, str) else int
    shown = f"one of {sorted(values)}"

    def dec(v: Any, _lim: Limits) -> Enum:
        if type(v) is kind and v in values:
            return values[v]
        raise _bad(shown, v)

    def enc(v: Any, _m: int) -> Any:
        return v.value if isinstance(v, cls) else cls(v).value

    return dec, enc


# --------------------------------------------------------------------------- structs


@dataclass
class _Field:
    name: str
    dec: Decoder
    enc: Encoder | None  # None: the value is already plain (str)
    required: bool
    default: Any
    factory: Callable[[], Any] | None


Plan = list[tuple[str, Decoder, bool, Any, "Callable[[], Any] | None"]]
Builder = Callable[[Any, Limits, dict[str, Any]], Any]
#: (frame map, its header map, limits, the slow path (map, limits) -> frame) -> frame
FrameDecoder = Callable[[Any, dict[str, Any], Limits, Callable[[Any, Limits], Any]], Any]


@dataclass
class Struct:
    """The compiled codec of one dataclass.

    ``dec(v, lim)`` checks ``v`` is a map and builds the instance; ``build(v,
    lim, first)`` builds it from a map known to be one, with the fields in
    ``first`` set as given (a frame's header); ``make(fields)`` builds it from
    decoded values; ``enc(obj, mode)`` gives its plain map; ``frame(v, h, lim,
    slow)`` (frame classes) decodes a whole frame whose header map is ``h``.
    """

    cls: type
    fields: list[_Field]
    dec: Decoder
    enc: Encoder
    build: Builder
    make: Callable[[dict[str, Any]], Any]
    frame: FrameDecoder | None = None  # frame classes: the whole frame, header included


_STRUCTS: dict[type, Struct] = {}


def struct_codec(cls: type) -> Struct:
    """The codec of dataclass ``cls`` (a frame's header field is left out)."""
    st = _STRUCTS.get(cls)
    if st is None:
        st = _compile(cls)
    return st


def _compile(cls: type) -> Struct:
    # Register a lazy placeholder first so that a self-referencing type resolves.
    st = Struct(
        cls,
        [],
        lambda v, lim: _STRUCTS[cls].dec(v, lim),
        lambda v, m: _STRUCTS[cls].enc(v, m),
        lambda v, lim, first: _STRUCTS[cls].build(v, lim, first),
        lambda d: _STRUCTS[cls].make(d),
    )
    _STRUCTS[cls] = st
    try:
        hints = typing.get_type_hints(cls, include_extras=True)
        fields = []
        for f in dataclasses.fields(cls):
            if f.name == "header" and issubclass(cls, Frame):
                continue
            dec, enc = codec_for(hints[f.name], f"{cls.__name__}.{f.name}")
            required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
            factory = None if f.default_factory is dataclasses.MISSING else f.default_factory
            default = None if f.default is dataclasses.MISSING else f.default
            fields.append(_Field(f.name, dec, enc, required, default, factory))
    except Exception:
        del _STRUCTS[cls]
        raise
    make = _maker(cls)
    build, dec, frame = _gen_decoders(cls, fields, make)
    _STRUCTS[cls] = Struct(cls, fields, dec, _gen_encoder(cls, fields), build, make, frame)
    return _STRUCTS[cls]


def _maker(cls: type) -> Callable[[dict[str, Any]], Any]:
    """Build an instance from validated field values without ``__init__``."""
    if hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"):
        return lambda d: cls(**d)
    new = object.__new__
    setattr_ = object.__setattr__

    def make(d: dict[str, Any]) -> Any:
        obj: Any = new(cls)
        setattr_(obj, "__dict__", d)
        return obj

    return make


def fields_of(plan: Plan, v: dict[Any, Any], lim: Limits, out: dict[str, Any]) -> dict[str, Any]:
    """The slow, plain decoder of a struct's fields: one at a time, naming the
    field of any error. Generated decoders fall back to it to name an error."""
    name = ""
    try:
        for name, dec, required, default, factory in plan:
            x = v.get(name, _MISSING)
            if x is not _MISSING:
                out[name] = dec(x, lim)
            elif required:
                raise ValidationError("", "a value (required field)", "nothing", cause="missing:")
            else:
                out[name] = default if factory is None else factory()
    except ValidationError as err:
        raise _within(err, name) from None
    return out


_INLINE.update(
    {
        _dec_str: "type(x) is str and len(x) <= lim.max_str",
        _dec_float: "type(x) is float and x - x == 0.0",
        _dec_int: "type(x) is int and INT_MIN <= x <= INT_MAX",
        _dec_bool: "x is True or x is False",
        _dec_vec3: (
            "type(x) is tuple and len(x) == 3 and type(x[0]) is float and type(x[1]) is float"
            " and type(x[2]) is float and (x[0] + x[1] + x[2]) * 0.0 == 0.0"
        ),
    }
)


def _slow_field(f: _Field) -> Decoder:
    """The field's full decoder, with its default when absent."""
    dec, required, default, factory = f.dec, f.required, f.default, f.factory

    def slow(x: Any, lim: Limits) -> Any:
        if x is _MISSING:
            if required:
                raise ValidationError("", "a value (required field)", "nothing", cause="missing:")
            return default if factory is None else factory()
        return dec(x, lim)

    return slow


def _gen_decoders(
    cls: type, fields: list[_Field], make: Callable[[dict[str, Any]], Any]
) -> tuple[Builder, Decoder, FrameDecoder | None]:
    plan: Plan = [(f.name, f.dec, f.required, f.default, f.factory) for f in fields]
    make_direct = not (hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"))
    ns: dict[str, Any] = {
        "new": object.__new__,
        "cls": cls,
        "M": _MISSING,
        "VE": ValidationError,
        "INT_MIN": INT_MIN,
        "INT_MAX": INT_MAX,
        "QUAT_EXACT": QUAT_EXACT,
        "fields_of": fields_of,
        "plan": plan,
        "make": make,
        "bad": _bad,
    }
    body = []
    for i, f in enumerate(fields):
        ns[f"d{i}"] = f.dec
        ns[f"s{i}"] = _slow_field(f)
        q = repr(f.name)
        body.append(f"        x = g({q}, M)")
        inline = _INLINE.get(f.dec)
        if inline is not None:
            body.append(f"        o[{q}] = x if {inline} else s{i}(x, lim)")
        else:
            body.append(f"        o[{q}] = d{i}(x, lim) if x is not M else s{i}(x, lim)")
    if not body:
        body.append("        pass")
    catch = ["    except VE:", "        fields_of(plan, v, lim, {})", "        raise"]
    if make_direct:  # fill the new instance's own __dict__
        new = ["    obj = new(cls)", "    o = obj.__dict__"]
        done = "    return obj"
    else:
        new = ["    o = {}"]
        done = "    return make(o)"
    build = ["def build(v, lim, first):", *new, "    o.update(first)", "    g = v.get", "    try:", *body, *catch, done]
    dec = ["def dec(v, lim):", "    if type(v) is not dict:", "        raise bad('a map', v)", *new]
    dec += ["    g = v.get", "    try:", *body, *catch, done]
    frame = _gen_frame_prologue(cls, ns) if make_direct and issubclass(cls, Frame) else []
    if frame:
        frame += [*new, "    o['header'] = hdr", "    g = v.get", "    try:", *body, *catch, done]
    src = "\n".join([*build, "", *dec, "", *frame, ""])
    exec(compile(src, f"<sarw codec {cls.__qualname__}>", "exec"), ns)
    return ns["build"], ns["dec"], ns.get("frame")


def _gen_frame_prologue(cls: type[Frame], ns: dict[str, Any]) -> list[str]:
    """The start of ``frame(v, h, lim, slow)``: the whole frame's decoder given its
    header map ``h`` (schema already looked up). The common case (this major,
    plain header values) is checked inline; anything else goes to
    ``slow(v, lim)``, the step-by-step decoder that converts or names the error."""
    ns["MAJOR"] = cls.VERSION[0]
    ns["Header"] = Header
    lines = [
        "def frame(v, h, lim, slow):",
        "    ver = h.get('version')",
        "    if not ((type(ver) is tuple or type(ver) is list) and len(ver) == 2 and type(ver[0]) is int"
        " and type(ver[1]) is int and ver[0] == MAJOR):",
        "        return slow(v, lim)",
        "    hdr = new(Header)",
        "    ho = hdr.__dict__",
    ]
    for i, f in enumerate(struct_codec(Header).fields):
        inline = _INLINE.get(f.dec)
        if inline is None or f.required:
            return []  # a header field without a fast check: frames take the slow path only
        ns[f"hdefault{i}"] = f.default if f.factory is None else f.factory
        default = f"hdefault{i}" if f.factory is None else f"hdefault{i}()"
        lines += [f"    x = h.get({f.name!r}, M)", "    if x is M:", f"        x = {default}"]
        lines += [f"    elif not ({inline}):", "        return slow(v, lim)", f"    ho[{f.name!r}] = x"]
    return lines


def _gen_encoder(cls: type, fields: list[_Field]) -> Encoder:
    """For a frame class the map starts with its ``header`` (schema and version
    are the class's constants)."""
    ns: dict[str, Any] = {}
    slots = hasattr(cls, "__slots__")
    items = []
    if issubclass(cls, Frame):
        ns["SCHEMA"] = cls.SCHEMA
        ns["MAJOR"], ns["MINOR"] = cls.VERSION
        items.append(
            "'header': {'schema': SCHEMA, 'version': [MAJOR, MINOR],"
            " 'stamp': (s if type(s := (h := v.header).stamp) is float else float(s)),"
            " 'frame_id': h.frame_id, 'source': h.source, 'seq': (q if type(q := h.seq) is int else int(q))}"
        )
    for i, f in enumerate(fields):
        get = f"v.{f.name}" if slots else f"d[{f.name!r}]"
        n = 3 if f.dec is _dec_vec3 else 4 if _INLINE.get(f.dec) is _QUAT_INLINE else 0
        if f.enc is None:
            items.append(f"{f.name!r}: {get}")
        elif f.enc is _enc_float:
            items.append(f"{f.name!r}: (x if type(x := {get}) is float else float(x))")
        elif f.enc is _enc_floats and n:  # a tuple of Python floats is already plain
            ns[f"e{i}"] = f.enc
            check = " and ".join(f"type(x[{k}]) is float" for k in range(n))
            items.append(f"{f.name!r}: (x if type(x := {get}) is tuple and len(x) == {n} and {check} else e{i}(x, m))")
        else:
            ns[f"e{i}"] = f.enc
            items.append(f"{f.name!r}: e{i}({get}, m)")
    src = "def enc(v, m):\n" + ("" if slots else "    d = v.__dict__\n") + "    return {" + ", ".join(items) + "}\n"
    exec(compile(src, f"<sarw codec {cls.__qualname__}>", "exec"), ns)
    return cast(Encoder, ns["enc"])


def codec_for(tp: Any, where: str) -> tuple[Decoder, Encoder | None]:
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        base, *meta = typing.get_args(tp)
        for m in meta:
            if isinstance(m, ArraySpec):
                return _array_decoder(m), _array_encoder(m)
            if isinstance(m, QuatSpec):
                return _quat_decoder(m), _enc_floats
            if m == "vec3":
                return _floats_decoder(3), _enc_floats
        return codec_for(base, where)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) != 1:
            raise TypeError(f"{where}: only Optional[T] unions are supported")
        return _optional(*codec_for(args[0], where))
    if origin is list:
        (item,) = typing.get_args(tp)
        d, e = codec_for(item, where)
        return _list_decoder(d), _list_encoder(e)
    if origin is dict:
        k, item = typing.get_args(tp)
        if k is not str:
            raise TypeError(f"{where}: dict keys must be str")
        d, e = codec_for(item, where)
        return _dict_decoder(d), _dict_encoder(e)
    if origin is tuple:
        targs = typing.get_args(tp)
        if targs and all(a is float for a in targs):
            return _floats_decoder(len(targs)), _enc_floats
        raise TypeError(f"{where}: only tuples of floats are supported")
    if isinstance(tp, type):
        if issubclass(tp, Enum):
            return _enum_codec(tp)
        if dataclasses.is_dataclass(tp):
            st = struct_codec(tp)  # a struct still compiling (recursive type) hands out its lazy codec
            return st.dec, st.enc
        simple: dict[type, tuple[Decoder, Encoder | None]] = {
            float: (_dec_float, _enc_float),
            int: (_dec_int, _enc_int),
            bool: (_dec_bool, _enc_bool),
            str: (_dec_str, None),
            bytes: (_dec_bytes, _enc_bytes),
        }
        if tp in simple:
            return simple[tp]
    raise TypeError(f"{where}: unsupported field type {tp!r}")
