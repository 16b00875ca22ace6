"""The rosbridge v2 operations a client may send, as typed values.

:func:`parse_op` turns one decoded JSON object into one of the op classes
below, checking the fields the protocol requires (rosbridge_suite's
ROSBRIDGE_PROTOCOL.md, the v2 protocol) and raising :class:`OpError` naming the
field otherwise. ``id`` may be a string, an integer or ``null`` (absent), and
is echoed back as it came.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import Any

from sarw_edge.errors import GatewayError

Id = str | int | None


class OpError(GatewayError):
    """A rosbridge message with a missing or ill-typed field, or an unknown op."""

    cause = "gateway:op"


class Compression(StrEnum):
    NONE = "none"
    CBOR = "cbor"
    CBOR_RAW = "cbor-raw"
    PNG = "png"


class Level(int, Enum):
    """``set_level`` thresholds: a client gets ``status`` at its level or worse."""

    NONE = 0
    ERROR = 1
    WARNING = 2
    INFO = 3

    @classmethod
    def parse(cls, name: str) -> Level:
        try:
            return _LEVELS[name]
        except KeyError:
            raise OpError(
                f"field 'level': expected one of {sorted(_LEVELS)}, got {shown(name)}", field="level"
            ) from None


_LEVELS = {"none": Level.NONE, "error": Level.ERROR, "warning": Level.WARNING, "info": Level.INFO}
LEVEL_NAMES = {v: k for k, v in _LEVELS.items()}


@dataclass(frozen=True)
class Advertise:
    topic: str
    type: str
    id: Id = None
    latch: bool = False
    queue_size: int = 100


@dataclass(frozen=True)
class Unadvertise:
    topic: str
    id: Id = None


@dataclass(frozen=True)
class Publish:
    topic: str
    msg: dict[str, Any] = field(default_factory=dict)
    id: Id = None
    latch: bool = False


@dataclass(frozen=True)
class Subscribe:
    topic: str
    id: Id = None
    type: str = ""
    throttle_rate: int = 0
    queue_length: int = 0
    fragment_size: int = 0
    compression: Compression = Compression.NONE


@dataclass(frozen=True)
class Unsubscribe:
    topic: str
    id: Id = None


@dataclass(frozen=True)
class CallService:
    service: str
    id: Id = None
    args: Any = field(default_factory=dict)
    fragment_size: int = 0
    compression: Compression = Compression.NONE
    timeout: float = 0.0


@dataclass(frozen=True)
class ServiceResponse:
    service: str
    result: bool
    id: Id = None
    values: Any = None


@dataclass(frozen=True)
class AdvertiseService:
    service: str
    type: str
    id: Id = None


@dataclass(frozen=True)
class UnadvertiseService:
    service: str
    id: Id = None


@dataclass(frozen=True)
class Fragment:
    id: str
    data: str
    num: int
    total: int


@dataclass(frozen=True)
class SetLevel:
    level: Level
    id: Id = None


@dataclass(frozen=True)
class Auth:
    """rosauth's ``auth`` op; accepted and ignored (the gateway authenticates
    at the WebSocket handshake)."""

    id: Id = None


Op = (
    Advertise
    | Unadvertise
    | Publish
    | Subscribe
    | Unsubscribe
    | CallService
    | ServiceResponse
    | AdvertiseService
    | UnadvertiseService
    | Fragment
    | SetLevel
    | Auth
)


# --------------------------------------------------------------------------- field readers


def _req_str(d: dict[str, Any], name: str) -> str:
    v = d.get(name)
    if not isinstance(v, str) or not v:
        raise OpError(f"field {name!r}: expected a non-empty string, got {shown(v)}", field=name)
    return v


def _opt_str(d: dict[str, Any], name: str, default: str = "") -> str:
    v = d.get(name)
    if v is None:
        return default
    if not isinstance(v, str):
        raise OpError(f"field {name!r}: expected a string, got {shown(v)}", field=name)
    return v


#: bound of the integer options (throttle_rate, queue_length, fragment_size, queue_size)
INT_OPTION_MAX = 2**31 - 1
#: bound of a call's ``timeout`` (s): a day
TIMEOUT_MAX_S = 86_400.0


def _opt_int(d: dict[str, Any], name: str, default: int = 0) -> int:
    v = d.get(name)
    if v is None:
        return default
    # an integral float passes (roslibjs may send 0.0); NaN fails every comparison
    if (type(v) is int or type(v) is float) and 0 <= v <= INT_OPTION_MAX and v == int(v):
        return int(v)
    raise OpError(f"field {name!r}: expected an integer in [0, {INT_OPTION_MAX}], got {shown(v)}", field=name)


def _opt_float(d: dict[str, Any], name: str, default: float = 0.0, bound: float = TIMEOUT_MAX_S) -> float:
    v = d.get(name)
    if v is None:
        return default
    if (type(v) is int or type(v) is float) and 0 <= v <= bound:
        return float(v)
    raise OpError(f"field {name!r}: expected a number in [0, {bound:g}], got {shown(v)}", field=name)


def shown(v: Any) -> str:
    """A client's value as an error shows it: at most 40 characters (an
    integer of thousands of digits too, which Python will not even print)."""
    if isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > 64:
        return f"an integer of {v.bit_length()} bits"
    if isinstance(v, (dict, list)):
        return f"{type(v).__name__} of {len(v)}"
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _opt_bool(d: dict[str, Any], name: str, default: bool = False) -> bool:
    v = d.get(name)
    if v is None:
        return default
    if not isinstance(v, bool):
        raise OpError(f"field {name!r}: expected true or false, got {shown(v)}", field=name)
    return v


def valid_id(v: Any) -> bool:
    """Whether ``v`` is an id the protocol echoes: a string, a 64-bit integer or null."""
    return v is None or isinstance(v, str) or (type(v) is int and -(2**63) <= v < 2**63)


def _id(d: dict[str, Any]) -> Id:
    v = d.get("id")
    if valid_id(v):
        return v
    raise OpError(f"field 'id': expected a string or a 64-bit integer, got {shown(v)}", field="id")


def _compression(d: dict[str, Any]) -> Compression:
    v = d.get("compression")
    if v is None:
        return Compression.NONE
    try:
        return Compression(v)
    except ValueError:
        raise OpError(
            f"field 'compression': expected one of {[c.value for c in Compression]}, got {shown(v)}",
            field="compression",
        ) from None


def _msg(d: dict[str, Any], name: str) -> dict[str, Any]:
    v = d.get(name)
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise OpError(f"field {name!r}: expected an object, got {type(v).__name__}", field=name)
    return v


# --------------------------------------------------------------------------- parse


def parse_op(d: dict[str, Any]) -> Op:
    """One rosbridge message (a decoded JSON object) as a typed op."""
    op = d.get("op")
    if not isinstance(op, str):
        raise OpError(f"field 'op': expected a string, got {shown(op)}", field="op")
    if op == "publish":
        return Publish(_req_str(d, "topic"), _msg(d, "msg"), _id(d), _opt_bool(d, "latch"))
    if op == "subscribe":
        return Subscribe(
            _req_str(d, "topic"),
            _id(d),
            _opt_str(d, "type"),
            _opt_int(d, "throttle_rate"),
            _opt_int(d, "queue_length"),
            _opt_int(d, "fragment_size"),
            _compression(d),
        )
    if op == "advertise":
        return Advertise(
            _req_str(d, "topic"), _req_str(d, "type"), _id(d), _opt_bool(d, "latch"), _opt_int(d, "queue_size", 100)
        )
    if op == "unsubscribe":
        return Unsubscribe(_req_str(d, "topic"), _id(d))
    if op == "unadvertise":
        return Unadvertise(_req_str(d, "topic"), _id(d))
    if op == "call_service":
        args = d.get("args")
        if args is None:
            args = {}
        if not isinstance(args, (dict, list)):
            raise OpError(f"field 'args': expected an object or a list, got {type(args).__name__}", field="args")
        return CallService(
            _req_str(d, "service"),
            _id(d),
            args,
            _opt_int(d, "fragment_size"),
            _compression(d),
            _opt_float(d, "timeout"),
        )
    if op == "service_response":
        result = d.get("result", True)
        if not isinstance(result, bool):
            raise OpError(f"field 'result': expected true or false, got {shown(result)}", field="result")
        return ServiceResponse(_req_str(d, "service"), result, _id(d), d.get("values"))
    if op == "advertise_service":
        return AdvertiseService(_req_str(d, "service"), _req_str(d, "type"), _id(d))
    if op == "unadvertise_service":
        return UnadvertiseService(_req_str(d, "service"), _id(d))
    if op == "fragment":
        fid = _id(d)
        if fid is None:
            raise OpError("field 'id': expected a string or an integer, got None", field="id")
        data = d.get("data")
        if not isinstance(data, str):
            raise OpError(f"field 'data': expected a string, got {type(data).__name__}", field="data")
        for name in ("num", "total"):
            v = d.get(name)
            if type(v) is not int or not 0 <= v <= INT_OPTION_MAX:
                raise OpError(
                    f"field {name!r}: expected an integer in [0, {INT_OPTION_MAX}], got {shown(v)}", field=name
                )
        return Fragment(str(fid), data, d["num"], d["total"])
    if op == "set_level":
        return SetLevel(Level.parse(_req_str(d, "level")), _id(d))
    if op == "auth":
        return Auth(_id(d))
    raise OpError(f"field 'op': unknown op {shown(op)}", field="op", cause="gateway:unknown_op")


def canonical_type(name: str) -> str:
    """``pkg/msg/Type`` (ROS 2) and ``pkg/Type`` (ROS 1) both as ``pkg/Type``."""
    parts = name.split("/")
    if len(parts) == 3 and parts[1] in ("msg", "srv"):
        return f"{parts[0]}/{parts[2]}"
    return name
