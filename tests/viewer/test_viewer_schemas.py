"""The viewer's JSON Schemas are foxglove-sdk's schemas of the well-known
types, and every message the viewer renders is valid under its schema."""

from __future__ import annotations

from typing import Any

import foxglove.messages as fm
import jsonschema
import numpy as np
import pytest

from sarw_edge.sceneview.primitives import (
    CloudFrame,
    Color,
    Entity,
    GridFrame,
    ImageFrame,
    Label,
    LineMode,
    Lines,
    LogFrame,
    LogLevel,
    Mesh,
    Output,
    Pose3,
    SceneFrame,
    Shape,
    ShapeKind,
    Transform,
    TransformFrame,
)
from sarw_edge.viewer.render import render
from sarw_edge.viewer.schemas import SCHEMAS, _Descriptors

RED = Color(1.0, 0.0, 0.0)
OUTPUTS: list[Output] = [
    SceneFrame(
        "/scene/holograms",
        12.5,
        (
            Entity(
                "apple",
                "map",
                meshes=(Mesh(np.eye(3, dtype=np.float32), np.array([[0, 1, 2]], np.uint32), RED),),
                shapes=tuple(Shape(k, Pose3(), (0.1, 0.2, 0.3), RED) for k in ShapeKind),
                labels=(Label("apple [r1]", (0.0, 0.0, 1.0), RED),),
                lines=tuple(Lines(np.zeros((2, 3)), RED, mode) for mode in LineMode),
                metadata=(("owner", "r1"),),
            ),
        ),
    ),
    TransformFrame("/tf/robots", 3.0, (Transform("map", "robot/r1", 3.0, (1.0, 2.0, 0.0)),)),
    GridFrame("/regions/h1", 1.0, "map", Pose3(), 0.2, np.array([[0, 1], [2, 3]], np.uint8), {1: RED}, {1: "occluded"}),
    CloudFrame(
        "/cloud_aug/r1",
        1.0,
        "camera",
        np.zeros((4, 3), np.float32),
        np.zeros((4, 3), np.uint8),
        np.zeros(4, np.uint16),
    ),
    ImageFrame("/color_aug/r1", 1.0, "camera", "rgb8", np.zeros((2, 3, 3), np.uint8)),
    LogFrame("/log", 4.0, LogLevel.INFO, "game", "apple collected"),
]


@pytest.mark.parametrize("out", OUTPUTS, ids=lambda o: o.topic)
def test_every_rendered_message_is_valid_under_its_schema(out: Output) -> None:
    name, msg = render(out)
    jsonschema.Draft202012Validator(SCHEMAS[name]).validate(msg)


def test_the_schemas_are_the_sdks_types() -> None:
    sdk = [fm.SceneUpdate, fm.FrameTransforms, fm.PointCloud, fm.Grid, fm.RawImage, fm.Log]
    assert sorted(SCHEMAS) == sorted(t.get_schema().name for t in sdk)
    for name, schema in SCHEMAS.items():
        assert schema["title"] == name and schema["required"] == list(schema["properties"])
    entity = SCHEMAS["foxglove.SceneUpdate"]["properties"]["entities"]["items"]
    assert entity["properties"]["timestamp"]["required"] == ["sec", "nsec"]  # Foxglove's JSON time
    assert SCHEMAS["foxglove.RawImage"]["properties"]["data"]["contentEncoding"] == "base64"


def test_a_message_missing_a_field_is_invalid() -> None:
    name, msg = render(OUTPUTS[-1])
    incomplete: dict[str, Any] = {k: v for k, v in msg.items() if k != "line"}
    with pytest.raises(jsonschema.ValidationError, match="'line' is a required property"):
        jsonschema.validate(incomplete, SCHEMAS[name])


def test_the_scene_views_log_levels_are_foxgloves() -> None:
    for lv in LogLevel:
        assert getattr(fm.LogLevel, lv.name.capitalize()).value == lv.value


@pytest.mark.parametrize("data", [b"\x0a\x05ab", b"\x0a", b"\x0f"])
def test_a_broken_descriptor_is_a_clear_error(data: bytes) -> None:
    with pytest.raises(ValueError, match="protobuf descriptor"):
        _Descriptors(data)
