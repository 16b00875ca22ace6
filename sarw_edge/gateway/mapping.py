"""Which rosbridge topics mean what: headsets, routes, and their resolution.

In the device file (the gateway node's ``params``)::

    headsets:
      - human_id: alice            # this headset's topics are /alice/...
        axes: ros                  # ROS#'s standard components (default)
      - human_id: bob
        axes: unity                # an app that sends raw Unity values
        time: ros2                 # stamps as {sec, nanosec}
    routes:                        # optional: these are the defaults
      - {topic: "/{human_id}/head", role: head, type: geometry_msgs/PoseStamped}
      - {topic: "/{human_id}/hologram/{hologram_id}", role: holograms, type: geometry_msgs/PoseStamped}
      ...

A route's ``topic`` is a template: ``{human_id}`` is filled for every headset,
``{hologram_id}`` (holograms) or ``{mesh_id}`` (meshes: one topic per surface)
matches one topic segment. Roles:

=========  ====  ==========================================================
role       way   meaning
=========  ====  ==========================================================
head       in    the app's camera pose -> ``human.head`` (HeadPose in
                 ``holo/<human_id>``); PoseStamped, Pose or TransformStamped
holograms  both  out: the coordinator's states, in the headset's world and
                 axes; in: the human's moves (claimed on their behalf).
                 PoseStamped / Pose / TransformStamped per hologram (topic
                 with ``{hologram_id}``), or TFMessage / TransformStamped
                 naming holograms by ``child_frame_id``
release    in    std_msgs/String: the hologram id put down ("" = all)
mesh       in    shape_msgs/Mesh -> ``human.mesh`` (SpatialMesh)
camera     in    sensor_msgs/CompressedImage -> ``human.camera``
events     out   std_msgs/String: the game's events as text
refusals   out   std_msgs/String: JSON ``{"hologram_id", "owner", "reason"}``
                 of each of this human's moves or claims refused
offers     out   std_msgs/String: JSON ``{"hologram_id", "from_agent",
                 "offered"}``: a hand-over offered to this human (true), or
                 the offer's end: withdrawn, taken, the holder's lease ended
=========  ====  ==========================================================

A mapped topic takes only its role's types: advertising it with another is
refused, and so is a publication that does not fit the type (the hub checks
and fills every known type, :mod:`sarw_edge.gateway.rostypes`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from enum import StrEnum

from sarw_edge.errors import ConfigError
from sarw_edge.gateway.hub import PASS_THROUGH, TopicRule
from sarw_edge.gateway.ops import canonical_type
from sarw_edge.gateway.rosmsg import (
    COMPRESSED_IMAGE,
    MESH,
    POSE_STAMPED,
    POSE_TYPES,
    STRING,
    TF_MESSAGE,
    TRANSFORM_STAMPED,
    Axes,
    TimeStyle,
)
from sarw_edge.protocol.keys import check_id


class Role(StrEnum):
    HEAD = "head"
    HOLOGRAMS = "holograms"
    RELEASE = "release"
    MESH = "mesh"
    CAMERA = "camera"
    EVENTS = "events"
    REFUSALS = "refusals"
    OFFERS = "offers"


#: roles whose topics carry what headsets send
_IN_ROLES = frozenset({Role.HEAD, Role.HOLOGRAMS, Role.RELEASE, Role.MESH, Role.CAMERA})

#: the message types each role takes (canonical ROS 1 names)
ROLE_TYPES: dict[Role, tuple[str, ...]] = {
    Role.HEAD: POSE_TYPES,
    Role.HOLOGRAMS: (*POSE_TYPES, TF_MESSAGE),
    Role.RELEASE: (STRING,),
    Role.MESH: (MESH,),
    Role.CAMERA: (COMPRESSED_IMAGE,),
    Role.EVENTS: (STRING,),
    Role.REFUSALS: (STRING,),
    Role.OFFERS: (STRING,),
}


@dataclass(frozen=True)
class RouteParams:
    topic: str
    role: Role
    type: str = ""
    #: overrides the headset's axes for this route
    axes: Axes | None = None


@dataclass(frozen=True)
class HeadsetParams:
    human_id: str
    axes: Axes = Axes.ROS
    time: TimeStyle = TimeStyle.ROS1
    #: ``frame_id`` of poses sent to this headset ("" = ``holo/<human_id>``)
    world_frame: str = ""
    #: a token for this headset only: a connection holding it may publish on
    #: this human's topics and on unmapped ones, not on another human's
    token: str = ""


#: the per-item placeholder each role may have in its topic
_ITEM = {Role.HOLOGRAMS: "{hologram_id}", Role.MESH: "{mesh_id}"}

DEFAULT_ROUTES: tuple[RouteParams, ...] = (
    RouteParams("/{human_id}/head", Role.HEAD, POSE_STAMPED),
    RouteParams("/{human_id}/hologram/{hologram_id}", Role.HOLOGRAMS, POSE_STAMPED),
    RouteParams("/{human_id}/holograms", Role.HOLOGRAMS, TF_MESSAGE),
    RouteParams("/{human_id}/release", Role.RELEASE, STRING),
    RouteParams("/{human_id}/spatial_mesh", Role.MESH, MESH),
    RouteParams("/{human_id}/camera/compressed", Role.CAMERA, COMPRESSED_IMAGE),
    RouteParams("/{human_id}/events", Role.EVENTS, STRING),
    RouteParams("/{human_id}/refusals", Role.REFUSALS, STRING),
    RouteParams("/{human_id}/offers", Role.OFFERS, STRING),
)


@dataclass(frozen=True)
class Route:
    """One route bound to one headset."""

    role: Role
    type: str
    axes: Axes
    headset: HeadsetParams
    template: str
    #: the template has the role's item placeholder ({hologram_id} / {mesh_id})
    per_hologram: bool

    @property
    def human_id(self) -> str:
        return self.headset.human_id

    @property
    def world_frame(self) -> str:
        return self.headset.world_frame or f"holo/{self.headset.human_id}"

    def topic_for(self, hologram_id: str = "") -> str:
        return self.template.replace("{hologram_id}", hologram_id)


@dataclass(frozen=True)
class Bound:
    """A concrete topic resolved to its route (and hologram, for per-hologram topics)."""

    route: Route
    #: the segment matched by the template's placeholder: a hologram id, or a mesh id
    hologram_id: str = ""

    @property
    def item_id(self) -> str:
        return self.hologram_id


@dataclass
class Mapping:
    """Resolves topics to routes. Build it with :meth:`build`."""

    exact: dict[str, Route] = field(default_factory=dict)
    patterns: list[tuple[re.Pattern[str], Route]] = field(default_factory=list)
    routes: list[Route] = field(default_factory=list)
    _cache: dict[str, Bound | None] = field(default_factory=dict)

    @classmethod
    def build(cls, headsets: list[HeadsetParams], routes: list[RouteParams] | None, where: str = "params") -> Mapping:
        m = cls()
        seen_humans: set[str] = set()
        for i, hs in enumerate(headsets):
            try:
                check_id(hs.human_id, "human_id")
            except Exception as err:
                raise ConfigError(f"{where}.headsets[{i}].human_id: {err}", field=f"{where}.headsets[{i}]") from None
            if hs.human_id in seen_humans:
                raise ConfigError(f"{where}.headsets[{i}].human_id: {hs.human_id!r} given twice", field="human_id")
            seen_humans.add(hs.human_id)
            for j, rp in enumerate(DEFAULT_ROUTES if routes is None else routes):
                m._add(rp, hs, f"{where}.routes[{j}]")
        return m

    def _add(self, rp: RouteParams, hs: HeadsetParams, where: str) -> None:
        typ = canonical_type(rp.type) if rp.type else ROLE_TYPES[rp.role][0]
        if typ not in ROLE_TYPES[rp.role]:
            raise ConfigError(
                f"{where}.type: role {rp.role.value!r} takes {list(ROLE_TYPES[rp.role])}, got {rp.type!r}",
                field=f"{where}.type",
            )
        if not rp.topic.startswith("/"):
            raise ConfigError(f"{where}.topic: expected a topic starting with '/', got {rp.topic!r}", field=where)
        topic = rp.topic.replace("{human_id}", hs.human_id)
        slot = _ITEM.get(rp.role, "")
        per_holo = bool(slot) and slot in topic
        if per_holo and typ == TF_MESSAGE:
            raise ConfigError(
                f"{where}.topic: {slot} is for pose routes (TFMessage names holograms itself)", field=where
            )
        if re.search(r"{(?!human_id})", topic.replace(slot, "") if slot else topic):
            raise ConfigError(
                f"{where}.topic: unknown placeholder in {rp.topic!r} (role {rp.role.value!r} takes "
                f"{{human_id}}{' and ' + slot if slot else ''})",
                field=where,
            )
        if rp.role is Role.HOLOGRAMS and not per_holo and typ not in (TF_MESSAGE, TRANSFORM_STAMPED):
            raise ConfigError(
                f"{where}: a holograms route without {{hologram_id}} needs TFMessage or TransformStamped "
                f"(child_frame_id names the hologram), got {typ!r}",
                field=where,
            )
        route = Route(rp.role, typ, rp.axes or hs.axes, hs, topic, per_holo)
        self.routes.append(route)
        if per_holo:
            rx = re.escape(topic).replace(re.escape(slot), r"(?P<h>[A-Za-z0-9_.~-]+)")
            self.patterns.append((re.compile("^" + rx + "$"), route))
        else:
            if topic in self.exact:
                raise ConfigError(f"{where}.topic: {topic!r} mapped twice", field=where)
            self.exact[topic] = route

    def resolve(self, topic: str) -> Bound | None:
        if topic in self._cache:
            return self._cache[topic]
        b: Bound | None = None
        r = self.exact.get(topic)
        if r is not None:
            b = Bound(r)
        else:
            for rx, route in self.patterns:
                mt = rx.match(topic)
                if mt:
                    b = Bound(route, mt.group("h"))
                    break
        if len(self._cache) < 100_000:
            self._cache[topic] = b
        return b

    def rule(self, topic: str) -> TopicRule:
        """The hub's rule: hologram topics carry the coordinator's states only
        (a headset's move is not relayed to other clients); other mapped
        topics relay as a rosbridge server would; unmapped ones pass through."""
        b = self.resolve(topic)
        if b is None:
            return PASS_THROUGH
        r = b.route
        h, types = r.human_id, ROLE_TYPES[r.role] if r.role in _IN_ROLES else ()
        if r.role is Role.HOLOGRAMS:
            return TopicRule(relay_local=False, external=True, human=h, types=types, type=r.type, urgent=True)
        if r.role is Role.RELEASE:
            return TopicRule(relay_local=True, external=True, human=h, types=types, type=r.type, urgent=True)
        if r.role in (Role.EVENTS, Role.REFUSALS, Role.OFFERS):
            return TopicRule(relay_local=True, external=False, human=h, types=(STRING,), type=STRING)
        return TopicRule(relay_local=True, external=True, human=h, types=types, type=r.type)

    def of_role(self, role: Role, human_id: str | None = None) -> list[Route]:
        return [r for r in self.routes if r.role is role and (human_id is None or r.human_id == human_id)]
