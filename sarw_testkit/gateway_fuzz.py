"""A fuzz target for the gateway's message parsing: :func:`fuzz_gateway`.

``fuzz_gateway(data)`` turns one input into what a WebSocket client could
send and runs it through the gateway as it runs in a device: the payload
decoder, the op parser, the hub, and the gateway node's handlers (mapped
topics to poses, meshes and images, holds, workspace services,
pass-through), with a coordinator node, under the lockstep driver (no
sockets). The first byte picks how the rest is used:

* as a text frame, or as a binary frame (JSON or CBOR), as it is;
* as the seed of a structured message, sent as JSON text or as CBOR: a
  rosbridge op on a mapped or an unmapped topic, a service call or a
  fragment, valid except for one field replaced by a value built from the
  bytes (integers of hundreds or thousands of digits, NaN and infinities,
  deep nesting, wrong types, odd strings).

Every input is either taken or refused as one of the project's errors,
counted by the hub or the node: anything raised out of this function is a
bug (``tools/fuzz.py`` runs it long; the suite runs it short).
"""

from __future__ import annotations

import json
import math
from typing import Any

import cbor2

from sarw_edge.errors import GatewayError
from sarw_edge.gateway.payload import WireError, check_depth
from sarw_edge.gateway.server import InlineRunner
from sarw_edge.gateway.session import ClientSession
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.kinds.gateway import Gateway
from sarw_edge.node.lockstep import Lockstep

WS = "fz"

_NAMES = [
    "x",
    "y",
    "z",
    "w",
    "header",
    "stamp",
    "secs",
    "nsecs",
    "sec",
    "nanosec",
    "frame_id",
    "seq",
    "pose",
    "position",
    "orientation",
    "transforms",
    "child_frame_id",
    "transform",
    "translation",
    "rotation",
    "data",
    "format",
    "vertices",
    "triangles",
    "vertex_indices",
    "op",
    "topic",
    "id",
    "msg",
    "type",
    "args",
    "service",
    "values",
    "result",
    "level",
    "num",
    "total",
    "latch",
    "queue_length",
    "throttle_rate",
    "fragment_size",
    "compression",
    "timeout",
    "hologram_id",
    "agent_id",
    "goal_id",
    "status",
]

_POSE = {
    "header": {"seq": 1, "stamp": {"secs": 1, "nsecs": 2}, "frame_id": "Unity"},
    "pose": {"position": {"x": 1.0, "y": 2.0, "z": 0.5}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
}
_TF = {
    "transforms": [
        {
            "header": {"stamp": {"sec": 1, "nanosec": 0}, "frame_id": "Unity"},
            "child_frame_id": "h1",
            "transform": {"translation": {"x": 1.0, "y": 0.0, "z": 0.0}, "rotation": {"w": 1.0}},
        }
    ]
}
_MESH = {
    "vertices": [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 1.0, "y": 0.0, "z": 0.0}, {"x": 0.0, "y": 1.0, "z": 0.0}],
    "triangles": [{"vertex_indices": [0, 1, 2]}],
}
_IMAGE = {"header": {"stamp": {"secs": 3, "nsecs": 0}}, "format": "jpeg", "data": "/9j/4AAQ"}

#: valid rosbridge messages; one field of a copy is replaced by a fuzzed value
TEMPLATES: tuple[dict[str, Any], ...] = (
    {"op": "publish", "topic": "/alice/head", "msg": _POSE},
    {"op": "publish", "topic": "/bob/head", "msg": _POSE},
    {"op": "publish", "topic": "/alice/hologram/h1", "msg": _POSE},
    {"op": "publish", "topic": "/alice/holograms", "msg": _TF},
    {"op": "publish", "topic": "/alice/release", "msg": {"data": "h1"}},
    {"op": "publish", "topic": "/bob/spatial_mesh", "msg": _MESH},
    {"op": "publish", "topic": "/alice/camera/compressed", "msg": _IMAGE},
    {"op": "publish", "topic": "/chatter", "msg": {"data": "hi"}},
    {"op": "advertise", "topic": "/chatter", "type": "std_msgs/String"},
    {"op": "subscribe", "topic": "/alice/hologram/h1", "type": "geometry_msgs/PoseStamped", "throttle_rate": 0},
    {"op": "subscribe", "topic": "/chatter", "queue_length": 1, "fragment_size": 40, "compression": "cbor"},
    {"op": "unsubscribe", "topic": "/chatter", "id": "s1"},
    {"op": "call_service", "service": "/sarw/claim", "args": {"hologram_id": "h1"}, "id": "c1"},
    {"op": "call_service", "service": "/sarw/release", "args": {"hologram_id": "h1"}, "id": "c2"},
    {"op": "call_service", "service": "/sarw/list_holograms", "id": 3},
    {"op": "call_service", "service": "/rosapi/topic_type", "args": {"topic": "/chatter"}},
    {"op": "call_service", "service": "/elsewhere", "args": [1, 2], "timeout": 0.5},
    {"op": "advertise_service", "service": "/add", "type": "rospy_tutorials/AddTwoInts"},
    {"op": "service_response", "service": "/add", "id": "service_request:/add:1", "values": {"sum": 3}},
    {"op": "fragment", "id": "f1", "data": '{"op":"set_level",', "num": 0, "total": 2},
    {"op": "fragment", "id": "f1", "data": '"level":"error"}', "num": 1, "total": 2},
    {"op": "set_level", "level": "info"},
)


class _Bytes:
    """The fuzzer's bytes as a stream of choices (zeros once used up)."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0

    def byte(self) -> int:
        b = self.data[self.pos] if self.pos < len(self.data) else 0
        self.pos += 1
        return b

    def take(self, n: int) -> bytes:
        out = self.data[self.pos : self.pos + n]
        self.pos += n
        return out


def _value(s: _Bytes, depth: int = 0) -> Any:
    """A JSON-like value chosen by the bytes."""
    k = s.byte() % (14 if depth < 6 else 10)
    if k == 0:
        digits = s.byte() * (2 if s.byte() & 1 else 20)  # up to 5,100 digits
        return 10**digits * (-1 if s.byte() & 1 else 1)
    if k == 1:
        return (math.nan, math.inf, -math.inf, 1e300, -1e308, 5e-324, -0.0)[s.byte() % 7]
    if k == 2:
        return int.from_bytes(s.take(8), "little", signed=True)
    if k == 3:
        return s.byte() / 7.0 - 10.0
    if k == 4:
        return s.take(s.byte() % 16).decode("utf-8", "replace")
    if k == 5:
        return (True, False, None, "", "h1", "/chatter", "\u0000", "\ud7ff\u2028")[s.byte() % 8]
    if k == 6:
        return [[]] * 0 if s.byte() & 1 else {}
    if k == 7:
        n = s.byte()
        return _deep(n * 64, s.byte() & 1)  # up to 16k levels
    if k in (8, 9):
        return _NAMES[s.byte() % len(_NAMES)]
    if k in (10, 11):
        return [_value(s, depth + 1) for _ in range(s.byte() % 4)]
    return {_NAMES[s.byte() % len(_NAMES)]: _value(s, depth + 1) for _ in range(s.byte() % 4)}


def _deep(n: int, as_lists: int) -> Any:
    v: Any = 0
    for _ in range(n):
        v = [v] if as_lists else {"a": v}
    return v


def _replace(obj: Any, s: _Bytes, new: Any) -> Any:
    """``obj`` with one of its values (chosen by the bytes, maybe itself) replaced by ``new``."""
    if not isinstance(obj, (dict, list)) or not obj or s.byte() % 4 == 0:
        return new
    if isinstance(obj, dict):
        keys = list(obj)
        k = keys[s.byte() % len(keys)]
        if s.byte() % 8 == 0:  # a field the message does not have
            return {**obj, _NAMES[s.byte() % len(_NAMES)]: new}
        return {**obj, k: _replace(obj[k], s, new)}
    i = s.byte() % len(obj)
    return [*obj[:i], _replace(obj[i], s, new), *obj[i + 1 :]]


def message(data: bytes) -> Any:
    """A template message with one fuzzed field."""
    s = _Bytes(data)
    base = TEMPLATES[s.byte() % len(TEMPLATES)]
    return _replace(base, s, _value(s))


def structured(data: bytes) -> str:
    """:func:`message` as JSON text (NaN and Infinity as clients may send them)."""
    try:
        return json.dumps(message(data))
    except (ValueError, RecursionError):  # too deep or too long an integer for json.dumps
        return "[" * 50_000 if data[-1:] == b"\x00" else '{"x": ' + "9" * 5000 + "}"


def structured_cbor(data: bytes) -> bytes:
    """:func:`message` as a CBOR frame."""
    msg = message(data)
    try:
        check_depth(msg, 300)  # cbor2's encoder has no depth guard (it crashes the process)
        return bytes(cbor2.dumps(msg))
    except (WireError, ValueError, RecursionError, cbor2.CBOREncodeError):
        return b"\x81" * 50_000  # an array of an array of ...


class _World:
    def __init__(self) -> None:
        self.ls = Lockstep(WS, health=False)
        self.ls.add(
            CoordinatorNode,
            "coord",
            {"claim_window_ms": 0.0, "holograms": [{"id": "h1", "model": "tomato", "position": [1.0, 1.0, 0.8]}]},
        )
        self.gw = self.ls.add(
            Gateway,
            "gw",
            {"headsets": [{"human_id": "alice"}, {"human_id": "bob", "axes": "unity", "time": "ros2"}]},
        )
        assert isinstance(self.gw.runner, InlineRunner)
        self.runner: InlineRunner = self.gw.runner
        self.client: ClientSession = self.runner.connect()
        self.inputs = 0

    def feed(self, payload: str | bytes) -> None:
        self.runner.feed(self.client, payload)
        self.ls.run_until(self.ls.clock.now() + 0.01)
        self.client.data_to_send()
        self.inputs += 1
        if self.inputs % 200 == 0:  # a fresh connection now and then: bounded hub state
            self.runner.disconnect(self.client)
            self.client = self.runner.connect()


def corpus() -> list[bytes]:
    """Inputs the drills found (each a mode byte and its body), to mutate from."""
    return list(CORPUS)


#: inputs the drills found, each a mode byte (0 text, 1 binary, 2/3 structured) and its body
CORPUS = (
    b"\x00" + b'{"op":"publish","topic":"/alice/head","msg":{"pose":{"position":{"x":' + b"9" * 400 + b"}}}}",
    b"\x00" + b'{"op":"publish","topic":"/chatter","msg":{"data":' + b"[" * 100_000 + b"]" * 100_000 + b"}}",
    b"\x00" + b'{"op":"subscribe","topic":"/t","throttle_rate":1e400,"queue_length":NaN}',
    b"\x00" + b'{"op":"call_service","service":"/rosapi/topic_type","args":{"topic":{}}}',
    b"\x00" + b'{"op":"publish","topic":"/x","id":' + b"7" * 5000 + b"}",
    b"\x01" + b"\x81" * 50_000,
    b"\x01" + cbor2.dumps({"op": "publish", "topic": "/alice/head", "id": 10**5000, "msg": {"x": 10**5000}}),
    b"\x01" + cbor2.dumps({"op": "publish", "topic": "/bob/spatial_mesh", "msg": {"vertices": [{"x": 10**40}]}}),
)


_WORLD: _World | None = None


def world() -> _World:
    global _WORLD
    if _WORLD is None:
        _WORLD = _World()
    return _WORLD


def fuzz_gateway(data: bytes) -> None:
    """Run one fuzzed input through the gateway (see the module's docstring).
    An input the gateway refused (the hub or the node counted it) raises a
    :class:`GatewayError` saying so, as ``tools/fuzz.py``'s targets do; one
    it took returns; anything else raised is a bug."""
    w = world()
    before = w.gw.hub.counters["errors"] + w.gw.rejections.total
    mode = data[0] % 4 if data else 0
    rest = data[1:]
    if mode == 0:
        w.feed(rest.decode("utf-8", "replace"))
    elif mode == 1:
        w.feed(rest)
    elif mode == 2:
        w.feed(structured(rest))
    else:
        w.feed(structured_cbor(rest))
    refused = w.gw.hub.counters["errors"] + w.gw.rejections.total - before
    if refused:
        raise GatewayError(f"refused and counted ({refused} error(s))")
