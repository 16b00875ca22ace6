"""rosbridge v2 on the wire: WebSocket payloads to JSON objects and back.

Incoming, as the reference server (rosbridge_suite) tolerates it:

* text frames holding JSON, and binary frames holding JSON text (ROS# sends
  binary frames) or a CBOR map;
* several JSON objects in one frame, fields in any order, ``"id": null``;
* nested at most ``max_depth`` levels (:data:`MAX_DEPTH`; the op object is
  level 1): deeper input is refused as a :class:`WireError` (cause
  ``gateway:too_deep``), never a parser's recursion error.

Outgoing JSON is compact and ASCII-only (``\\uXXXX`` escapes), which ROS#
decodes as ASCII. ``cbor`` replies are binary frames encoded with ``cbor2``
(a dependency of sarw-edge).

Big outgoing messages are split into ``fragment`` ops
(:func:`fragments`); incoming fragments are put back together by a
:class:`Reassembler`, bounded in bytes and in pending messages.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import cbor2

from sarw_edge.errors import GatewayError

_decoder = json.JSONDecoder()
_encoder = json.JSONEncoder(ensure_ascii=True, separators=(",", ":"), allow_nan=False)


#: how deep a rosbridge message may nest (the op object is level 1); the
#: deepest standard ROS messages need about 8
MAX_DEPTH = 64


class WireError(GatewayError):
    """A payload that is not rosbridge JSON (or CBOR)."""

    cause = "gateway:wire"


def _too_deep(max_depth: int) -> WireError:
    return WireError(
        f"frame: expected JSON nested at most {max_depth} levels deep, got deeper",
        field="frame",
        cause="gateway:too_deep",
    )


def check_depth(obj: Any, max_depth: int = MAX_DEPTH) -> None:
    """Refuse ``obj`` nested deeper than ``max_depth`` (a walk level by level,
    with no recursion, that stops at the first level too deep)."""
    level = [obj]
    depth = 1
    while level:
        if depth > max_depth:
            raise _too_deep(max_depth)
        nxt: list[Any] = []
        for v in level:
            if type(v) is not dict and type(v) is not list:
                continue
            for x in v.values() if type(v) is dict else v:
                if type(x) is dict or type(x) is list:
                    nxt.append(x)
        level = nxt
        depth += 1


def _checked(obj: Any, text: str | bytes, max_depth: int) -> None:
    # a text with fewer brackets than the limit cannot nest deeper: the walk
    # is skipped for most messages (a pose has six)
    if isinstance(text, str):
        opened = text.count("{") + text.count("[")
    else:
        opened = max_depth + 1  # CBOR: no cheap bound
    if opened > max_depth:
        check_depth(obj, max_depth)


def dumps(obj: Any) -> str:
    """Compact ASCII-only JSON; NaN and infinities are refused (not JSON)."""
    try:
        return _encoder.encode(obj)
    except (TypeError, ValueError) as err:
        raise WireError(f"message: expected JSON-serialisable values, got {err}", field="msg") from err


def decode_text(text: str, max_depth: int = MAX_DEPTH) -> list[dict[str, Any]]:
    """Every JSON object in ``text`` (usually one). Raises :class:`WireError`
    naming what came when the text is not a sequence of JSON objects, or
    nests deeper than ``max_depth``."""
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as err:
        if err.msg != "Extra data":
            raise WireError(
                f"frame: expected JSON, got {_shown(text)} ({err.msg} at {err.pos})", field="frame"
            ) from None
        return _decode_many(text, max_depth)
    except RecursionError:  # deeper than the parser goes (about 1,000 levels)
        raise _too_deep(max_depth) from None
    except ValueError as err:  # an integer of more than 4,300 digits
        raise WireError(f"frame: expected JSON numbers Python can read, got {str(err)[:80]}", field="frame") from None
    if not isinstance(obj, dict):
        raise WireError(f"frame: expected a JSON object, got {type(obj).__name__}", field="frame")
    _checked(obj, text, max_depth)
    return [obj]


def decode_object(text: str, max_depth: int = MAX_DEPTH, what: str = "msg_json") -> dict[str, Any]:
    """One JSON object (a message relayed by another gateway), checked as a
    client's would be: JSON, an object, at most ``max_depth`` deep."""
    try:
        obj = json.loads(text)
    except RecursionError:
        raise _too_deep(max_depth) from None
    except ValueError as err:
        raise WireError(f"{what}: expected JSON, got {_shown(text)} ({str(err)[:60]})", field=what) from None
    if not isinstance(obj, dict):
        raise WireError(f"{what}: expected a JSON object, got {type(obj).__name__}", field=what)
    _checked(obj, text, max_depth)
    return obj


def _decode_many(text: str, max_depth: int) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    pos, n = 0, len(text)
    while True:
        while pos < n and text[pos] in " \t\r\n":
            pos += 1
        if pos >= n:
            _checked(out, text, max_depth + 1)  # the list adds a level
            return out
        try:
            obj, pos = _decoder.raw_decode(text, pos)
        except json.JSONDecodeError as err:
            raise WireError(
                f"frame: expected JSON, got {_shown(text)} ({err.msg} at {err.pos})", field="frame"
            ) from None
        except RecursionError:
            raise _too_deep(max_depth) from None
        except ValueError as err:
            raise WireError(
                f"frame: expected JSON numbers Python can read, got {str(err)[:80]}", field="frame"
            ) from None
        if not isinstance(obj, dict):
            raise WireError(f"frame: expected a JSON object, got {type(obj).__name__}", field="frame")
        out.append(obj)


def decode_binary(data: bytes, max_depth: int = MAX_DEPTH) -> list[dict[str, Any]]:
    """A binary frame: JSON text (ROS#) or, failing that, one CBOR map."""
    head = data.lstrip()[:1]
    if head == b"{":
        try:
            return decode_text(data.decode("utf-8"), max_depth)
        except UnicodeDecodeError as err:
            raise WireError(f"frame: expected UTF-8 JSON, got undecodable byte at {err.start}", field="frame") from None
    try:
        obj = cbor2.loads(data)
    except RecursionError:
        raise _too_deep(max_depth) from None
    except Exception as err:  # cbor2 raises several types
        raise WireError(f"frame: expected JSON or CBOR, got {_shown(data)} ({err})", field="frame") from None
    if not isinstance(obj, dict):
        raise WireError(f"frame: expected a CBOR map, got {type(obj).__name__}", field="frame")
    _checked(obj, data, max_depth)
    return [obj]


def cbor_dumps(obj: Any) -> bytes:
    data: bytes = cbor2.dumps(obj)
    return data


def publish_text(topic: str, msg_json: str) -> str:
    """The outgoing ``publish`` op: only op, topic and msg, as the reference server."""
    return '{"op":"publish","topic":' + dumps(topic) + ',"msg":' + msg_json + "}"


def fragments(text: str, size: int, frag_id: str) -> list[str]:
    """``text`` split into ``fragment`` ops of at most ``size`` characters of data."""
    if size <= 0:
        raise WireError(f"fragment_size: expected > 0, got {size}", field="fragment_size")
    parts = [text[i : i + size] for i in range(0, len(text), size)] or [""]
    total = len(parts)
    fid = dumps(frag_id)
    return [
        '{"op":"fragment","id":' + fid + ',"data":' + dumps(p) + ',"num":' + str(i) + ',"total":' + str(total) + "}"
        for i, p in enumerate(parts)
    ]


@dataclass
class _Partial:
    total: int
    parts: dict[int, str] = field(default_factory=dict)
    size: int = 0


class Reassembler:
    """Puts ``fragment`` ops back together, per sender.

    At most ``max_pending`` messages are in progress (the oldest is dropped)
    and a message may hold at most ``max_bytes`` characters.
    """

    def __init__(self, max_bytes: int, max_pending: int = 16) -> None:
        self.max_bytes = max_bytes
        self.max_pending = max_pending
        self._partial: OrderedDict[str, _Partial] = OrderedDict()
        self.dropped = 0

    def add(self, frag_id: str, data: str, num: int, total: int) -> str | None:
        """Add one fragment; returns the whole text when the last one arrives."""
        if total < 1 or not 0 <= num < total:
            raise WireError(f"fragment num/total: expected 0 <= num < total, got {num}/{total}", field="num")
        p = self._partial.get(frag_id)
        if p is None or p.total != total:
            p = _Partial(total)
            self._partial[frag_id] = p
            while len(self._partial) > self.max_pending:
                self._partial.popitem(last=False)
                self.dropped += 1
        if num not in p.parts:
            p.size += len(data)
        p.parts[num] = data
        if p.size > self.max_bytes:
            del self._partial[frag_id]
            raise WireError(
                f"fragment {frag_id!r}: message exceeds max_message_bytes ({p.size} > {self.max_bytes})",
                field="data",
                cause="gateway:too_big",
            )
        if len(p.parts) < total:
            return None
        del self._partial[frag_id]
        return "".join(p.parts[i] for i in range(total))


def _shown(data: str | bytes, n: int = 60) -> str:
    s = repr(data[:n])
    return s + ("..." if len(data) > n else "")
