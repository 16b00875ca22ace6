"""Deterministic example frames: one (or more) for every registered schema.

The golden vectors in ``protocols/vectors/`` are these frames encoded
(``tools/gen_protocol.py`` writes them), and the tests check both directions
against them. Hand-written examples below cover the frames whose values matter
to a reader; any other registered frame gets an automatic example built from
its field types (:func:`auto_example`), so a newly added frame has a vector as
soon as the generator is rerun.

Every example's ids agree with :data:`EXAMPLE_IDS`, so :func:`example_key`
gives a key each one may travel on (``sample.check_key`` accepts it).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from enum import Enum
from typing import Any

import numpy as np

from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    REGISTRY,
    AgentKind,
    BodyKeypoints,
    Detection,
    Frame,
    Header,
    HeadPose,
    HologramState,
    HologramStates,
    Image,
    KeypointSpace,
    OwnershipClaim,
    PointCloud,
    Pose,
    RobotPose,
    SpatialMesh,
    VptObject,
    VptObjects,
    VptRegions,
)
from sarw_edge.protocol.frames import (
    Keypoint as KP,
)
from sarw_edge.protocol.types import ArraySpec, Bound, QuatSpec

WORKSPACE = "lab"

#: the value of every id field in the examples (and in their keys)
EXAMPLE_IDS: dict[str, str] = {
    "human_id": "alice",
    "robot_id": "bot1",
    "hologram_id": "cube",
    "agent_id": "bot1",
    "source_id": "bot1",
    "model_hash": "sha256-5f70bf18a086007016e948b04aed3b82103a36bea41755b6cddfaf10ace3c6ef",
    "device_id": "laptop",
    "node_id": "augment",
    "incarnation": "0f3c9a",
    "topic": "chatter",
}

HEADER = Header(stamp=1700000000.25, frame_id="map", source="laptop/augment", seq=42)
POSE = Pose(position=(1.5, -0.25, 1.625), orientation=(0.0, 0.0, 0.6, 0.8))


def _hand_written() -> dict[str, Frame]:
    pts = np.array([[1.0, 0.0, 0.5], [1.25, -0.5, 0.75], [2.0, 0.25, 1.0]], dtype="<f4")
    colors = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], dtype="|u1")
    grid = np.arange(2 * 3 * 2, dtype="|u1").reshape(2, 3, 2) % 5
    frames: list[Frame] = [
        HeadPose(header=HEADER, human_id="alice", pose=POSE, confidence=0.875),
        RobotPose(header=HEADER, robot_id="bot1", pose=POSE, linear=(0.5, 0.0, 0.0), angular=(0.0, 0.0, 0.25)),
        PointCloud(
            header=Header(stamp=1700000000.5, frame_id="bot1/camera", source="bot1/augment", seq=7),
            robot_id="bot1",
            points=pts,
            colors=colors,
            labels=np.array([0, 1, 1], dtype="<u2"),
            label_ids=["cube"],
        ),
        Image(
            header=Header(stamp=1700000000.5, frame_id="bot1/camera", source="bot1/camera", seq=7),
            robot_id="bot1",
            encoding="16UC1",
            pixels=np.array([[1000, 1001, 0], [1500, 65535, 2]], dtype="<u2"),
        ),
        SpatialMesh(
            header=Header(stamp=1700000001.0, frame_id="holo/alice", source="hololens/mesh", seq=1),
            human_id="alice",
            vertices=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype="<f4"),
            faces=np.array([[0, 1, 2], [0, 1, 3]], dtype="<u4"),
        ),
        BodyKeypoints(
            header=Header(stamp=1700000000.5, frame_id="bot1/camera", source="bot1/pose", seq=3),
            robot_id="bot1",
            detections=[
                Detection(
                    keypoints=[
                        KP("left_eye", (2.0, 0.05, 1.6), 0.9),
                        KP("right_eye", (2.0, -0.05, 1.6), 0.875),
                        KP("neck", (2.05, 0.0, 1.45), 0.5),
                    ],
                    space=KeypointSpace.CAMERA,
                    track=4,
                )
            ],
        ),
        HologramStates(
            header=HEADER,
            states=[
                HologramState("cube", EXAMPLE_IDS["model_hash"], POSE, owner="bot1", attached_to="bot1", version=5)
            ],
            epoch=2,
        ),
        OwnershipClaim(
            header=HEADER,
            hologram_id="cube",
            agent_id="bot1",
            agent_kind=AgentKind.ROBOT,
            token="sarw/lab/live/laptop/agent/0f3c9a",
            priority=2,
        ),
        VptObjects(
            header=HEADER,
            human_id="alice",
            eye=(0.0, 0.0, 1.6),
            facing=(1.0, 0.0, 0.0),
            objects=[VptObject("cube", 0.25, 0.125, 0.5, 0.75, False, True, 2.5)],
            worker="vpt-0",
        ),
        VptRegions(
            header=HEADER,
            human_id="alice",
            origin=(-4.0, -4.0, 0.0),
            resolution=0.1,
            grid=grid,
            floor=grid.max(axis=2),
            worker="vpt-0",
        ),
    ]
    return {f.SCHEMA: f for f in frames}


def auto_value(tp: Any, name: str) -> Any:
    """A deterministic value of field type ``tp`` for a field called ``name``."""
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        base, *meta = typing.get_args(tp)
        bounds = [m for m in meta if isinstance(m, Bound)]
        if bounds:
            rest = [m for m in meta if not isinstance(m, Bound)]
            plain = auto_value(typing.Annotated[(base, *rest)] if rest else base, name)
            return _within(plain, bounds[0])
        for m in meta:
            if isinstance(m, ArraySpec):
                shape = tuple(2 if n is None else n for n in m.shapes[0])
                return (np.arange(int(np.prod(shape))) % 7).astype(m.dtypes[0]).reshape(shape)
            if isinstance(m, QuatSpec):
                return (0.0, 0.0, 0.6, 0.8)
            if m == "vec3":
                return (1.0, -2.0, 0.5)
        return auto_value(base, name)
    if origin in (typing.Union, types.UnionType):
        (arg,) = [a for a in typing.get_args(tp) if a is not type(None)]
        return auto_value(arg, name)
    if origin is list:
        return [auto_value(typing.get_args(tp)[0], name)]
    if origin is dict:
        return {"a": auto_value(typing.get_args(tp)[1], name)}
    if origin is tuple:
        return tuple(0.5 * (i + 1) for i in range(len(typing.get_args(tp))))
    if isinstance(tp, type):
        if issubclass(tp, Enum):
            members = list(tp)
            return members[1] if len(members) > 1 else members[0]
        if dataclasses.is_dataclass(tp):
            return _auto_struct(tp)
        if tp is str:
            return EXAMPLE_IDS.get(name, name.replace("_", "-"))
        if tp is bool:
            return True
        if tp is int:
            return 3
        if tp is float:
            return 1.25
        if tp is bytes:
            return b"\x00\x01sarw\xff"
    raise TypeError(f"no example for field {name!r} of type {tp!r}")


def _within(value: Any, b: Bound) -> Any:
    """``value`` (a number or a vector), each part moved inside ``b`` if it is not."""
    if isinstance(value, tuple):
        return tuple(_within(x, b) for x in value)
    if b.holds(value):
        return value
    inside = (b.lo + b.hi) / 2 if b.lo is not None and b.hi is not None else (b.lo or 0) + 1 if b.lo is not None else 0
    return type(value)(inside)


def _auto_struct(cls: type) -> Any:
    hints = typing.get_type_hints(cls, include_extras=True)
    kwargs = {f.name: auto_value(hints[f.name], f.name) for f in dataclasses.fields(cls) if f.name != "header"}
    if issubclass(cls, Frame):
        kwargs["header"] = HEADER
    return cls(**kwargs)


def auto_example(cls: type[Frame]) -> Frame:
    """An example of ``cls`` with every field (optional ones too) set."""
    frame: Frame = _auto_struct(cls)
    return frame


def examples() -> dict[str, Frame]:
    """schema name -> its example frame, for every registered schema (sorted)."""
    hand = _hand_written()
    return {name: hand.get(name) or auto_example(REGISTRY[name]) for name in sorted(REGISTRY)}


def example_key(frame: Frame) -> str | None:
    """A key the example ``frame`` may travel on, or None if no stream carries it."""
    for stream, (template, schemas) in keys.STREAMS.items():
        if frame.SCHEMA in schemas:
            names = [part[1:-1] for part in template.split("/") if part.startswith("{")]
            return keys.key(WORKSPACE, stream, **{n: EXAMPLE_IDS.get(n, n) for n in names})
    return None
