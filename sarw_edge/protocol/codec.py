"""msgpack codec and canonical JSON form of every frame, with strict validation.

Wire form (msgpack map; the same structure is the canonical JSON)::

    {"header": {"schema": "head_pose", "version": [1, 0], "stamp": 12.5,
                "frame_id": "map", "source": "dev/node", "seq": 7},
     "human_id": "h1", "pose": {"position": [..], "orientation": [..]}, ...}

Arrays are ``{"dtype": "<f4", "shape": [n, 3], "data": <bin>}`` in msgpack and
``{"dtype": "<f4", "shape": [n, 3], "b64": "..."}`` in canonical JSON. Unknown
fields are ignored (forward compatible); an unknown schema or major version is
refused; a newer minor version decodes. Every decode error is a
:class:`~sarw_edge.errors.ProtocolError` naming the field, the expected and the
actual (``protocols/SPEC.md`` lists the rules). The per-type codecs live in
:mod:`sarw_edge.protocol.fieldcodec` (leaves) and
:mod:`sarw_edge.protocol.structcodec` (generated struct and frame codecs).
"""

from __future__ import annotations

import json
from typing import Any, TypeVar, cast

import msgpack

from sarw_edge.errors import DecodeError, ProtocolError, ValidationError, VersionError
from sarw_edge.protocol.fieldcodec import (
    DEFAULT_LIMITS,
    INT_MAX,
    INT_MIN,
    JSON,
    MSGPACK,
    PLAIN,
    Limits,
    show,
    within,
)
from sarw_edge.protocol.frames import REGISTRY, Frame, Header
from sarw_edge.protocol.structcodec import STRUCTS, Struct, struct_codec

__all__ = [
    "DEFAULT_LIMITS",
    "ENCODING_PREFIX",
    "INT_MAX",
    "INT_MIN",
    "Limits",
    "decode",
    "encode",
    "encoding_for",
    "from_json",
    "from_plain",
    "to_json",
    "to_plain",
]

F = TypeVar("F", bound=Frame)

ENCODING_PREFIX = "application/msgpack"

_HEADER = struct_codec(Header)
# Compile every frame known now, at import: a codec compiled lazily could be
# seen half-made by a second thread (Zenoh calls back on several). A frame
# class registered later compiles on first use.
for _cls in list(REGISTRY.values()):
    struct_codec(_cls)


def _plain(frame: Frame, mode: int) -> dict[str, Any]:
    st = STRUCTS.get(type(frame)) or struct_codec(type(frame))
    return cast(dict[str, Any], st.enc(frame, mode))


def to_plain(frame: Frame, *, as_json: bool = False) -> dict[str, Any]:
    """The frame as plain msgpack/JSON-ready values (arrays' data as bytes, or
    base64 text when ``as_json``)."""
    return _plain(frame, JSON if as_json else PLAIN)


def _header(v: Any, lim: Limits, expected: type[Frame] | None) -> tuple[type[Frame], Header]:
    if type(v) is not dict:
        raise ValidationError("header", "a map", show(v), cause="invalid:header")
    schema = v.get("schema")
    if type(schema) is not str:
        raise ValidationError("header.schema", "a schema name", show(schema), cause="invalid:header.schema")
    cls = REGISTRY.get(schema)
    if cls is None:
        raise VersionError(
            f"field 'header.schema': expected a known schema, got {schema[:60]!r}",
            field="header.schema",
            cause="unknown_schema",
        )
    if expected is not None and cls is not expected:
        raise ValidationError("header.schema", repr(expected.SCHEMA), schema, cause="wrong_schema")
    version = v.get("version")
    if (
        (type(version) is not list and type(version) is not tuple)
        or len(version) != 2
        or type(version[0]) is not int
        or type(version[1]) is not int
    ):
        raise ValidationError(
            "header.version", "[major, minor] integers", show(version), cause="invalid:header.version"
        )
    if version[0] != cls.VERSION[0]:
        raise VersionError(
            f"field 'header.version': expected major version {cls.VERSION[0]} of {schema!r} "
            f"(this build speaks {cls.VERSION[0]}.{cls.VERSION[1]}), got {version[0]}.{version[1]}",
            field="header.version",
            cause="unknown_version",
        )
    try:
        hdr = _HEADER.dec(v, lim)
    except ValidationError as err:
        raise within(err, "header") from None
    return cls, cast(Header, hdr)


#: schema -> its compiled codec, filled as frames are first seen
_BY_SCHEMA: dict[str, Struct] = {}


def from_plain(obj: Any, expected: type[F] | None = None, limits: Limits = DEFAULT_LIMITS) -> F:
    """Validate plain values (from msgpack or canonical JSON) into a frame."""
    if type(obj) is not dict:
        raise DecodeError(f"payload: expected a frame (a map), got {show(obj)}", field="payload", cause="not_a_map")
    h = obj.get("header")
    if type(h) is dict:
        schema = h.get("schema")
        if type(schema) is str:
            st = _BY_SCHEMA.get(schema)
            if st is None and schema in REGISTRY:
                st = _BY_SCHEMA[schema] = struct_codec(REGISTRY[schema])
            if st is not None and st.frame is not None and (expected is None or st.cls is expected):
                return cast(F, st.frame(obj, h, limits, _from_plain_slow))
    return _from_plain_slow(obj, limits, expected)


def _from_plain_slow(obj: dict[str, Any], limits: Limits, expected: type[F] | None = None) -> F:
    """Step by step: the header (naming any error), then the fields."""
    cls, hdr = _header(obj.get("header"), limits, expected)
    st = STRUCTS.get(cls) or struct_codec(cls)
    return cast(F, st.build(obj, limits, {"header": hdr}))


def _no_ext(code: int, data: bytes) -> Any:
    raise ValueError(f"msgpack extension type {code} is not part of the sarw protocol")


# One Packer for every thread: ``pack`` is a single C call that holds the GIL and
# calls no Python code (no ``default`` hook), and with autoreset its buffer is
# reset before it returns, also after an error.
_PACKER = msgpack.Packer(use_bin_type=True, autoreset=True)


def encode(frame: Frame) -> bytes:
    """Frame -> msgpack bytes (map keys in declaration order, header first)."""
    st = STRUCTS.get(type(frame)) or struct_codec(type(frame))
    return cast(bytes, _PACKER.pack(st.enc(frame, MSGPACK)))


def _check_size(payload: object, limits: Limits, what: str, cause: str) -> None:
    """Refuse a payload that is not sized like ``what`` or is over the limit."""
    try:
        size = len(payload)  # type: ignore[arg-type]
    except TypeError as err:
        raise DecodeError(
            f"payload: expected {what}, got {type(payload).__name__}", field="payload", cause=cause
        ) from err
    if size > limits.max_bytes:
        raise DecodeError(
            f"payload: expected at most {limits.max_bytes} bytes (the limit), got {size}",
            field="payload",
            cause="too_large",
        )


def decode(data: bytes | bytearray | memoryview, expected: type[F] | None = None, limits: Limits = DEFAULT_LIMITS) -> F:
    """msgpack bytes -> validated frame. Raises only :class:`ProtocolError`."""
    _check_size(data, limits, "bytes", "msgpack")
    try:
        obj = msgpack.unpackb(data, raw=False, strict_map_key=True, use_list=False, ext_hook=_no_ext)
    except Exception as err:  # ValueError, ExtraData, FormatError, StackError, ... on hostile input
        raise DecodeError(
            f"payload: expected msgpack, got {type(err).__name__}: {err}", field="payload", cause="msgpack"
        ) from err
    try:
        return from_plain(obj, expected, limits)
    except ProtocolError:
        raise
    except Exception as err:  # a bug in a validator must not crash a node
        raise DecodeError(
            f"payload: expected a well-formed frame, got {type(err).__name__}: {err}",
            field="payload",
            cause="malformed",
        ) from err


def to_json(frame: Frame) -> str:
    """The canonical JSON form: sorted keys, no spaces, arrays as base64."""
    return json.dumps(_plain(frame, JSON), sort_keys=True, separators=(",", ":"), allow_nan=False)


def from_json(text: str | bytes, expected: type[F] | None = None, limits: Limits = DEFAULT_LIMITS) -> F:
    """Canonical JSON -> validated frame. Raises only :class:`ProtocolError`."""
    _check_size(text, limits, "JSON text", "json")
    try:
        obj = json.loads(text)
    except (ValueError, TypeError, RecursionError) as err:  # UnicodeDecodeError is a ValueError
        raise DecodeError(f"payload: expected JSON, got {err}", field="payload", cause="json") from err
    try:
        return from_plain(obj, expected, limits)
    except ProtocolError:
        raise
    except Exception as err:
        raise DecodeError(
            f"payload: expected a well-formed frame, got {type(err).__name__}: {err}",
            field="payload",
            cause="malformed",
        ) from err


def encoding_for(frame: Frame) -> str:
    """The Zenoh Encoding string of a frame: ``application/msgpack;sarw.<schema>.v<major>``."""
    return f"{ENCODING_PREFIX};sarw.{frame.SCHEMA}.v{frame.VERSION[0]}"
