"""Per-type codecs of the wire protocol, compiled once from a dataclass's annotations.

A *decoder* ``dec(value, limits) -> python value`` validates one already
unpacked value (msgpack or JSON); an *encoder* ``enc(python value, mode) ->
plain value`` turns it back (``mode``: :data:`MSGPACK`, :data:`JSON` or
:data:`PLAIN`). This module holds the leaf codecs (scalars, vec3, quaternions,
arrays) and the container builders (lists, maps, optionals, enums);
:mod:`sarw_edge.protocol.structcodec` compiles whole dataclasses from them.

Speed: scalar, vec3 and quaternion decoders check the common case first
(Python floats, finite, a norm already 1), and :data:`INLINE` gives that check
as source text, so generated struct decoders test it inline and call the
decoder only to convert or to raise. Arrays decode zero-copy (``np.frombuffer``,
read-only) and encode from a memoryview of the array.

Errors: every decoder raises :class:`~sarw_edge.errors.ValidationError` whose
field is relative to the value it was given; ``cause`` is ``<kind>:<path>`` with
list indices elided (``nonfinite:states[].pose.position``), so counters per
cause stay few.
"""

from __future__ import annotations

import base64
import binascii
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any, cast

import numpy as np

from sarw_edge.errors import ValidationError
from sarw_edge.protocol.types import ArraySpec, Bound, QuatSpec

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
    #: 16 Mi: a rosbridge message between gateways is one string (the gateway's limit is 10 MB)
    max_str: int = 1 << 24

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

MISSING: Any = object()

#: decoder -> an expression over ``x`` true when ``x`` is valid and already its
#: decoded value: generated struct decoders check it inline and call the decoder
#: only when it is false (to convert, or to raise the error)
INLINE: dict[Any, str] = {}
QUAT_INLINE = (
    "type(x) is tuple and len(x) == 4 and type(x[0]) is float and type(x[1]) is float"
    " and type(x[2]) is float and type(x[3]) is float"
    " and -QUAT_EXACT <= x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3] - 1.0 <= QUAT_EXACT"
)
_INDEX = re.compile(r"\[\d+\]")


# --------------------------------------------------------------------------- errors


def show(v: Any) -> str:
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


def within(err: ValidationError, prefix: str) -> ValidationError:
    """The same error one level up: ``prefix`` joined before its field."""
    field = _join(prefix, err.field or "")
    kind = err.cause.split(":", 1)[0]
    return ValidationError(field, err.expected, err.actual, cause=f"{kind}:{_INDEX.sub('[]', field)}")


def bad(expected: str, v: Any, kind: str = "invalid") -> ValidationError:
    return ValidationError("", expected, show(v), cause=f"{kind}:")


# --------------------------------------------------------------------------- scalars


def dec_float(v: Any, _lim: Limits) -> float:
    if type(v) is float:
        if v - v == 0.0:  # false for NaN and infinities
            return v
        raise ValidationError("", "a finite number", repr(v), cause="nonfinite:")
    if type(v) is int:
        try:
            return float(v)
        except OverflowError:
            raise bad("a finite number", v, "nonfinite") from None
    raise bad("a number", v)


def dec_int(v: Any, _lim: Limits) -> int:
    if type(v) is int:
        if INT_MIN <= v <= INT_MAX:
            return v
        raise bad(f"an integer in [{INT_MIN}, {INT_MAX}]", v, "range")
    raise bad("an integer", v)


def dec_bool(v: Any, _lim: Limits) -> bool:
    if v is True or v is False:
        return bool(v)
    raise bad("a boolean", v)


def dec_str(v: Any, lim: Limits) -> str:
    if type(v) is not str:
        raise bad("a string", v)
    if len(v) > lim.max_str:
        raise ValidationError("", f"at most {lim.max_str} characters", f"{len(v)} characters", cause="limit:")
    return v


def _b64(v: Any) -> bytes:
    if type(v) is not str:
        raise bad("base64 text", v)
    try:
        return base64.b64decode(v, validate=True)
    except (ValueError, TypeError, binascii.Error):
        raise bad("base64 text", v) from None


def dec_bytes(v: Any, lim: Limits) -> bytes:
    if type(v) is not bytes:
        if type(v) is dict and len(v) == 1 and "b64" in v:  # canonical JSON
            v = _b64(v["b64"])
        elif type(v) is str:  # a bare base64 string is accepted from JSON too
            v = _b64(v)
        else:
            raise bad("bytes", v)
    if len(v) > lim.max_array_bytes:
        raise ValidationError("", f"at most {lim.max_array_bytes} bytes", f"{len(v)} bytes", cause="limit:")
    return cast(bytes, v)


def enc_bytes(v: Any, mode: int) -> Any:
    if mode == JSON:
        return {"b64": base64.b64encode(v).decode("ascii")}
    return v if type(v) is bytes else bytes(v)


def enc_float(v: Any, _mode: int) -> float:
    return v if type(v) is float else float(v)


def enc_int(v: Any, _mode: int) -> int:
    return v if type(v) is int else int(v)


def enc_bool(v: Any, _mode: int) -> bool:
    return v if v is True or v is False else bool(v)


# --------------------------------------------------------------------------- fixed vectors


def _floats_slow(v: Any, n: int) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise bad(f"{n} numbers", v)
    out = []
    for i, x in enumerate(v):
        try:
            out.append(dec_float(x, DEFAULT_LIMITS))
        except ValidationError as err:
            raise within(err, f"[{i}]") from None
    return tuple(out)


def dec_vec3(v: Any, _lim: Limits) -> Any:
    tv = type(v)
    if (tv is tuple or tv is list) and len(v) == 3:
        x, y, z = v
        if type(x) is float and type(y) is float and type(z) is float and (x + y + z) * 0.0 == 0.0:
            return v if tv is tuple else (x, y, z)  # the sum is NaN if any is NaN or infinite (or it overflows)
    return _floats_slow(v, 3)


def floats_decoder(n: int) -> Decoder:
    if n == 3:
        return dec_vec3

    def dec(v: Any, _lim: Limits) -> Any:
        return _floats_slow(v, n)

    return dec


def quat_decoder(spec: QuatSpec) -> Decoder:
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

    INLINE[dec] = QUAT_INLINE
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


def enc_floats(v: Any, _mode: int) -> Any:
    if type(v) is tuple:
        for x in v:
            if type(x) is not float:
                break
        else:
            return v
    return tuple([float(x) for x in v])


# --------------------------------------------------------------------------- bounded numbers

#: decoders of three-float vectors (the struct encoder's fast path knows them)
VEC3_DECODERS: set[Any] = {dec_vec3}


def _range_error(bound: Bound, x: Any) -> ValidationError:
    return ValidationError("", f"a number in {bound.text()}", show(x), cause="range:")


def _bound_expr(bound: Bound, x: str) -> str:
    """Python source true when ``x`` (a finite float) is within ``bound``."""
    parts = []
    if bound.lo is not None:
        parts.append(f"{float(bound.lo)!r} {'<' if bound.lo_open else '<='} {x}")
    if bound.hi is not None:
        parts.append(f"{x} <= {float(bound.hi)!r}")
    return " and ".join(parts) or "True"


def bounded_decoder(dec: Decoder, bound: Bound) -> Decoder:
    """``dec`` (a number's or a vector's decoder) that also refuses any value,
    or component, outside ``bound``; its inline check is the plain one and the
    bound's comparisons (False for NaN, so the error comes from ``dec``)."""
    vector = dec in VEC3_DECODERS
    holds = bound.holds

    def dec_bounded(v: Any, lim: Limits) -> Any:
        x = dec(v, lim)
        if vector:
            for i, c in enumerate(x):
                if not holds(c):
                    raise within(_range_error(bound, c), f"[{i}]")
        elif not holds(x):
            raise _range_error(bound, x)
        return x

    base = INLINE.get(dec)
    if base is not None:
        if vector:
            checks = " and ".join(_bound_expr(bound, f"x[{i}]") for i in range(3))
        else:
            checks = _bound_expr(bound, "x")
        INLINE[dec_bounded] = f"{base} and {checks}"
    if vector:
        VEC3_DECODERS.add(dec_bounded)
    return dec_bounded


# --------------------------------------------------------------------------- arrays


def array_decoder(spec: ArraySpec) -> Decoder:
    allowed = frozenset(spec.dtypes)
    dtypes = {d: np.dtype(d) for d in spec.dtypes}
    shapes = [(len(s), s) for s in spec.shapes]
    shown_shapes = _show_shapes(spec.shapes)
    limit = spec.limit
    limit_attr = f"max_{limit}" if limit else ""
    pixels = limit == "pixels"

    def dec(v: Any, lim: Limits) -> np.ndarray[Any, Any]:
        if type(v) is not dict:
            raise bad("an array {dtype, shape, data}", v)
        dtype = v.get("dtype")
        if type(dtype) is not str or dtype not in allowed:
            raise ValidationError("dtype", f"one of {sorted(allowed)}", show(dtype), cause="dtype:")
        shape = v.get("shape")
        if type(shape) is not list and type(shape) is not tuple:
            raise ValidationError("shape", "a list of non-negative integers", show(shape), cause="shape:")
        for n in shape:
            if type(n) is not int or n < 0:
                raise ValidationError("shape", "a list of non-negative integers", show(n), cause="shape:")
        ndim = len(shape)
        if not any(
            nd == ndim and all(s is None or s == n for n, s in zip(shape, sp, strict=True)) for nd, sp in shapes
        ):
            raise ValidationError("shape", f"one of {shown_shapes}", list(shape), cause="shape:")
        data = v.get("data", MISSING)
        if data is MISSING:
            if "b64" not in v:
                raise ValidationError("", "a 'data' or 'b64' member", sorted(map(str, v)), cause="invalid:")
            try:
                data = _b64(v["b64"])
            except ValidationError as err:
                raise within(err, "b64") from None
        elif type(data) is not bytes:
            raise ValidationError("data", "bytes", show(data), cause="invalid:")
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


def array_encoder(spec: ArraySpec) -> Encoder:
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


def list_decoder(item: Decoder) -> Decoder:
    def dec(v: Any, lim: Limits) -> list[Any]:
        if type(v) is not list and type(v) is not tuple:
            raise bad("a list", v)
        if len(v) > lim.max_items:
            raise ValidationError("", f"at most {lim.max_items} items", f"{len(v)} items", cause="limit:")
        try:
            return [item(x, lim) for x in v]
        except ValidationError:
            for i, x in enumerate(v):
                try:
                    item(x, lim)
                except ValidationError as err:
                    raise within(err, f"[{i}]") from None
            raise

    return dec


def list_encoder(item: Encoder | None) -> Encoder:
    if item is None:
        return lambda v, m: list(v)
    return lambda v, m: [item(x, m) for x in v]


def dict_decoder(item: Decoder) -> Decoder:
    def dec(v: Any, lim: Limits) -> dict[str, Any]:
        if type(v) is not dict:
            raise bad("a map", v)
        if len(v) > lim.max_items:
            raise ValidationError("", f"at most {lim.max_items} items", f"{len(v)} items", cause="limit:")
        out = {}
        for k, x in v.items():
            if type(k) is not str:
                raise ValidationError("<key>", "a string key", show(k), cause="invalid:")
            try:
                out[k] = item(x, lim)
            except ValidationError as err:
                raise within(err, f"[{k!r}]") from None
        return out

    return dec


def dict_encoder(item: Encoder | None) -> Encoder:
    """Maps are written with sorted keys, so equal maps give equal bytes."""
    if item is None:
        return lambda v, m: {k: v[k] for k in sorted(v)}
    return lambda v, m: {k: item(v[k], m) for k in sorted(v)}


def optional(dec: Decoder, enc: Encoder | None) -> tuple[Decoder, Encoder | None]:
    def d(v: Any, lim: Limits) -> Any:
        return None if v is None else dec(v, lim)

    if enc is None:
        return d, None

    def e(v: Any, m: int) -> Any:
        return None if v is None else enc(v, m)

    return d, e


def enum_codec(cls: type[Enum]) -> tuple[Decoder, Encoder]:
    values = {m.value: m for m in cls}
    kind = str if issubclass(cls, str) else int
    shown = f"one of {sorted(values)}"

    def dec(v: Any, _lim: Limits) -> Enum:
        if type(v) is kind and v in values:
            return values[v]
        raise bad(shown, v)

    def enc(v: Any, _m: int) -> Any:
        return v.value if isinstance(v, cls) else cls(v).value

    return dec, enc


INLINE.update(
    {
        dec_str: "type(x) is str and len(x) <= lim.max_str",
        dec_float: "type(x) is float and x - x == 0.0",
        dec_int: "type(x) is int and INT_MIN <= x <= INT_MAX",
        dec_bool: "x is True or x is False",
        dec_vec3: (
            "type(x) is tuple and len(x) == 3 and type(x[0]) is float and type(x[1]) is float"
            " and type(x[2]) is float and (x[0] + x[1] + x[2]) * 0.0 == 0.0"
        ),
    }
)
