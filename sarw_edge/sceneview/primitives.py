"""The typed primitives a :class:`~sarw_edge.sceneview.view.SceneView` produces.

Renderer-neutral: a Foxglove layer turns them into well-known schemas
(``SceneUpdate``, ``FrameTransforms``, ``Grid``, ``PointCloud``, ``RawImage``,
``Log``), a ROS 2 bridge into ``MarkerArray``, ``TFMessage``,
``OccupancyGrid``, ``PointCloud2``, ``Image`` and ``rosgraph_msgs/Log``.

Every output names its ``topic`` (a stable derived channel, see
:data:`TOPICS`) and carries a ``stamp`` in seconds of the frame it came
from. Each output of a topic is *complete*: it replaces the previous one of
the same topic whole (a scene topic lists every entity it has; a
transforms topic every transform of its group), so a renderer that only
keeps the latest message of a topic (Foxglove seeking, a ROS latched topic)
shows the whole state.

Conventions are the workspace's: metres, right-handed, x forward, y left,
z up, quaternions ``(x, y, z, w)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum, StrEnum

import numpy as np
from numpy.typing import NDArray

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

ZERO: Vec3 = (0.0, 0.0, 0.0)
IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Color:
    """RGBA, each in [0, 1]."""

    r: float
    g: float
    b: float
    a: float = 1.0

    def with_alpha(self, a: float) -> Color:
        return Color(self.r, self.g, self.b, a)

    def rgba8(self) -> tuple[int, int, int, int]:
        return (round(self.r * 255), round(self.g * 255), round(self.b * 255), round(self.a * 255))


@dataclass(frozen=True)
class Pose3:
    """A pose in the entity's frame."""

    position: Vec3 = ZERO
    orientation: Quat = IDENTITY


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh. ``vertices`` (n, 3) float32, ``faces`` (m, 3) uint32
    indices. ``vertex_colors`` (n, 3) uint8 are the mesh's own colours (may be
    empty); with ``override_color`` a renderer draws it all in ``color``
    (a held hologram in its owner's colour)."""

    vertices: NDArray[np.float32]
    faces: NDArray[np.uint32]
    color: Color
    pose: Pose3 = field(default_factory=Pose3)
    vertex_colors: NDArray[np.uint8] = field(default_factory=lambda: np.zeros((0, 3), np.uint8))
    override_color: bool = True


class ShapeKind(StrEnum):
    SPHERE = "sphere"
    CUBE = "cube"
    CYLINDER = "cylinder"


@dataclass(frozen=True)
class Shape:
    """A solid centred at ``pose`` with full extents ``size`` (x, y, z); a
    cylinder's axis is z."""

    kind: ShapeKind
    pose: Pose3
    size: Vec3
    color: Color


@dataclass(frozen=True)
class Label:
    """Text at ``position`` facing the viewer, ``size`` metres high."""

    text: str
    position: Vec3
    color: Color
    size: float = 0.12


class LineMode(StrEnum):
    STRIP = "strip"  # p0-p1-p2-...
    LOOP = "loop"  # a strip closed back to p0
    LIST = "list"  # segments p0-p1, p2-p3, ...


@dataclass(frozen=True, eq=False)
class Lines:
    """Lines through ``points`` (n, 3) float64, ``width`` metres wide."""

    points: NDArray[np.float64]
    color: Color
    mode: LineMode = LineMode.STRIP
    width: float = 0.02


@dataclass(frozen=True)
class Entity:
    """One thing of a scene, all its primitives in ``frame_id``. With
    ``frame_locked`` it follows its frame as the frame moves (a hologram in
    ``hologram/<id>``, a frustum in ``<human>/head``). ``metadata`` are
    (key, value) text pairs a renderer may show."""

    id: str
    frame_id: str
    meshes: tuple[Mesh, ...] = ()
    shapes: tuple[Shape, ...] = ()
    labels: tuple[Label, ...] = ()
    lines: tuple[Lines, ...] = ()
    frame_locked: bool = True
    metadata: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class SceneFrame:
    """Every entity of ``topic`` now (the previous ones of the topic are
    replaced: an entity missing here is gone)."""

    topic: str
    stamp: float
    entities: tuple[Entity, ...]


@dataclass(frozen=True)
class Transform:
    """``T_parent_child`` at ``stamp``."""

    parent: str
    child: str
    stamp: float
    translation: Vec3 = ZERO
    rotation: Quat = IDENTITY


@dataclass(frozen=True)
class TransformFrame:
    """The latest transform of every frame in one group (``topic``)."""

    topic: str
    stamp: float
    transforms: tuple[Transform, ...]


@dataclass(frozen=True, eq=False)
class GridFrame:
    """A floor map of class codes. ``cells`` (rows, cols) uint8, row-major
    with rows along +y and columns along +x of ``origin`` (the pose of the
    corner of cell (0, 0), as ROS's OccupancyGrid and Foxglove's Grid);
    ``resolution`` metres per cell; ``palette`` the colour of each code,
    ``names`` its name (:func:`sarw_edge.sceneview.colors.region_occupancy`
    maps codes to occupancy values)."""

    topic: str
    stamp: float
    frame_id: str
    origin: Pose3
    resolution: float
    cells: NDArray[np.uint8]
    palette: dict[int, Color]
    names: dict[int, str]

    def rgba(self) -> NDArray[np.uint8]:
        """(rows, cols, 4) colours of the cells (transparent for codes without one)."""
        lut = np.zeros((256, 4), np.uint8)
        for code, c in self.palette.items():
            lut[code] = c.rgba8()
        out: NDArray[np.uint8] = lut[self.cells]
        return out


@dataclass(frozen=True, eq=False)
class CloudFrame:
    """Points (n, 3) float32 in ``frame_id`` with colours (n, 3) uint8 (or none),
    labels (n,) uint16 (0 for real points, ``i`` for ``label_ids[i - 1]``)."""

    topic: str
    stamp: float
    frame_id: str
    points: NDArray[np.float32]
    colors: NDArray[np.uint8]
    labels: NDArray[np.uint16]
    label_ids: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class ImageFrame:
    """A raw image: ``encoding`` one of ``rgb8``, ``bgr8``, ``mono8``, ``16UC1``,
    ``32FC1`` (ROS names); ``pixels`` (h, w) or (h, w, c)."""

    topic: str
    stamp: float
    frame_id: str
    encoding: str
    pixels: NDArray[np.generic]


class LogLevel(IntEnum):
    """Foxglove's levels (ROS's rosgraph levels are 1, 2, 4, 8, 16 in the same order)."""

    DEBUG = 1
    INFO = 2
    WARNING = 3
    ERROR = 4
    FATAL = 5


@dataclass(frozen=True)
class LogFrame:
    """One log line: ``name`` says who (``game``, ``<device>/<node>``)."""

    topic: str
    stamp: float
    level: LogLevel
    name: str
    message: str


Output = SceneFrame | TransformFrame | GridFrame | CloudFrame | ImageFrame | LogFrame


class TopicKind(StrEnum):
    SCENE = "scene"
    TRANSFORMS = "transforms"
    GRID = "grid"
    CLOUD = "cloud"
    IMAGE = "image"
    LOG = "log"


#: fixed topics -> what they carry (per-agent topics are below)
SCENE_HOLOGRAMS = "/scene/holograms"
SCENE_ROOM = "/scene/room"
SCENE_AGENTS = "/scene/agents"
SCENE_FOV = "/scene/fov"
SCENE_PATHS = "/scene/paths"
TF_HOLOGRAMS = "/tf/holograms"
TF_HUMANS = "/tf/humans"
TF_ROBOTS = "/tf/robots"
LOG = "/log"

TOPICS: dict[str, TopicKind] = {
    SCENE_HOLOGRAMS: TopicKind.SCENE,
    SCENE_ROOM: TopicKind.SCENE,
    SCENE_AGENTS: TopicKind.SCENE,
    SCENE_FOV: TopicKind.SCENE,
    SCENE_PATHS: TopicKind.SCENE,
    TF_HOLOGRAMS: TopicKind.TRANSFORMS,
    TF_HUMANS: TopicKind.TRANSFORMS,
    TF_ROBOTS: TopicKind.TRANSFORMS,
    LOG: TopicKind.LOG,
}


def regions_topic(human_id: str) -> str:
    """The floor region map of one human (a :class:`GridFrame`)."""
    return f"/regions/{human_id}"


def cloud_topic(robot_id: str) -> str:
    """One robot's augmented cloud (a :class:`CloudFrame`)."""
    return f"/cloud_aug/{robot_id}"


def image_topic(robot_id: str) -> str:
    """One robot's augmented colour image (an :class:`ImageFrame`)."""
    return f"/color_aug/{robot_id}"


def topic_kind(topic: str) -> TopicKind:
    """What a derived topic carries (fixed or per-agent)."""
    if topic in TOPICS:
        return TOPICS[topic]
    head = topic.split("/")[1] if topic.count("/") >= 2 else ""
    return {"regions": TopicKind.GRID, "cloud_aug": TopicKind.CLOUD, "color_aug": TopicKind.IMAGE}.get(
        head, TopicKind.SCENE
    )


def kind_of(out: Output) -> TopicKind:
    """The kind of one output."""
    if isinstance(out, SceneFrame):
        return TopicKind.SCENE
    if isinstance(out, TransformFrame):
        return TopicKind.TRANSFORMS
    if isinstance(out, GridFrame):
        return TopicKind.GRID
    if isinstance(out, CloudFrame):
        return TopicKind.CLOUD
    if isinstance(out, ImageFrame):
        return TopicKind.IMAGE
    return TopicKind.LOG


def hologram_frame(hologram_id: str) -> str:
    """The frame a hologram's entity lives in (``map`` -> it on :data:`TF_HOLOGRAMS`)."""
    return f"hologram/{hologram_id}"


def head_frame(human_id: str) -> str:
    """A human's head frame in map (x forward, y left, z up), on :data:`TF_HUMANS`."""
    return f"{human_id}/head"


def headset_frame(human_id: str) -> str:
    """A headset's own world (``map`` -> it is the alignment), on :data:`TF_HUMANS`."""
    return f"holo/{human_id}"
