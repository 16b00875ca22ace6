"""Frames on keys: decode a sample and check it against its key.

The checks a bus adapter runs on every sample it receives: the bytes decode
to a frame, the frame's schema is one the stream carries, and every id in the
key agrees with the same id inside the frame (the acting agent of a claim,
release or move too: a frame whose ``agent_id`` differs from its key's is
refused, cause ``key_id``, before any node sees it). The Encoding is a hint only: a
sample without one (the zenoh CLI's ``put``) decodes all the same.
"""

from __future__ import annotations

from typing import TypeVar

from sarw_edge.errors import KeyExprError, ValidationError
from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import DEFAULT_LIMITS, ENCODING_PREFIX, Limits, decode
from sarw_edge.protocol.frames import Frame, HologramMoves, HologramStates

F = TypeVar("F", bound=Frame)


def check_key(key: str | keys.ParsedKey, frame: Frame) -> None:
    """Raise unless ``frame`` may travel on ``key``."""
    parsed = keys.parse(key) if isinstance(key, str) else key
    allowed = parsed.schemas
    if allowed and frame.SCHEMA not in allowed:
        raise KeyExprError(
            f"field 'header.schema': expected one of {list(allowed)} (what stream {parsed.stream!r} carries), "
            f"got {frame.SCHEMA!r}",
            field="header.schema",
            cause="key_schema",
        )
    for name, value in parsed.ids.items():
        if isinstance(frame, HologramStates) and name == "hologram_id":
            for i, st in enumerate(frame.states):
                if st.hologram_id != value:
                    raise ValidationError(
                        f"states[{i}].hologram_id", f"{value!r} (the id in the key)", st.hologram_id, cause="key_id"
                    )
            continue
        if isinstance(frame, HologramMoves) and name == "agent_id":
            # the key names the one agent acting: every move must be its own
            for i, mv in enumerate(frame.moves):
                if mv.agent_id != value:
                    raise ValidationError(
                        f"moves[{i}].agent_id", f"{value!r} (the agent in the key)", mv.agent_id, cause="key_agent"
                    )
            continue
        actual = getattr(frame, name, None)
        if actual is not None and actual != value:
            raise ValidationError(name, f"{value!r} (the id in the key)", actual, cause="key_id")


def schema_hint(encoding: str | None) -> str | None:
    """The schema named by an Encoding ``application/msgpack;sarw.<schema>.v<n>``."""
    if not encoding or not encoding.startswith(ENCODING_PREFIX):
        return None
    _, _, suffix = encoding.partition(";")
    if suffix.startswith("sarw."):
        return suffix[5:].rsplit(".v", 1)[0]
    return None


def decode_sample(
    key: str,
    payload: bytes | bytearray | memoryview,
    expected: type[F] | None = None,
    limits: Limits = DEFAULT_LIMITS,
) -> F:
    """Decode ``payload`` received on ``key`` and check the two agree."""
    frame: F = decode(payload, expected, limits)
    check_key(key, frame)
    return frame
