"""Codecs named ``sarw`` for the zenoh command-line client (PyPI ``zenoh-cli``).

Registered in ``pyproject.toml`` under the entry points
``zenoh_cli.codecs.decoders`` / ``zenoh_cli.codecs.encoders``, so that::

    zenoh --connect tcp/127.0.0.1:7447 --cfg scouting/multicast/enabled:false \\
        subscribe -k 'sarw/**' --decoder sarw

prints every frame as its canonical JSON, one a line, and::

    zenoh --connect tcp/127.0.0.1:7447 put --encoder sarw \\
        -k sarw/lab/robot/bot1/pose -v '{"robot_id": "bot1", "pose": {...}}'

publishes a valid frame. zenoh-cli calls ``decoder(key, payload_bytes) -> str``
with ``key`` a ``zenoh.KeyExpr`` (hence ``str(key)``) and
``encoder(key: str, text: str) -> bytes``. Its ``put`` sets no Encoding on the
sample, which is fine: the Encoding is a hint only. zenoh-cli prints a
traceback for anything an encoder raises, so :func:`encode` ends the command
with one ``error: KEY: ...`` line instead (``SystemExit``, exit status 1);
:func:`encode_json` is the same conversion raising the error.

Pure: no zenoh import (the key is only ever turned into text).
"""

from __future__ import annotations

import json
from typing import Any

from sarw_edge.errors import DecodeError, KeyExprError, ProtocolError
from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import encode as encode_frame
from sarw_edge.protocol.codec import from_plain, to_json
from sarw_edge.protocol.frames import REGISTRY, Frame
from sarw_edge.protocol.sample import check_key, decode_sample


def decode(key: Any, payload: bytes) -> str:
    """msgpack ``payload`` received on ``key`` -> its canonical JSON (one line).

    Never raises: a payload that is not a valid frame for the key gives the
    line ``error: <what is wrong>`` instead, so a subscriber keeps printing.
    """
    try:
        return to_json(decode_sample(str(key), bytes(payload)))
    except ProtocolError as err:
        return "error: " + " ".join(f"{key}: {err}".split())
    except Exception as err:  # a decoder for a CLI must not kill the subscriber
        return "error: " + " ".join(f"{key}: {type(err).__name__}: {err}".split())


def encode(key: Any, text: str) -> bytes:
    """:func:`encode_json` for the command line: a mistake ends the command
    with one ``error:`` line naming the key and the field, no traceback."""
    try:
        return encode_json(key, text)
    except ProtocolError as err:
        raise SystemExit("error: " + " ".join(f"{key}: {err}".split())) from None


def encode_json(key: Any, text: str) -> bytes:
    """Frame JSON typed on the command line -> msgpack bytes for ``key``.

    The JSON is the canonical form, though any key order and spacing will do;
    when the ``header`` (or its ``schema``/``version``) is left out and the
    key's stream carries a single schema, it is filled in from the key. The
    frame is validated and checked against the key; bad input raises a
    :class:`~sarw_edge.errors.ProtocolError` naming the field.
    """
    key = str(key).split("?", 1)[0]  # `zenoh get -s SELECTOR -v JSON` hands the selector
    try:
        obj = json.loads(text)
    except (ValueError, RecursionError) as err:
        raise DecodeError(f"value: expected JSON, got {err}", field="value", cause="json") from err
    parsed = keys.parse(key)
    if isinstance(obj, dict):
        _fill_header(obj, parsed)
    frame: Frame = from_plain(obj)
    check_key(parsed, frame)
    return encode_frame(frame)


def _fill_header(obj: dict[str, Any], parsed: keys.ParsedKey) -> None:
    header = obj.setdefault("header", {})
    if not isinstance(header, dict):
        return  # from_plain names the error
    if "schema" not in header:
        schemas = parsed.schemas
        if len(schemas) != 1:
            raise KeyExprError(
                f"field 'header.schema': expected one of {list(schemas)} (stream {parsed.stream!r} carries "
                f"several), got nothing",
                field="header.schema",
            )
        header["schema"] = schemas[0]
    cls = REGISTRY.get(header["schema"]) if isinstance(header["schema"], str) else None
    if cls is not None and "version" not in header:
        header["version"] = list(cls.VERSION)
