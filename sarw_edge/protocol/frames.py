"""Every frame type of the wire protocol.

A frame is a frozen dataclass whose first field is its :class:`Header`. The
class's ``SCHEMA`` and ``VERSION`` travel in the header on the wire; the field
annotations are the schema the codec validates against (see
``protocols/SPEC.md`` and ``protocols/schema.json``, generated from here).

Conventions (docs/architecture.md, "Frames and conventions"): metres,
seconds, right-handed x forward, z up; quaternions (x, y, z, w); a ``Pose`` in a frame's ``header.frame_id`` is
``T_<frame_id>_<thing>``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import Annotated, ClassVar, TypeVar, dataclass_transform

from sarw_edge.protocol.types import (
    IDENTITY_QUAT,
    ZERO3,
    Bound,
    Count,
    F32xN3,
    Fraction,
    ImagePixels,
    MapCells,
    MeshFaces,
    MeshVertices,
    NonNegative,
    PixelCount,
    Position,
    Positive,
    Quat,
    Rate,
    Rate3,
    RegionFloor,
    RegionGrid,
    Speed,
    U8xN3,
    U16xN,
    Vec3,
    empty_colors,
    empty_labels,
)

#: keypoints are metres in a camera frame or pixels of an image
KeypointPosition = Annotated[tuple[float, float, float], "vec3", Bound(-1e5, 1e5)]

#: schema name -> frame class
REGISTRY: dict[str, type[Frame]] = {}

F = TypeVar("F", bound="Frame")


@dataclass(frozen=True)
class Header:
    """Common to every frame: when, in which frame, from whom, which one."""

    stamp: float = 0.0
    frame_id: str = ""
    source: str = ""
    seq: int = 0


class Frame:
    """Base of every frame. Equality compares the encoded bytes."""

    SCHEMA: ClassVar[str] = ""
    VERSION: ClassVar[tuple[int, int]] = (1, 0)
    header: Header

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self) or not isinstance(other, Frame):
            return NotImplemented
        from sarw_edge.protocol.codec import encode

        return encode(self) == encode(other)

    __hash__ = None  # type: ignore[assignment]


@dataclass_transform(frozen_default=True, eq_default=False, field_specifiers=(field,))
def frame(schema: str, major: int = 1, minor: int = 0) -> Callable[[type[F]], type[F]]:
    """Class decorator: make a frame dataclass and register it under ``schema``."""

    def wrap(cls: type[F]) -> type[F]:
        cls = dataclass(frozen=True, eq=False)(cls)
        cls.SCHEMA = schema
        cls.VERSION = (major, minor)
        if schema in REGISTRY:
            raise RuntimeError(f"schema {schema!r} registered twice")
        REGISTRY[schema] = cls
        return cls

    return wrap


# --------------------------------------------------------------------------- values


@dataclass(frozen=True)
class Pose:
    """``T_parent_child`` as position and unit quaternion (x, y, z, w)."""

    position: Position = ZERO3
    orientation: Quat = IDENTITY_QUAT


@dataclass(frozen=True)
class Keypoint:
    """A named body keypoint; ``position`` is metres in the camera frame, or
    ``(u, v, 0)`` pixels when the detection's ``space`` is ``"pixel"``."""

    name: str
    position: KeypointPosition
    score: float = 1.0


class KeypointSpace(StrEnum):
    CAMERA = "camera"
    PIXEL = "pixel"


@dataclass(frozen=True)
class Detection:
    """One anonymous person seen by a robot (no identity: alignment matches it)."""

    keypoints: list[Keypoint]
    space: KeypointSpace = KeypointSpace.CAMERA
    track: int = -1


@dataclass(frozen=True)
class TransformStamped:
    """``T_parent_child`` at ``stamp``."""

    parent: str
    child: str
    stamp: float
    translation: Position = ZERO3
    rotation: Quat = IDENTITY_QUAT


@dataclass(frozen=True)
class HologramState:
    """One row of the coordinator's table. ``owner`` is empty when free."""

    hologram_id: str
    model_hash: str
    pose: Pose
    owner: str = ""
    attached_to: str = ""
    version: int = 0
    removed: bool = False


@dataclass(frozen=True)
class VptObject:
    """What one human sees of one hologram (angles in radians)."""

    hologram_id: str
    angle_center: float
    angle_sphere: float
    cost: float
    visible_fraction: float
    occluded: bool
    in_fov: bool
    distance: float


class RegionCode(int, Enum):
    """Voxel classes of the scene-level region map."""

    UNKNOWN = 0
    FOCUS = 1
    TRANSITION = 2
    BLOCKED = 3
    OCCUPIED = 4


class AgentKind(StrEnum):
    HUMAN = "human"
    ROBOT = "robot"
    SYSTEM = "system"


# --------------------------------------------------------------------------- humans


@frame("head_pose")
class HeadPose(Frame):
    """A human's head: ``T_<frame_id>_head``. From a headset, ``frame_id`` is the
    headset's own world (``holo/<human_id>``); after alignment it is ``map``."""

    header: Header
    human_id: str
    pose: Pose
    confidence: Fraction = 1.0


@frame("body_keypoints")
class BodyKeypoints(Frame):
    """A robot's anonymous person detections, in its camera frame (``frame_id``)."""

    header: Header
    robot_id: str
    detections: list[Detection]


@frame("alignment")
class Alignment(Frame):
    """``T_map_holo`` of one headset: yaw plus translation, with a confidence."""

    header: Header
    human_id: str
    transform: Pose
    confidence: Fraction
    time_offset: float = 0.0
    sightings: Count = 0


@frame("spatial_mesh")
class SpatialMesh(Frame):
    """A headset's spatial-mapping mesh, in ``frame_id`` (its world or ``map``)."""

    header: Header
    human_id: str
    vertices: MeshVertices
    faces: MeshFaces
    mesh_id: str = "spatial"


# --------------------------------------------------------------------------- robots


@frame("robot_pose")
class RobotPose(Frame):
    """``T_map_base_link`` as a localiser gives it, with its body twist."""

    header: Header
    robot_id: str
    pose: Pose
    linear: Rate3 = ZERO3
    angular: Rate3 = ZERO3


@frame("transforms")
class Transforms(Frame):
    """A batch of transforms for the transform buffer (like tf2_msgs/TFMessage)."""

    header: Header
    transforms: list[TransformStamped]
    static: bool = False


@frame("point_cloud")
class PointCloud(Frame):
    """Points in ``frame_id`` with optional colours and labels.

    ``labels`` (when present) are 0 for real points and ``i`` for the hologram
    ``label_ids[i - 1]``.
    """

    header: Header
    robot_id: str
    points: F32xN3
    colors: U8xN3 = field(default_factory=empty_colors)
    labels: U16xN = field(default_factory=empty_labels)
    label_ids: list[str] = field(default_factory=list)


@frame("image")
class Image(Frame):
    """A raw image (``rgb8``, ``bgr8``, ``mono8``, ``16UC1`` depth in mm, ``32FC1``
    depth in m, ``labels16``); ``pixels`` is (h, w) or (h, w, c)."""

    header: Header
    robot_id: str
    encoding: str
    pixels: ImagePixels
    label_ids: list[str] = field(default_factory=list)


@frame("compressed_image")
class CompressedImage(Frame):
    """A JPEG or PNG image (``format`` ``"jpeg"`` or ``"png"``)."""

    header: Header
    source_id: str
    format: str
    data: bytes


@frame("camera_info")
class CameraInfo(Frame):
    """Pinhole intrinsics and distortion (OpenCV's ``k1 k2 p1 p2 [k3]``)."""

    header: Header
    robot_id: str
    width: PixelCount
    height: PixelCount
    fx: Positive
    fy: Positive
    cx: float
    cy: float
    distortion: list[float] = field(default_factory=list)


@frame("robot_command")
class RobotCommand(Frame):
    """A motion command to a mobile base (as ROS's nav goal or cmd_vel would be):
    follow ``path`` (waypoints x, y, z in ``frame_id``, usually ``map``; z is
    ignored by a ground base) at up to ``max_speed`` m/s (0: the base's own
    limit), or, when ``path`` is empty, drive the body twist ``linear`` (m/s)
    and ``angular`` (rad/s); an empty path with a zero twist stops."""

    header: Header
    robot_id: str
    path: list[Position] = field(default_factory=list)
    max_speed: Speed = 0.0
    linear: Rate = 0.0
    angular: Rate = 0.0
    goal_id: str = ""


class GoalState(StrEnum):
    """Where a base is with the goal it was sent."""

    ACTIVE = "active"
    REACHED = "reached"
    #: no progress for a while: the sender should plan again
    STALLED = "stalled"


@frame("goal_status")
class GoalStatus(Frame):
    """How a base follows a :class:`RobotCommand` (``goal_id`` its goal):
    published by whatever drives the base (the ROS 2 bridge) when the state
    changes. ``distance`` is what is left to the goal (m)."""

    header: Header
    robot_id: str
    goal_id: str
    state: GoalState
    distance: float = 0.0
    detail: str = ""


@frame("occupancy_map")
class OccupancyMap(Frame):
    """A robot's 2D map of the floor (as ``nav_msgs/OccupancyGrid``):
    ``cells[j, i]`` (row ``j`` along y, column ``i`` along x) is -1 unknown or
    0 (free) to 100 (occupied); ``origin`` is the pose in ``frame_id`` of
    cell (0, 0)'s outer corner; ``resolution`` metres per cell."""

    header: Header
    robot_id: str
    resolution: float
    origin: Pose
    cells: MapCells


# --------------------------------------------------------------------------- holograms


@frame("model_ref")
class ModelRef(Frame):
    """Which model a hologram shows, by content hash, and its bounding sphere
    (in the model's own frame)."""

    header: Header
    hologram_id: str
    model_hash: str
    name: str = ""
    format: str = "glb"
    size_bytes: Count = 0
    sphere_center: Position = ZERO3
    sphere_radius: NonNegative = 0.0


@frame("model_blob")
class ModelBlob(Frame):
    """The bytes of a model, named by their hash (answer to a model query)."""

    header: Header
    model_hash: str
    format: str
    data: bytes


@frame("hologram_states", 1, 1)
class HologramStates(Frame):
    """States of holograms in ``map``: one on a hologram's own key, many batched on
    the workspace key, all of them when ``snapshot`` is set. ``epoch`` is the
    incarnation number of the coordinator that sent it: a state's version is
    the pair ``(epoch, version)``, compared in that order (SPEC: Versions)."""

    header: Header
    states: list[HologramState]
    snapshot: bool = False
    epoch: Count = 0


@frame("hologram_move")
class HologramMove(Frame):
    """A move of a hologram by the agent that holds it (pose in ``map``)."""

    header: Header
    hologram_id: str
    agent_id: str
    pose: Pose


@frame("hologram_spawn")
class HologramSpawn(Frame):
    header: Header
    hologram_id: str
    agent_id: str
    model_hash: str
    pose: Pose


@frame("hologram_remove")
class HologramRemove(Frame):
    header: Header
    hologram_id: str
    agent_id: str


@frame("table_reset")
class TableReset(Frame):
    """A request to put the coordinator's preloaded holograms (its
    ``holograms`` and its ``game``'s) back at their start poses, every one
    free: a holder's lease ends (released with ``reason``), a removed one is
    spawned again. Sent to ``coord/reset`` by ``agent_id`` (a game's referee
    between two games); answered with a Reply whose ``(epoch, version)``
    every hologram put back has reached."""

    header: Header
    agent_id: str
    reason: str = "reset"


@dataclass(frozen=True)
class HologramPose:
    """One hologram's pose (in ``map``) as its holder sets it: an item of
    :class:`HologramMoves`."""

    hologram_id: str
    agent_id: str
    pose: Pose


@frame("hologram_moves")
class HologramMoves(Frame):
    """Moves of many holograms in one frame (a simulator or a gateway relaying
    many agents); each is applied only when ``agent_id`` holds it."""

    header: Header
    moves: list[HologramPose]


# --------------------------------------------------------------------------- ownership


@frame("ownership_claim")
class OwnershipClaim(Frame):
    """A request to hold a hologram. ``token`` is the claimant's liveliness key
    (with its incarnation): the lease ends when the token goes."""

    header: Header
    hologram_id: str
    agent_id: str
    agent_kind: AgentKind
    token: str
    priority: int = 0


@frame("ownership_grant", 1, 1)
class OwnershipGrant(Frame):
    """A lease: ``agent_id`` holds ``hologram_id`` while ``token`` lives. The
    grant's version is ``(epoch, version)``."""

    header: Header
    hologram_id: str
    agent_id: str
    version: int
    token: str = ""
    epoch: Count = 0


@frame("ownership_release")
class OwnershipRelease(Frame):
    """The holder puts a hologram down (at ``pose`` when given, else where it is).
    Published by the coordinator too, when a lease ends."""

    header: Header
    hologram_id: str
    agent_id: str
    pose: Pose | None = None
    reason: str = ""


@frame("ownership_refusal")
class OwnershipRefusal(Frame):
    header: Header
    hologram_id: str
    agent_id: str
    owner: str
    reason: str


@frame("ownership_offer")
class OwnershipOffer(Frame):
    """The holder ``agent_id`` offers a hologram to ``to_agent`` (a hand-over;
    empty: withdraws its offer). Sent to ``coord/offer/<id>/<holder>`` (answered with a
    Reply) and published by the coordinator on ``coord/ownership/<id>``."""

    header: Header
    hologram_id: str
    agent_id: str
    to_agent: str
    reason: str = ""


@frame("ownership_accept")
class OwnershipAccept(Frame):
    """``agent_id`` takes the hologram offered to it (``coord/accept/<id>/<taker>``,
    answered like a claim: OwnershipGrant or OwnershipRefusal). ``token`` as
    in a claim: the new holder's lease."""

    header: Header
    hologram_id: str
    agent_id: str
    agent_kind: AgentKind
    token: str


@frame("reply", 1, 1)
class Reply(Frame):
    """Generic answer to a request (spawn, remove, release, offer, reset); its version is
    ``(epoch, version)``."""

    header: Header
    ok: bool
    reason: str = ""
    version: int = 0
    epoch: Count = 0


# --------------------------------------------------------------------------- vpt


@frame("vpt_objects")
class VptObjects(Frame):
    """Object-level VPT of one human: eye and facing direction in ``map``."""

    header: Header
    human_id: str
    eye: Position
    facing: Vec3
    objects: list[VptObject]
    worker: str = ""


@frame("vpt_regions")
class VptRegions(Frame):
    """Scene-level VPT of one human: a voxel grid of :class:`RegionCode` values
    (``grid[i, j, k]`` is the voxel whose min corner is ``origin + resolution *
    (i, j, k)``) and its projection on the floor (the most visible class of each
    column: focus, then transition, then blocked)."""

    header: Header
    human_id: str
    origin: Position
    resolution: Positive
    grid: RegionGrid
    floor: RegionFloor
    worker: str = ""


# --------------------------------------------------------------------------- nodes


@frame("node_presence")
class NodePresence(Frame):
    header: Header
    device_id: str
    node_id: str
    kind: str
    incarnation: str
    pid: int = 0
    host: str = ""


@frame("node_health", 1, 1)
class NodeHealth(Frame):
    """Published by every node at a low rate. ``rejected`` counts dropped input
    per cause; ``errors`` counts the node's own failures (a handler or a tick
    that raised what is not a rejection: a bug, survived) per cause, and
    ``last_error`` names the latest; ``counters`` holds the node's own figures."""

    header: Header
    device_id: str
    node_id: str
    kind: str
    incarnation: str
    uptime_s: float
    state: str = "running"
    rejected: dict[str, int] = field(default_factory=dict)
    counters: dict[str, float] = field(default_factory=dict)
    errors: dict[str, int] = field(default_factory=dict)
    last_error: str = ""


@dataclass(frozen=True)
class IncarnationReport:
    """One run of a node's process, as its supervisor saw it: the last counts
    its health reported, and how it ended (``exit`` empty while it runs).
    ``started`` is wall-clock time (seconds since the epoch)."""

    incarnation: str
    pid: Count = 0
    started: float = 0.0
    uptime_s: NonNegative = 0.0
    exit: str = ""
    rejected: dict[str, int] = field(default_factory=dict)
    errors: dict[str, int] = field(default_factory=dict)
    last_error: str = ""


@dataclass(frozen=True)
class NodeReport:
    """A supervised node across its restarts. ``state``: ``running``,
    ``restarting`` (waiting ``restart_in_s`` to start again), ``crash-looping``
    (``crash_loop_after`` quick exits in a row; ``last_error`` says why),
    ``config-error`` (stopped by a configuration error, exit code 2, and not
    restarted; ``last_error`` says which), ``stopped`` or ``finished``.
    ``rejected`` and ``errors`` total every incarnation, also those no longer
    listed (``incarnations`` keeps the latest)."""

    node_id: str
    kind: str
    state: str
    restarts: Count = 0
    quick_exits: Count = 0
    restart_in_s: NonNegative = 0.0
    last_error: str = ""
    rejected: dict[str, int] = field(default_factory=dict)
    errors: dict[str, int] = field(default_factory=dict)
    incarnations: list[IncarnationReport] = field(default_factory=list)


@frame("device_report")
class DeviceReport(Frame):
    """A device's supervisor's account of its nodes (answer to a query on
    ``device/<device_id>/report``). ``stable_s``: a node that runs this long
    has its restart backoff reset."""

    header: Header
    device_id: str
    stable_s: float
    nodes: list[NodeReport]


# --------------------------------------------------------------------------- misc


@frame("ros_message")
class RosMessage(Frame):
    """A rosbridge message with no mapping, carried between gateways.
    ``msg_json`` is the message as JSON text."""

    header: Header
    topic: str
    type: str
    msg_json: str


@frame("game_event", 1, 1)
class GameEvent(Frame):
    """Progress of the resource-collection game. ``game``: the game's number
    in the referee's series (1 for the first; 0 not said). On ``end``,
    ``humans`` and ``robots`` name who played: every human whose headset
    reported its head, and every robot that reported its pose, during the
    game."""

    header: Header
    kind: str
    hologram_id: str = ""
    agent_id: str = ""
    detail: str = ""
    value: float = 0.0
    game: Count = 0
    humans: list[str] = field(default_factory=list)
    robots: list[str] = field(default_factory=list)


@frame("game_state", 1, 1)
class GameState(Frame):
    """Where the game stands (the referee's answer to a query on ``game/state``):
    a node that joins or restarts mid-game asks it instead of waiting for a
    ``start`` event that has passed. ``elapsed_s``: seconds since the start;
    ``result``: ``complete`` or ``timeout`` once ``ended``; ``game``: which
    game of the referee's series this is (1 for the first; 0 before it)."""

    header: Header
    scenario: str
    started: bool
    ended: bool = False
    elapsed_s: NonNegative = 0.0
    collected: list[str] = field(default_factory=list)
    remaining: list[str] = field(default_factory=list)
    result: str = ""
    game: Count = 0


@frame("ros_service_call")
class RosServiceCall(Frame):
    """A rosbridge service call relayed to the gateway whose client advertised
    the service (a query on ``ros_srv/<service>``). ``args_json`` is the
    call's ``args`` as JSON text; ``caller`` names the calling client (logs);
    ``timeout_s`` is how long the caller waits (0: the answering gateway's own bound)."""

    header: Header
    service: str
    args_json: str
    caller: str = ""
    timeout_s: float = 0.0


@frame("ros_service_response")
class RosServiceResponse(Frame):
    """The advertising client's answer to a :class:`RosServiceCall`:
    ``result`` and ``values`` (as JSON text; the error string when false)."""

    header: Header
    service: str
    result: bool
    values_json: str


__all__ = [name for name in dir() if not name.startswith("_")]
