"""Key expressions: every stream builds and parses back, ids are checked, and
zenoh's wildcard semantics are followed."""

from __future__ import annotations

import re

import pytest

from sarw_edge.errors import KeyExprError
from sarw_edge.protocol import keys


def _ids(template: str) -> dict[str, str]:
    return {n: ("a/b.c" if n == "topic" else f"{n}-1") for n in re.findall(r"{(\w+)}", template)}


@pytest.mark.parametrize("stream", sorted(keys.STREAMS))
def test_every_stream_round_trips(stream: str) -> None:
    template, _schemas = keys.STREAMS[stream]
    ids = _ids(template)
    key = keys.key("lab", stream, **ids)
    assert key.startswith("sarw/lab/") and "//" not in key
    parsed = keys.parse(key)
    assert (parsed.workspace, parsed.stream, parsed.ids) == ("lab", stream, ids)
    assert keys.matches(keys.pattern("lab", stream), key)
    assert keys.matches(keys.workspace_pattern("lab"), key)
    assert not keys.matches(keys.workspace_pattern("other"), key)


def test_templates_are_unambiguous() -> None:
    """No key of one stream parses as another."""
    for stream, (template, _s) in keys.STREAMS.items():
        assert keys.parse(keys.key("ws", stream, **_ids(template))).stream == stream


@pytest.mark.parametrize("bad", ["", "a b", "a/b", "*", "**", "a$*", "é", "a\nb"])
def test_ids_are_single_safe_chunks(bad: str) -> None:
    with pytest.raises(KeyExprError, match="expected letters"):
        keys.key("lab", "human.head", human_id=bad)
    with pytest.raises(KeyExprError):
        keys.key(bad, "human.head", human_id="alice")


@pytest.mark.parametrize("topic", ["/chatter", "a//b", "", "a/", "a/*"])
def test_ros_topics_have_no_empty_or_wild_chunks(topic: str) -> None:
    with pytest.raises(KeyExprError, match="ros topic"):
        keys.key("lab", "ros", topic=topic)


def test_missing_id_and_unknown_stream() -> None:
    with pytest.raises(KeyExprError, match="needs id 'human_id'"):
        keys.key("lab", "human.head")
    with pytest.raises(KeyExprError, match="unknown stream"):
        keys.key("lab", "human.nose", human_id="a")


@pytest.mark.parametrize(
    "key",
    [
        "sarw/lab",
        "sarw/lab/human/alice",
        "sarw/lab/human/alice/head/extra",
        "other/lab/human/a/head",
        "sarw/lab/ros//x",
    ],
)
def test_parse_refuses_non_streams(key: str) -> None:
    with pytest.raises(KeyExprError):
        keys.parse(key)


@pytest.mark.parametrize(
    ("expr", "key", "ok"),
    [
        ("sarw/lab/**", "sarw/lab/human/a/head", True),
        ("sarw/*/human/*/head", "sarw/lab/human/a/head", True),
        ("sarw/*/human/*/head", "sarw/lab/human/a/head_map", False),
        ("sarw/lab/human/**/head", "sarw/lab/human/head", True),
        ("sarw/lab/*", "sarw/lab/human/a", False),
        ("sarw/lab/human/a$*/head", "sarw/lab/human/alice/head", True),
        ("sarw/lab/human/b$*/head", "sarw/lab/human/alice/head", False),
    ],
)
def test_matches_follows_zenoh(expr: str, key: str, ok: bool) -> None:
    assert keys.matches(expr, key) is ok


def test_only_the_streams_of_shared_manipulation_are_express() -> None:
    express = [
        keys.key("ws", "hologram.move", hologram_id="h1", agent_id="alice"),
        keys.key("ws", "holograms.move", agent_id="sim"),
        keys.key("ws", "hologram.state", hologram_id="h1"),
        keys.key("ws", "holograms.state"),
        keys.key("ws", "coord.ownership", hologram_id="h1"),
    ]
    batched = [
        keys.key("ws", "robot.pose", robot_id="r1"),
        keys.key("ws", "robot.cloud", robot_id="r1"),
        keys.key("ws", "human.head", human_id="alice"),
        keys.key("ws", "ros", topic="chatter"),
        "sarw/ws/not/a/stream",
        "elsewhere/entirely",
    ]
    assert all(keys.is_express(k) for k in express)
    assert not any(keys.is_express(k) for k in batched)
