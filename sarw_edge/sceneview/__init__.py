"""The scene view (pure): workspace frames in, renderer-neutral primitives out.

One module draws the workspace for every viewer: the Foxglove channels of
recordings and of ``sarw-edge view`` (:mod:`sarw_edge.viewer.render`), and
the ROS 2 bridge's markers. It produces typed primitives (meshes with colours,
shapes, labels, frustums and paths as lines, floor grids, transforms, clouds,
images, log lines), never a renderer's message::

    from sarw_edge.sceneview import SceneView
    view = SceneView()
    outs = view.ingest(key, frame)       # -> [SceneFrame | TransformFrame | GridFrame | CloudFrame | ImageFrame | LogFrame]
    view.wanted_models(); view.add_model(model_blob)
    view.snapshot()                      # the latest output of every topic

See :mod:`sarw_edge.sceneview.view` for what each stream gives and
:mod:`sarw_edge.sceneview.primitives` for the types and topics.
"""

from sarw_edge.sceneview.colors import REGION_COLORS, REGION_NAMES, agent_color, region_occupancy
from sarw_edge.sceneview.primitives import (
    IDENTITY,
    LOG,
    SCENE_AGENTS,
    SCENE_FOV,
    SCENE_HOLOGRAMS,
    SCENE_PATHS,
    SCENE_ROOM,
    TF_HOLOGRAMS,
    TF_HUMANS,
    TF_ROBOTS,
    TOPICS,
    ZERO,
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
    TopicKind,
    Transform,
    TransformFrame,
    cloud_topic,
    head_frame,
    headset_frame,
    hologram_frame,
    image_topic,
    kind_of,
    regions_topic,
    topic_kind,
)
from sarw_edge.sceneview.shapes import frustum_points
from sarw_edge.sceneview.view import STREAMS, SceneView, ViewConfig

__all__ = [
    "IDENTITY",
    "LOG",
    "REGION_COLORS",
    "REGION_NAMES",
    "SCENE_AGENTS",
    "SCENE_FOV",
    "SCENE_HOLOGRAMS",
    "SCENE_PATHS",
    "SCENE_ROOM",
    "STREAMS",
    "TF_HOLOGRAMS",
    "TF_HUMANS",
    "TF_ROBOTS",
    "TOPICS",
    "ZERO",
    "CloudFrame",
    "Color",
    "Entity",
    "GridFrame",
    "ImageFrame",
    "Label",
    "LineMode",
    "Lines",
    "LogFrame",
    "LogLevel",
    "Mesh",
    "Output",
    "Pose3",
    "SceneFrame",
    "SceneView",
    "Shape",
    "ShapeKind",
    "TopicKind",
    "Transform",
    "TransformFrame",
    "ViewConfig",
    "agent_color",
    "cloud_topic",
    "frustum_points",
    "head_frame",
    "headset_frame",
    "hologram_frame",
    "image_topic",
    "kind_of",
    "region_occupancy",
    "regions_topic",
    "topic_kind",
]
