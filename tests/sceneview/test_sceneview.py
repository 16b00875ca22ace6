"""The scene view: what each workspace frame draws (pure, no transport)."""

from __future__ import annotations

import numpy as np
import pytest

from sarw_edge.data.models import game_model_bytes
from sarw_edge.holograms import content_hash
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    Alignment,
    GameEvent,
    Header,
    HeadPose,
    HologramState,
    HologramStates,
    Image,
    ModelBlob,
    NodeHealth,
    PointCloud,
    Pose,
    RegionCode,
    RobotCommand,
    RobotPose,
    SpatialMesh,
    Transforms,
    TransformStamped,
    VptRegions,
)
from sarw_edge.sceneview import (
    LOG,
    SCENE_AGENTS,
    SCENE_FOV,
    SCENE_HOLOGRAMS,
    SCENE_PATHS,
    SCENE_ROOM,
    TF_HOLOGRAMS,
    TF_HUMANS,
    TF_ROBOTS,
    CloudFrame,
    GridFrame,
    ImageFrame,
    LineMode,
    LogFrame,
    LogLevel,
    Output,
    SceneFrame,
    SceneView,
    ShapeKind,
    TransformFrame,
    ViewConfig,
    agent_color,
    region_occupancy,
    regions_topic,
)

WS = "lab"
APPLE = game_model_bytes("apple")
APPLE_HASH = content_hash(APPLE)


def k(stream: str, **ids: str) -> str:
    return keys.key(WS, stream, **ids)


def hdr(t: float = 1.0, frame_id: str = "map") -> Header:
    return Header(stamp=t, frame_id=frame_id, source="dev/node", seq=1)


def states(*rows: HologramState, t: float = 1.0, snapshot: bool = False) -> HologramStates:
    return HologramStates(hdr(t), list(rows), snapshot)


def row(hid: str, x: float = 0.0, owner: str = "", version: int = 1) -> HologramState:
    return HologramState(hid, APPLE_HASH, Pose((x, 0.0, 0.0)), owner=owner, version=version)


def by_topic(outs: list[Output]) -> dict[str, Output]:
    return {o.topic: o for o in outs}


def test_holograms_move_as_transforms_and_change_colour_with_their_owner() -> None:
    v = SceneView()
    outs = by_topic(v.ingest(k("holograms.state"), states(row("apple"), row("pear", 1.0))))
    tf = outs[TF_HOLOGRAMS]
    assert isinstance(tf, TransformFrame)
    assert [(t.parent, t.child, t.translation[0]) for t in tf.transforms] == [
        ("map", "hologram/apple", 0.0),
        ("map", "hologram/pear", 1.0),
    ]
    scene = outs[SCENE_HOLOGRAMS]
    assert isinstance(scene, SceneFrame)
    assert [e.id for e in scene.entities] == ["apple", "pear"]
    # no model yet: a placeholder sphere, the id as a label
    assert scene.entities[0].shapes[0].kind is ShapeKind.SPHERE
    assert scene.entities[0].labels[0].text == "apple"
    assert v.wanted_models() == [APPLE_HASH]

    # a move alone: transforms, no scene
    outs = by_topic(v.ingest(k("holograms.state"), states(row("apple", 0.5, version=2), t=2.0)))
    assert set(outs) == {TF_HOLOGRAMS}
    # a new owner: the scene again, the owner's colour and name
    outs = by_topic(v.ingest(k("hologram.state", hologram_id="apple"), states(row("apple", 0.5, "h1", 3), t=3.0)))
    assert set(outs) == {SCENE_HOLOGRAMS}
    scene = outs[SCENE_HOLOGRAMS]
    assert isinstance(scene, SceneFrame)
    apple = scene.entities[0]
    assert apple.labels[0].text == "apple [h1]"
    assert apple.labels[0].color == agent_color("h1")
    assert dict(apple.metadata)["owner"] == "h1"
    # an old version is ignored; a snapshot without pear removes it
    assert v.ingest(k("holograms.state"), states(row("apple", 9.0, version=1))) == []
    outs = by_topic(v.ingest(k("coord.snapshot"), states(row("apple", 0.5, "h1", 3), snapshot=True)))
    tf = outs[TF_HOLOGRAMS]
    assert isinstance(tf, TransformFrame)
    assert [t.child for t in tf.transforms] == ["hologram/apple"]


def test_a_loaded_model_is_drawn_as_its_mesh_in_its_own_colours_until_held() -> None:
    v = SceneView()
    v.ingest(k("holograms.state"), states(row("apple")))
    outs = v.add_model(ModelBlob(hdr(2.0), APPLE_HASH, "glb", APPLE))
    assert v.wanted_models() == []
    (scene,) = outs
    assert isinstance(scene, SceneFrame)
    (mesh,) = scene.entities[0].meshes
    assert mesh.vertices.dtype == np.float32 and mesh.vertices.shape[1] == 3
    assert mesh.faces.dtype == np.uint32 and int(mesh.faces.max()) < len(mesh.vertices)
    assert len(mesh.vertex_colors) == len(mesh.vertices) and not mesh.override_color
    # the label sits above the model
    assert scene.entities[0].labels[0].position[2] > float(mesh.vertices[:, 2].max())
    (scene,) = v.ingest(k("holograms.state"), states(row("apple", owner="r1", version=2)))
    assert isinstance(scene, SceneFrame)
    (mesh,) = scene.entities[0].meshes
    assert mesh.override_color and mesh.color == agent_color("r1")
    # the same bytes again change nothing; bad bytes are not wanted again
    assert v.add_model(ModelBlob(hdr(), APPLE_HASH, "glb", APPLE)) == []
    v.ingest(k("holograms.state"), states(HologramState("x", "ab" * 32, Pose())))
    assert v.add_model(ModelBlob(hdr(), "ab" * 32, "glb", b"not a model")) == []
    assert v.wanted_models() == []


def test_heads_alignment_frustums_and_agents() -> None:
    v = SceneView(ViewConfig(frustum_m=2.0))
    yaw90 = (0.0, 0.0, 0.7071068, 0.7071068)
    # a head in the headset's world is not placeable before the alignment
    head = HeadPose(hdr(1.0, "holo/h1"), "h1", Pose((1.0, 0.0, 1.6)))
    assert v.ingest(k("human.head", human_id="h1"), head) == []
    v.ingest(k("human.alignment", human_id="h1"), Alignment(hdr(), "h1", Pose((0.0, 2.0, 0.0), yaw90), 0.9))
    outs = by_topic(v.ingest(k("human.head", human_id="h1"), head))
    tf = outs[TF_HUMANS]
    assert isinstance(tf, TransformFrame)
    t = {x.child: x for x in tf.transforms}
    assert t["holo/h1"].parent == "map"
    # T_map_head = T_map_holo @ T_holo_head: (1, 0) turned 90 deg, plus (0, 2)
    assert t["h1/head"].translation == pytest.approx((0.0, 3.0, 1.6), abs=1e-6)
    fov = outs[SCENE_FOV]
    assert isinstance(fov, SceneFrame)
    (ent,) = fov.entities
    assert ent.frame_id == "h1/head" and ent.frame_locked
    (lines,) = ent.lines
    assert lines.mode is LineMode.LIST and lines.points.shape == (16, 3)
    assert float(lines.points[:, 0].max()) == pytest.approx(2.0)
    th = np.tan(np.radians(15.0))  # the HoloLens 1's 30 deg
    assert float(lines.points[:, 1].max()) == pytest.approx(2.0 * th)
    agents = outs[SCENE_AGENTS]
    assert isinstance(agents, SceneFrame)
    assert [e.id for e in agents.entities] == ["human/h1"]
    # once the aligned stream comes, it wins over the headset's own
    hm = HeadPose(hdr(2.0), "h1", Pose((5.0, 5.0, 1.7)))
    (tf,) = v.ingest(k("human.head_map", human_id="h1"), hm)
    assert isinstance(tf, TransformFrame)
    assert {x.child: x.translation for x in tf.transforms}["h1/head"] == (5.0, 5.0, 1.7)
    assert v.ingest(k("human.head", human_id="h1"), head) == []


def test_robot_frames_paths_clouds_and_images() -> None:
    v = SceneView(ViewConfig(cloud_max_points=10))
    outs = by_topic(v.ingest(k("robot.pose", robot_id="r1"), RobotPose(hdr(), "r1", Pose((1.0, 2.0, 0.0)))))
    tf = outs[TF_ROBOTS]
    assert isinstance(tf, TransformFrame)
    assert [(x.parent, x.child) for x in tf.transforms] == [("map", "r1/base_link")]
    agents = outs[SCENE_AGENTS]
    assert isinstance(agents, SceneFrame)
    assert agents.entities[0].frame_id == "r1/base_link"
    cam = Transforms(hdr(), [TransformStamped("r1/base_link", "r1/camera", 1.0, (0.1, 0.0, 0.5))], static=True)
    (tf,) = v.ingest(k("tf", source_id="r1"), cam)
    assert isinstance(tf, TransformFrame)
    assert {x.child for x in tf.transforms} == {"r1/base_link", "r1/camera"}

    cmd = RobotCommand(hdr(), "r1", [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0)], goal_id="apple")
    (paths,) = v.ingest(k("robot.cmd", robot_id="r1"), cmd)
    assert isinstance(paths, SceneFrame) and paths.topic == SCENE_PATHS
    (line,) = paths.entities[0].lines
    assert line.mode is LineMode.STRIP and line.points.shape == (3, 3) and line.color == agent_color("r1")
    (paths,) = v.ingest(k("robot.cmd", robot_id="r1"), RobotCommand(hdr(), "r1"))
    assert isinstance(paths, SceneFrame) and paths.entities == ()
    assert v.ingest(k("robot.cmd", robot_id="r1"), RobotCommand(hdr(), "r1")) == []

    n = 100
    pts = np.arange(n * 3, dtype="<f4").reshape(n, 3)
    cloud = PointCloud(hdr(3.0, "r1/camera"), "r1", pts, np.full((n, 3), 7, "|u1"), np.zeros(n, "<u2"), [])
    (c,) = v.ingest(k("robot.cloud_aug", robot_id="r1"), cloud)
    assert isinstance(c, CloudFrame) and c.topic == "/cloud_aug/r1" and c.frame_id == "r1/camera"
    assert len(c.points) == 10 and len(c.colors) == 10 and c.points[0, 0] == 0.0 and c.points[-1, 0] == pts[-1, 0]
    # the raw cloud is not drawn
    assert v.ingest(k("robot.cloud", robot_id="r1"), cloud) == []
    img = Image(hdr(3.0, "r1/camera"), "r1", "rgb8", np.zeros((4, 6, 3), "|u1"))
    (im,) = v.ingest(k("robot.color_aug", robot_id="r1"), img)
    assert isinstance(im, ImageFrame) and im.pixels.shape == (4, 6, 3) and im.encoding == "rgb8"


def test_region_floor_map_is_a_grid_with_rows_along_y() -> None:
    v = SceneView()
    floor = np.zeros((3, 2), "|u1")  # (nx, ny)
    floor[2, 0] = RegionCode.FOCUS
    floor[0, 1] = RegionCode.BLOCKED
    frame = VptRegions(hdr(), "h1", (-1.0, -2.0, 0.0), 0.5, np.zeros((3, 2, 1), "|u1"), floor)
    (g,) = v.ingest(k("human.vpt.regions", human_id="h1"), frame)
    assert isinstance(g, GridFrame) and g.topic == regions_topic("h1")
    assert g.cells.shape == (2, 3)  # rows = y
    assert g.cells[0, 2] == RegionCode.FOCUS and g.cells[1, 0] == RegionCode.BLOCKED
    assert g.origin.position[:2] == (-1.0, -2.0) and g.resolution == 0.5
    rgba = g.rgba()
    assert rgba.shape == (2, 3, 4) and rgba[0, 2, 1] > rgba[0, 2, 0] and rgba[0, 0, 3] == 0
    assert region_occupancy(g.cells).tolist() == [[-1, -1, 0], [100, -1, -1]]


def test_room_mesh_is_drawn_once_per_content() -> None:
    v = SceneView()
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4")
    mesh = SpatialMesh(hdr(1.0, "holo/h1"), "h1", verts, np.array([[0, 1, 2]], "<u4"))
    (room,) = v.ingest(k("human.mesh", human_id="h1"), mesh)
    assert isinstance(room, SceneFrame) and room.topic == SCENE_ROOM
    assert room.entities[0].frame_id == "holo/h1" and room.entities[0].meshes[0].faces.shape == (1, 3)
    assert v.ingest(k("human.mesh", human_id="h1"), mesh) == []
    assert set(by_topic(v.snapshot())) == {SCENE_ROOM}


def test_game_events_and_node_health_are_logs() -> None:
    v = SceneView()
    (log,) = v.ingest(k("game.events"), GameEvent(hdr(5.0), "collected", "apple", "r1"))
    assert isinstance(log, LogFrame) and log.topic == LOG and log.level is LogLevel.INFO
    assert log.name == "game" and log.message == "collected apple by r1"

    def health(rejected: dict[str, int], state: str = "running", inc: str = "i1") -> list[Output]:
        f = NodeHealth(hdr(), "dev", "vpt", "vpt-worker", inc, 3.0, state, rejected, {"served": 4.0})
        return v.ingest(k("health", device_id="dev", node_id="vpt"), f)

    levels = [
        health({})[0],
        health({})[0],
        health({"invalid:pose": 2})[0],
        health({"invalid:pose": 2}, "stopping")[0],
        health({}, inc="i2")[0],
    ]
    assert [x.level for x in levels if isinstance(x, LogFrame)] == [
        LogLevel.INFO,
        LogLevel.DEBUG,
        LogLevel.WARNING,
        LogLevel.WARNING,
        LogLevel.INFO,
    ]
    assert isinstance(levels[1], LogFrame) and "served=4" in levels[1].message
    assert isinstance(levels[2], LogFrame) and "invalid:pose +2" in levels[2].message
    # logs are events, not state: no snapshot of them
    assert v.snapshot() == []


def test_keys_outside_the_drawn_streams_give_nothing() -> None:
    v = SceneView()
    assert v.ingest("not/a/key", GameEvent(hdr(), "x")) == []
    assert v.ingest(k("human.head", human_id="h1"), HeadPose(hdr(1.0, "elsewhere"), "h1", Pose())) == []
