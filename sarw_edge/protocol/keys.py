"""Every key expression of the workspace, built and parsed in one place.

Layout (``<ws>`` the workspace id; ids match ``[A-Za-z0-9_.~-]+``). Claims,
releases, hand-overs, spawns, removals and moves carry the acting agent in
their key, so access rules can say who may act as whom, and a frame whose
``agent_id`` differs from its key's is refused before any node sees it::

    sarw/<ws>/human/<human_id>/head            HeadPose in the headset's world
    sarw/<ws>/human/<human_id>/head_map        HeadPose in map (after alignment)
    sarw/<ws>/human/<human_id>/alignment       Alignment (T_map_holo)
    sarw/<ws>/human/<human_id>/mesh            SpatialMesh
    sarw/<ws>/human/<human_id>/camera          CompressedImage (the headset's camera, via the gateway)
    sarw/<ws>/human/<human_id>/vpt/objects     VptObjects
    sarw/<ws>/human/<human_id>/vpt/regions     VptRegions
    sarw/<ws>/robot/<robot_id>/pose            RobotPose
    sarw/<ws>/robot/<robot_id>/keypoints       BodyKeypoints
    sarw/<ws>/robot/<robot_id>/cloud           PointCloud (camera frame)
    sarw/<ws>/robot/<robot_id>/cloud_aug       PointCloud with holograms
    sarw/<ws>/robot/<robot_id>/color           Image
    sarw/<ws>/robot/<robot_id>/depth           Image (registered to colour)
    sarw/<ws>/robot/<robot_id>/camera_info     CameraInfo
    sarw/<ws>/robot/<robot_id>/color_aug       Image with holograms
    sarw/<ws>/robot/<robot_id>/labels          Image (labels16)
    sarw/<ws>/robot/<robot_id>/cmd             RobotCommand (to the robot's base)
    sarw/<ws>/robot/<robot_id>/goal_status     GoalStatus (how the base follows its cmd)
    sarw/<ws>/robot/<robot_id>/map             OccupancyMap (the robot's map of the floor)
    sarw/<ws>/tf/<source_id>                   Transforms
    sarw/<ws>/hologram/<hologram_id>/state     HologramStates (that one)
    sarw/<ws>/hologram/<hologram_id>/move/<agent_id>   HologramMove (by its holder, the agent named)
    sarw/<ws>/hologram/<hologram_id>/model     ModelRef
    sarw/<ws>/holograms/state                  HologramStates (batched)
    sarw/<ws>/model/<model_hash>               queryable: ModelBlob
    sarw/<ws>/coord/claim/<hologram_id>/<agent_id>     queryable: OwnershipClaim -> Grant | Refusal
    sarw/<ws>/coord/release/<hologram_id>/<agent_id>   queryable: OwnershipRelease -> Reply
    sarw/<ws>/coord/offer/<hologram_id>/<agent_id>     queryable: OwnershipOffer (by the holder) -> Reply
    sarw/<ws>/coord/accept/<hologram_id>/<agent_id>    queryable: OwnershipAccept (by the one offered it) -> Grant | Refusal
    sarw/<ws>/coord/spawn/<hologram_id>/<agent_id>     queryable: HologramSpawn (by the agent named) -> Reply
    sarw/<ws>/coord/remove/<hologram_id>/<agent_id>    queryable: HologramRemove (by the agent named) -> Reply
    sarw/<ws>/coord/snapshot                   queryable: -> HologramStates(snapshot)
    sarw/<ws>/coord/reset                      queryable: TableReset -> Reply (the preloaded holograms back at their start)
    sarw/<ws>/coord/ownership/<hologram_id>    OwnershipGrant | OwnershipRelease events
    sarw/<ws>/coord/upload/<model_hash>        queryable: ModelBlob -> Reply (store a model)
    sarw/<ws>/coord/epoch/<epoch>              liveliness token of the coordinator's incarnation
    sarw/<ws>/holograms/move/<agent_id>        HologramMoves (many moves by one agent, batched)
    sarw/<ws>/live/<device_id>/<node_id>/<incarnation>   liveliness token
    sarw/<ws>/health/<device_id>/<node_id>     NodeHealth
    sarw/<ws>/presence/<device_id>/<node_id>   NodePresence
    sarw/<ws>/ros/<topic...>                   RosMessage (rosbridge pass-through)
    sarw/<ws>/ros_srv/<service...>             queryable: RosServiceCall -> RosServiceResponse (rosbridge services)
    sarw/<ws>/game/events                      GameEvent
    sarw/<ws>/game/state                       queryable: -> GameState (the referee)
    sarw/<ws>/device/<device_id>/report        queryable: -> DeviceReport (the supervisor)
    sarw/<ws>/sim/human/<human_id>/truth       HeadPose in map: a simulated human's true head (simulation only)
    sarw/<ws>/sim/robot/<robot_id>/truth       RobotPose in map: a simulated robot's true pose (simulation only)
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

from sarw_edge.errors import KeyExprError

ROOT = "sarw"
_ID = re.compile(r"^[A-Za-z0-9_.~-]+$")

#: stream name -> (template, frame schemas allowed on it)
STREAMS: dict[str, tuple[str, tuple[str, ...]]] = {
    "human.head": ("human/{human_id}/head", ("head_pose",)),
    "human.head_map": ("human/{human_id}/head_map", ("head_pose",)),
    "human.alignment": ("human/{human_id}/alignment", ("alignment",)),
    "human.mesh": ("human/{human_id}/mesh", ("spatial_mesh",)),
    "human.camera": ("human/{human_id}/camera", ("compressed_image",)),
    "human.vpt.objects": ("human/{human_id}/vpt/objects", ("vpt_objects",)),
    "human.vpt.regions": ("human/{human_id}/vpt/regions", ("vpt_regions",)),
    "robot.pose": ("robot/{robot_id}/pose", ("robot_pose",)),
    "robot.keypoints": ("robot/{robot_id}/keypoints", ("body_keypoints",)),
    "robot.cloud": ("robot/{robot_id}/cloud", ("point_cloud",)),
    "robot.cloud_aug": ("robot/{robot_id}/cloud_aug", ("point_cloud",)),
    "robot.color": ("robot/{robot_id}/color", ("image", "compressed_image")),
    "robot.depth": ("robot/{robot_id}/depth", ("image",)),
    "robot.camera_info": ("robot/{robot_id}/camera_info", ("camera_info",)),
    "robot.color_aug": ("robot/{robot_id}/color_aug", ("image",)),
    "robot.labels": ("robot/{robot_id}/labels", ("image",)),
    "robot.cmd": ("robot/{robot_id}/cmd", ("robot_command",)),
    "robot.goal_status": ("robot/{robot_id}/goal_status", ("goal_status",)),
    "robot.map": ("robot/{robot_id}/map", ("occupancy_map",)),
    "tf": ("tf/{source_id}", ("transforms",)),
    "hologram.state": ("hologram/{hologram_id}/state", ("hologram_states",)),
    "hologram.move": ("hologram/{hologram_id}/move/{agent_id}", ("hologram_move",)),
    "hologram.model": ("hologram/{hologram_id}/model", ("model_ref",)),
    "holograms.state": ("holograms/state", ("hologram_states",)),
    "model": ("model/{model_hash}", ("model_blob",)),
    "coord.claim": (
        "coord/claim/{hologram_id}/{agent_id}",
        ("ownership_claim", "ownership_grant", "ownership_refusal"),
    ),
    "coord.release": ("coord/release/{hologram_id}/{agent_id}", ("ownership_release", "reply")),
    "coord.spawn": ("coord/spawn/{hologram_id}/{agent_id}", ("hologram_spawn", "reply")),
    "coord.remove": ("coord/remove/{hologram_id}/{agent_id}", ("hologram_remove", "reply")),
    "coord.snapshot": ("coord/snapshot", ("hologram_states",)),
    "coord.reset": ("coord/reset", ("table_reset", "reply")),
    "coord.offer": ("coord/offer/{hologram_id}/{agent_id}", ("ownership_offer", "reply")),
    "coord.accept": (
        "coord/accept/{hologram_id}/{agent_id}",
        ("ownership_accept", "ownership_grant", "ownership_refusal"),
    ),
    "coord.ownership": ("coord/ownership/{hologram_id}", ("ownership_grant", "ownership_release", "ownership_offer")),
    "coord.upload": ("coord/upload/{model_hash}", ("model_blob", "reply")),
    "coord.epoch": ("coord/epoch/{epoch}", ()),
    "holograms.move": ("holograms/move/{agent_id}", ("hologram_moves",)),
    "live": ("live/{device_id}/{node_id}/{incarnation}", ()),
    "health": ("health/{device_id}/{node_id}", ("node_health",)),
    "presence": ("presence/{device_id}/{node_id}", ("node_presence",)),
    "ros": ("ros/{topic}", ("ros_message",)),
    "ros.service": ("ros_srv/{topic}", ("ros_service_call", "ros_service_response")),
    "game.events": ("game/events", ("game_event",)),
    "game.state": ("game/state", ("game_state",)),
    "device.report": ("device/{device_id}/report", ("device_report",)),
    "sim.human": ("sim/human/{human_id}/truth", ("head_pose",)),
    "sim.robot": ("sim/robot/{robot_id}/truth", ("robot_pose",)),
}

#: the streams of shared manipulation, sent at once, never held back to be
#: batched (zenoh's ``express``, see :class:`~sarw_edge.bus.zenoh_bus.ZenohSettings`):
#: a hologram's moves and states and its ownership events. The rest (poses at
#: sensor rates, clouds, pass-through ROS traffic) is batched, which keeps throughput.
EXPRESS_STREAMS = frozenset({"hologram.move", "holograms.move", "hologram.state", "holograms.state", "coord.ownership"})


@dataclass(frozen=True)
class ParsedKey:
    """A key split into its workspace, stream name and ids."""

    workspace: str
    stream: str
    ids: dict[str, str] = field(default_factory=dict)

    @property
    def schemas(self) -> tuple[str, ...]:
        return STREAMS[self.stream][1]


def check_id(value: str, what: str = "id") -> str:
    if not isinstance(value, str) or not _ID.match(value):
        raise KeyExprError(f"{what} {value!r}: expected letters, digits, '_', '.', '~' or '-'", field=what)
    return value


_BUILT: dict[tuple[str, str, tuple[tuple[str, str], ...]], str] = {}


def key(workspace: str, stream: str, **ids: str) -> str:
    """Build the key of ``stream`` (a name of :data:`STREAMS`) with its ids.
    Keys built once are remembered: nodes build the same few keys at sensor rate."""
    memo = (workspace, stream, tuple(ids.items()))
    try:
        return _BUILT[memo]
    except (KeyError, TypeError):
        pass
    built = _build(workspace, stream, ids)
    if len(_BUILT) < 65536:
        _BUILT[memo] = built
    return built


def _build(workspace: str, stream: str, ids: dict[str, str]) -> str:
    try:
        template = STREAMS[stream][0]
    except KeyError:
        raise KeyExprError(f"unknown stream {stream!r}", field="stream") from None
    check_id(workspace, "workspace")
    for name, value in ids.items():
        if name == "topic":
            _check_topic(value)
        else:
            check_id(value, name)
    try:
        return f"{ROOT}/{workspace}/" + template.format(**ids)
    except KeyError as err:
        raise KeyExprError(f"stream {stream!r} needs id {err.args[0]!r}", field=str(err.args[0])) from None


def _check_topic(topic: str) -> None:
    # no stripping: "/chatter" would make the key "ros//chatter", an empty chunk
    parts = topic.split("/") if isinstance(topic, str) else [""]
    if not all(_ID.match(p) for p in parts):
        raise KeyExprError(
            f"ros topic {topic!r}: expected segments of letters, digits, '_', '.', '~' or '-'", field="topic"
        )


def pattern(workspace: str, stream: str, **ids: str) -> str:
    """A key expression for ``stream`` with every id not given as ``*``
    (``ros`` topics as ``**``)."""
    template = STREAMS[stream][0]
    names = re.findall(r"{(\w+)}", template)
    filled = {n: ids.get(n, "**" if n == "topic" else "*") for n in names}
    return f"{ROOT}/{workspace}/" + template.format(**filled)


def workspace_pattern(workspace: str) -> str:
    return f"{ROOT}/{workspace}/**"


# compiled once: first chunk of the template -> [(stream, regex of the path after
# the workspace, with named groups)], so a key is tried only against its few
# candidates ("{...}" first chunks, if a template ever has one, go under "")
_PARSERS: dict[str, list[tuple[str, re.Pattern[str]]]] = {}
for _name, (_tmpl, _schemas) in STREAMS.items():
    _rx = re.escape(_tmpl)
    _rx = re.sub(r"\\{(\w+)\\}", lambda m: f"(?P<{m.group(1)}>[A-Za-z0-9_.~-]+)", _rx)
    _rx = _rx.replace("(?P<topic>[A-Za-z0-9_.~-]+)", "(?P<topic>[A-Za-z0-9_.~-]+(?:/[A-Za-z0-9_.~-]+)*)")
    _first = _tmpl.split("/", 1)[0]
    _PARSERS.setdefault("" if "{" in _first else _first, []).append((_name, re.compile(_rx + "$")))

# parse() runs on every sample a bus receives: keys repeat, so remember them
_PARSED: dict[str, ParsedKey] = {}
_PARSED_MAX = 4096


def parse(keyexpr: str) -> ParsedKey:
    """Split a concrete key into workspace, stream and ids. The result may be
    shared with other callers: do not modify its ``ids``."""
    text = str(keyexpr)
    hit = _PARSED.get(text)
    if hit is not None:
        return hit
    prefix = ROOT + "/"
    if not text.startswith(prefix):
        raise KeyExprError(f"key {text!r}: expected to start with {prefix!r}", field="key")
    workspace, _, path = text[len(prefix) :].partition("/")
    if _ID.match(workspace):
        for name, rx in _PARSERS.get(path.split("/", 1)[0], []) + _PARSERS.get("", []):
            m = rx.match(path)
            if m:
                parsed = ParsedKey(workspace, name, m.groupdict())
                if len(_PARSED) >= _PARSED_MAX:
                    _PARSED.clear()
                _PARSED[text] = parsed
                return parsed
    raise KeyExprError(f"key {text!r}: not a sarw stream", field="key")


def is_express(key_: str) -> bool:
    """Whether frames on ``key_`` go out at once (:data:`EXPRESS_STREAMS`)."""
    try:
        return parse(key_).stream in EXPRESS_STREAMS
    except KeyExprError:
        return False


# --------------------------------------------------------------------------- key expression algebra
#
# Zenoh's rules: chunks are separated by "/" and never empty; "*" is one chunk,
# "**" any number (zero included); "$*" inside a chunk is any run of characters
# (empty included); a chunk starting with "@" is verbatim: only the same chunk
# matches it, no wildcard does. Expressions are in canonical form ("**/**" is
# "**", "**/*" is "*/**", a lone "$*" is "*"). tests/protocol/test_keyexpr_zenoh.py
# checks all of it against zenoh's own KeyExpr.


def check_keyexpr(text: str) -> str:
    """``text`` if it is a canonical key expression, else :class:`KeyExprError`
    saying why (as zenoh refuses it)."""
    why = _why_not_canonical(str(text))
    if why:
        raise KeyExprError(f"key expression {text!r}: {why}", field="key")
    return str(text)


@lru_cache(maxsize=4096)
def _why_not_canonical(text: str) -> str:
    if not text:
        return "empty"
    if "#" in text or "?" in text:
        return "'#' and '?' are not allowed"
    chunks = text.split("/")
    if "" in chunks:
        return "empty chunks (and leading or trailing '/') are not allowed"
    for c in chunks:
        if c != "**" and "**" in c:
            return f"'**' must be a whole chunk, got {c!r}"
        if "$" in c.replace("$*", ""):
            return f"'$' only as '$*', got {c!r}"
        if "$*$*" in c:
            return f"'$*$*' is not canonical (one '$*'), got {c!r}"
        if c == "$*":
            return "a lone '$*' is not canonical ('*')"
        if c != "*" and c != "**" and "*" in c.replace("$*", ""):
            return f"'*' inside a chunk must be '$*', got {c!r}"
    for a, b in itertools.pairwise(chunks):
        if a == "**" and b == "**":
            return "'**/**' is not canonical ('**')"
        if a == "**" and b == "*":
            return "'**/*' is not canonical ('*/**')"
    return ""


def _globs(c: str) -> list[str]:
    """A chunk's literal parts around its ``$*`` (one part: no wildcard)."""
    return ["", ""] if c == "*" else c.split("$*")


def _glob_match(parts: list[str], s: str) -> bool:
    """Whether ``s`` is in the glob whose literal parts (around its stars) are ``parts``."""
    if len(parts) == 1:
        return parts[0] == s
    head, tail = parts[0], parts[-1]
    if len(s) < len(head) + len(tail) or not s.startswith(head) or not s.endswith(tail):
        return False
    at, end = len(head), len(s) - len(tail)
    for mid in parts[1:-1]:
        k = s.find(mid, at, end)
        if k < 0:
            return False
        at = k + len(mid)
    return True


def _chunk_intersects(a: str, b: str) -> bool:
    if a == b:
        return True
    if a.startswith("@") or b.startswith("@"):
        return False  # a verbatim chunk: only itself
    if a == "*" or b == "*":
        return True
    pa, pb = _globs(a), _globs(b)
    if len(pa) == 1:
        return _glob_match(pb, a)
    if len(pb) == 1:
        return _glob_match(pa, b)
    # both have stars: a common word exists iff the literal heads agree (one a
    # prefix of the other) and so do the tails; the stars absorb the middles
    ha, hb, ta, tb = pa[0], pb[0], pa[-1], pb[-1]
    return (ha.startswith(hb) or hb.startswith(ha)) and (ta.endswith(tb) or tb.endswith(ta))


def _chunk_includes(a: str, b: str) -> bool:
    """Whether every chunk ``b`` stands for is one ``a`` stands for."""
    if a == b:
        return True
    if a.startswith("@") or b.startswith("@"):
        return False
    if a == "*":
        return True
    if b == "*":
        return False
    # a's stars may absorb b's stars, a's literals only b's literals: match a
    # against b with b's stars as a character no literal has (NUL)
    return _glob_match(_globs(a), "\0".join(_globs(b)))


def _walk(a: tuple[str, ...], b: tuple[str, ...], chunk: Callable[[str, str], bool], symmetric: bool) -> bool:
    """Zenoh's chunk-by-chunk walk: ``**`` in ``a`` (and in ``b`` when
    ``symmetric``: intersection) takes zero or more of the other's chunks."""
    seen: set[tuple[int, int]] = set()
    todo = [(0, 0)]
    while todo:
        i, j = todo.pop()
        if (i, j) in seen:
            continue
        seen.add((i, j))
        if i == len(a) and j == len(b):
            return True
        if i < len(a) and a[i] == "**":
            todo.append((i + 1, j))
            if j < len(b) and not b[j].startswith("@"):
                todo.append((i, j + 1))
            continue
        if j < len(b) and b[j] == "**":
            if not symmetric:
                continue  # b's "**" stands for chunks only a "**" of a covers
            todo.append((i, j + 1))
            if i < len(a) and not a[i].startswith("@"):
                todo.append((i + 1, j))
            continue
        if i < len(a) and j < len(b) and chunk(a[i], b[j]):
            todo.append((i + 1, j + 1))
    return False


@lru_cache(maxsize=65536)
def intersects(a: str, b: str) -> bool:
    """Whether some key is in both key expressions (zenoh's
    ``KeyExpr.intersects``): what decides that a subscriber gets a put, or a
    queryable a query."""
    return _walk(tuple(str(a).split("/")), tuple(str(b).split("/")), _chunk_intersects, True)


@lru_cache(maxsize=65536)
def includes(a: str, b: str) -> bool:
    """Whether every key in ``b`` is in ``a`` (zenoh's ``KeyExpr.includes``)."""
    return _walk(tuple(str(a).split("/")), tuple(str(b).split("/")), _chunk_includes, False)


def matches(keyexpr: str, key_: str) -> bool:
    """Whether the key ``key_`` is in the key expression ``keyexpr``: for a
    concrete key the same as :func:`intersects` and :func:`includes`."""
    return includes(str(keyexpr), str(key_))


def epoch_of(token: str) -> int:
    """The epoch named by a coordinator's ``coord/epoch/<n>`` token key."""
    parsed = parse(token)
    raw = parsed.ids.get("epoch", "")
    if parsed.stream != "coord.epoch" or not raw.isdigit():
        raise KeyExprError(f"key {token!r}: expected coord/epoch/<an integer>", field="epoch")
    return int(raw)
