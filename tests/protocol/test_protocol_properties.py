"""Property tests: every frame type round-trips; hostile input raises only ProtocolError."""

from __future__ import annotations

import json
from typing import Any

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sarw_edge.errors import ProtocolError
from sarw_edge.protocol import REGISTRY, decode, encode, from_json, from_plain, to_json, to_plain
from sarw_edge.protocol.examples import examples
from tests.protocol.reference import load_schema, normalise, ref_decode
from tests.protocol.settings import protocol_settings
from tests.protocol.strategies import anything, for_struct

SCHEMA = load_schema()
VECTORS = {name: encode(f) for name, f in examples().items()}
SCALE = 8 / max(8, len(REGISTRY))  # every frame type together gets about 8 properties' worth


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_round_trip(name: str) -> None:
    @protocol_settings(SCALE)
    @given(for_struct(REGISTRY[name]))
    def prop(frame: Any) -> None:
        data = encode(frame)
        back = decode(data)
        assert back == frame and encode(back) == data
        text = to_json(frame)
        assert from_json(text) == frame and to_json(from_json(text)) == text
        assert ref_decode(data, SCHEMA) == normalise(to_plain(back))

    prop()


def _decode_only_protocol_errors(data: bytes) -> None:
    """Decoding gives a frame or a ProtocolError, and never through the codec's
    last-resort net (cause "malformed": a validator that crashed)."""
    try:
        decode(data)
    except ProtocolError as err:
        assert err.cause != "malformed", f"a validator crashed: {err}"


@protocol_settings()
@given(st.binary(max_size=300))
def test_random_bytes_raise_only_protocol_error(data: bytes) -> None:
    _decode_only_protocol_errors(data)


@protocol_settings(2)
@given(st.sampled_from(sorted(VECTORS)), st.data())
def test_mutated_vectors_raise_only_protocol_error(name: str, data: st.DataObject) -> None:
    raw = bytearray(VECTORS[name])
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(["flip", "cut", "insert", "set"]))
        i = data.draw(st.integers(0, max(0, len(raw) - 1)))
        if op == "flip" and raw:
            raw[i] ^= 1 << data.draw(st.integers(0, 7))
        elif op == "cut":
            del raw[i:]
        elif op == "insert":
            raw[i:i] = data.draw(st.binary(min_size=1, max_size=9))
        elif raw:
            raw[i] = data.draw(st.sampled_from([0xC1, 0xC7, 0xD4, 0xDC, 0xDE, 0xCF, 0xD3, 0xCB, 0xC0, 0xFF]))
    _decode_only_protocol_errors(bytes(raw))


@protocol_settings(2)
@given(st.sampled_from(sorted(VECTORS)), st.data(), anything)
def test_hostile_values_in_valid_frames_raise_only_protocol_error(name: str, data: st.DataObject, value: Any) -> None:
    """Replace one value anywhere in a valid frame by any msgpack value."""
    plain = msgpack.unpackb(VECTORS[name], raw=False)
    paths: list[tuple[Any, Any]] = []

    def walk(node: Any) -> None:
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else []
        for k, v in items:
            paths.append((node, k))
            walk(v)

    walk(plain)
    node, k = data.draw(st.sampled_from(paths))
    node[k] = value
    _decode_only_protocol_errors(msgpack.packb(plain, use_bin_type=True))


@protocol_settings()
@given(anything)
def test_any_msgpack_value_raises_only_protocol_error(value: Any) -> None:
    _decode_only_protocol_errors(msgpack.packb(value, use_bin_type=True))
    _decode_only_protocol_errors(msgpack.packb({"header": {"schema": "head_pose", "version": [1, 0]}, "pose": value}))


@protocol_settings()
@given(st.sampled_from(sorted(VECTORS)), st.data())
def test_mutated_json_raises_only_protocol_error(name: str, data: st.DataObject) -> None:
    text = to_json(decode(VECTORS[name]))
    i = data.draw(st.integers(0, len(text)))
    j = data.draw(st.integers(i, min(len(text), i + 6)))
    bad = (
        text[:i]
        + data.draw(st.sampled_from(["", "1e999", "-", "null", "[]", "{}", '"x"', "9" * 30, "[[[[", "NaN", "true"]))
        + text[j:]
    )
    try:
        from_json(bad)
    except ProtocolError as err:
        assert err.cause != "malformed", f"a validator crashed: {err}"
    try:
        from_plain(json.loads(bad))
    except ValueError:  # not JSON at all
        pass
    except ProtocolError as err:
        assert err.cause != "malformed", f"a validator crashed: {err}"
