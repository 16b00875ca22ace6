"""A simulated headset that speaks only rosbridge v2 to the gateway, worn by
the simulated human (:class:`~sarw_edge.sim.human.HumanAgent`).

It is what a rehearsal of the lab, the headset app's tests and a live study's
scripted participants put in place of a person with a HoloLens: a rosbridge
client (roslibpy) on the gateway's port, as a headset app is, and nothing
else of the workspace (no zenoh, no node of its own)::

    python -m sarw_edge.sim.rosbridge_headset --url ws://127.0.0.1:9090 --human h1 \\
        --scenario compact-1h1r --offset 0.3 0.1 0 -10 --seed 4

Two parts:

* :class:`SimulatedHeadset`, sans I/O: the human and its headset. Messages
  of the headset's topics and service answers go in, the time goes in, and
  out come the messages to publish and the services to call
  (:class:`Publish`, :class:`Call`). Nothing here reads a clock or talks to
  a socket;
* :class:`RosbridgeHeadset`: the roslibpy connection and the loop that ticks
  the headset at ``rate_hz`` (and, with a :class:`TruthLink`, the simulated
  physical world's side channel on zenoh).

What the headset does (``protocols/ros/README.md`` is the gateway's side):

* **Its own world.** The headset's world sits at ``T_map_holo`` in ``map``
  (``offset``: x, y, z, yaw), which no node is told: the alignment estimates
  it, or a test publishes it. The headset knows it (it is the simulated
  physical world) and uses it both ways: every tick it publishes the head on
  ``/<id>/head`` (``geometry_msgs/PoseStamped``, ``inv(T_map_holo) @
  T_map_head``), every ``mesh_period_s`` the room's real surfaces on
  ``/<id>/spatial_mesh`` (``shape_msgs/Mesh``, subdivided to
  ``mesh_edge_m``), both in its own world; it reads the holograms' poses the
  gateway sends in its world back into ``map``.
* **What the human sees** (:class:`HoloView` per hologram): the poses of
  ``/<id>/holograms`` (``tf2_msgs/TFMessage``), the owners of
  ``/sarw/list_holograms`` (asked every ``list_period_s``; its poses stand in
  for a hologram no transform named yet), a refused claim's owner from
  ``/<id>/refusals``, and the holograms this human holds.
* **What the human does**, as its intents say: a claim is a
  ``/sarw/claim`` call (held until released); while held, the hologram
  follows the hand on ``/<id>/hologram/<hologram_id>`` (PoseStamped in the
  headset's world); a release puts it on its spot (that pose, until the
  gateway's transform shows it there or ``release_wait_s`` passed) and calls
  ``/sarw/release``; a hand-over offered on ``/<id>/offers`` is taken with
  ``/sarw/accept`` once the human stands by the robot. The robot is where
  the side channel says, else where the offered hologram is (in its hand).
* **The game** comes from ``/<id>/events``: ``start``, ``collected <hologram>
  <agent>``, ``uncollected ...``, ``end <result>``. The human acts between a
  start and an end (a headset that connects mid-game starts at the next
  ``collected`` or ``uncollected``); each game's end gives a
  :class:`GameResult`, which the CLI prints as one JSON line. A new game
  starts a fresh human where the last one stood (the referee reset the
  table).

Bad input from the gateway (a message of the wrong shape, a NaN or far-off
pose, an answer that is no object) is counted per topic and cause in
``rejected`` and dropped; it never ends the headset. A call not answered
within ``call_timeout_s`` counts as refused.

The CLI needs roslibpy, the ``rosbridge`` extra: ``pip install
'sarw-edge[rosbridge]'``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import FrameType
from typing import Any, TextIO

import numpy as np
import trimesh

from sarw_edge.errors import ConfigError, SarwError
from sarw_edge.gateway import rosmsg
from sarw_edge.gateway.rosmsg import Axes, StampedPose, TimeStyle
from sarw_edge.geometry import invert_transform, matrix_from_pose_msg, matrix_from_yaw, pose_msg_from_matrix
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame, Header, HeadPose, RobotPose
from sarw_edge.sim.bodies import Body
from sarw_edge.sim.eyes import Eyes
from sarw_edge.sim.human import (
    AcceptIntent,
    ClaimIntent,
    FloatArray,
    HoloView,
    HumanAgent,
    Intent,
    Mode,
    MoveIntent,
    ReleaseIntent,
)
from sarw_edge.sim.traits import sample_traits
from sarw_edge.vpt.fov import Headset, fov_of
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.world import World

#: what the CLI says when roslibpy is not installed
NEEDS_ROSLIBPY = "the rosbridge headset needs roslibpy: pip install 'sarw-edge[rosbridge]'"
#: the longest wait between two tries to connect (s)
RETRY_S = 1.0

CLAIM, RELEASE, ACCEPT, LIST = "claim", "release", "accept", "list"
_SERVICE_TYPES = {
    CLAIM: "sarw_msgs/Claim",
    RELEASE: "sarw_msgs/Release",
    ACCEPT: "sarw_msgs/Accept",
    LIST: "sarw_msgs/ListHolograms",
}
_SERVICE_NAMES = {CLAIM: "claim", RELEASE: "release", ACCEPT: "accept", LIST: "list_holograms"}
#: modes in which the human carries a hologram to the table
_CARRYING = frozenset({Mode.CARRY, Mode.RELEASE, Mode.RELEASING})


@dataclass(frozen=True)
class Publish:
    """A message to publish on ``topic`` (of ``type``)."""

    topic: str
    type: str
    msg: dict[str, Any]


@dataclass(frozen=True)
class Call:
    """A service to call; its answer goes to :meth:`SimulatedHeadset.on_reply`
    with ``call_id``."""

    call_id: int
    service: str
    type: str
    args: dict[str, Any]


Out = Publish | Call


@dataclass(frozen=True)
class GameResult:
    """One game as this headset saw it: ``seconds`` from its start event to its
    end event (``joined`` : it connected mid-game, so less than the game),
    ``collected`` the holograms the referee credited to this human."""

    game: int
    human: str
    seconds: float
    collected: list[str]
    result: str
    joined: bool = False

    def line(self, rejected: dict[str, int]) -> str:
        return json.dumps(
            {
                "game": self.game,
                "human": self.human,
                "seconds": round(self.seconds, 2),
                "collected": len(self.collected),
                "holograms": self.collected,
                "result": self.result,
                "joined_running": self.joined,
                "rejected": dict(sorted(rejected.items())),
            }
        )


@dataclass
class _Pending:
    kind: str
    hologram_id: str
    sent: float
    deadline: float


@dataclass
class _Release:
    T_map_spot: FloatArray
    since: float
    called: bool = False


@dataclass
class _Hold:
    """A hologram granted to this human (``since``: when the grant came)."""

    since: float


class BadInput(Exception):
    """A message or answer from the gateway that does not have the shape it should."""


def _headset_offset(offset: Sequence[float]) -> tuple[float, float, float, float]:
    if len(offset) != 4 or not all(math.isfinite(v) for v in offset):
        raise ConfigError(f"offset: expected four finite numbers x y z yaw_deg, got {list(offset)}", field="offset")
    x, y, z, yaw = (float(v) for v in offset)
    return x, y, z, yaw


def mesh_msg(vertices: FloatArray, faces: np.ndarray[Any, Any]) -> dict[str, Any]:
    """A ``shape_msgs/Mesh`` of ``vertices`` ``(n, 3)`` and ``faces`` ``(m, 3)``."""
    return {
        "triangles": [{"vertex_indices": [int(a), int(b), int(c)]} for a, b, c in faces],
        "vertices": [{"x": float(x), "y": float(y), "z": float(z)} for x, y, z in vertices],
    }


def _pose_stamped(T: FloatArray, frame_id: str, stamp: float) -> dict[str, Any]:
    sp = StampedPose(pose_msg_from_matrix(T), frame_id, stamp)
    return rosmsg.msg_from_stamped_pose(rosmsg.POSE_STAMPED, sp, Axes.ROS, TimeStyle.ROS1)


def _text(msg: Any) -> str:
    """The ``data`` of a ``std_msgs/String``."""
    if not isinstance(msg, dict):
        raise BadInput(f"expected an object, got {type(msg).__name__}")
    return rosmsg.string_from_msg(msg)


def _json_note(msg: Any, fields: dict[str, type]) -> dict[str, Any]:
    """The JSON object a ``std_msgs/String`` carries, with ``fields`` of their types."""
    try:
        note = json.loads(_text(msg))
    except ValueError as err:
        raise BadInput(f"data: expected JSON, got {str(err)[:60]}") from None
    if not isinstance(note, dict):
        raise BadInput(f"data: expected a JSON object, got {type(note).__name__}")
    for name, typ in fields.items():
        if not isinstance(note.get(name), typ):
            raise BadInput(f"data.{name}: expected {typ.__name__}, got {type(note.get(name)).__name__}")
    return note


class SimulatedHeadset:
    """The simulated human and its headset, sans I/O (see the module docstring)."""

    def __init__(
        self,
        human_id: str,
        scenario: str = "compact-1h1r",
        offset: Sequence[float] | None = None,
        seed: int = 0,
        *,
        mesh_period_s: float = 10.0,
        mesh_edge_m: float = 0.5,
        list_period_s: float = 0.5,
        call_timeout_s: float = 5.0,
        release_wait_s: float = 1.0,
        headset: Headset = Headset.HOLOLENS1,
        eyes_resolution: float = 0.25,
        look_hz: float = 0.0,
        services_prefix: str = "/sarw",
    ) -> None:
        for name, v in (("mesh_period_s", mesh_period_s), ("list_period_s", list_period_s)):
            if not v > 0:
                raise ConfigError(f"{name}: expected > 0, got {v}", field=name)
        if not call_timeout_s > 0 or not release_wait_s >= 0 or not look_hz >= 0:
            raise ConfigError("call_timeout_s > 0, release_wait_s >= 0, look_hz >= 0 expected", field="call_timeout_s")
        self.id = keys.check_id(human_id, "human_id")
        self.world = World.build(load_scenario(scenario))
        spec = next((h for h in self.world.scenario.humans if h.id == human_id), None)
        if spec is None:
            raise ConfigError(f"human: {human_id!r} is not a human of scenario {scenario!r}", field="human")
        if offset is None:
            o = spec.headset
            offset = (o.x, o.y, o.z, o.yaw_deg)
        x, y, z, yaw = _headset_offset(offset)
        #: where the headset's own world sits in ``map`` (no node is told)
        self.T_map_holo = matrix_from_yaw(math.radians(yaw), (x, y, z))
        self.T_holo_map = invert_transform(self.T_map_holo)
        self.frame_id = f"holo/{self.id}"
        self.rng = np.random.default_rng(seed)
        self.traits = sample_traits(self.rng)
        self.eyes = Eyes(self.world, fov_of(headset), eyes_resolution)
        self.walk_grid = self.world.walk_grid(self.traits.body_radius)
        self.look_period = 1.0 / look_hz if look_hz > 0 else 0.0
        self.agent = self._new_agent(spec.start, math.radians(spec.yaw_deg))
        self.mesh_period_s = mesh_period_s
        self.list_period_s = list_period_s
        self.call_timeout_s = call_timeout_s
        self.release_wait_s = release_wait_s
        pre = services_prefix.rstrip("/")
        self.services = {kind: f"{pre}/{name}" for kind, name in _SERVICE_NAMES.items()}
        self.topics = {
            "head": f"/{self.id}/head",
            "mesh": f"/{self.id}/spatial_mesh",
            "holograms": f"/{self.id}/holograms",
            "events": f"/{self.id}/events",
            "refusals": f"/{self.id}/refusals",
            "offers": f"/{self.id}/offers",
        }
        self._mesh = self._mesh_in_world(mesh_edge_m)

        # ---- what the gateway told
        #: hologram -> T_map_hologram, from the transforms (the headset's world, mapped back)
        self.poses: dict[str, FloatArray] = {}
        #: hologram -> T_map_hologram and owner, from the newest list
        self.listed: dict[str, FloatArray] = {}
        self.owners: dict[str, str] = {}
        #: hologram -> the robot offering it to this human
        self.offers: dict[str, str] = {}
        #: set by the adapter from the side channel: robot id -> (x, y) in map, and the bodies to keep clear of
        self.robots: dict[str, tuple[float, float]] = {}
        self.bodies: list[Body] = []

        # ---- what this human does
        self.held: dict[str, _Hold] = {}
        self.releasing: dict[str, _Release] = {}
        self._calls: dict[int, _Pending] = {}
        #: claims and accepts given up (timed out): a grant that comes late is let go of
        self._expired: dict[int, _Pending] = {}
        #: holograms such a late grant gave this human: released at the next tick
        self._late_release: list[str] = []
        self._next_id = 0
        self._next_mesh = -math.inf
        self._next_list = -math.inf

        # ---- the game
        self.game = 0
        self.started = False
        self.ended = False
        self.joined = False
        self.started_at = 0.0
        #: hologram -> who the referee credits it to, this game
        self.collected: dict[str, str] = {}
        self.results: list[GameResult] = []
        #: counters of what the headset did, and of what it dropped per cause
        self.counters: dict[str, int] = {}
        self.rejected: dict[str, int] = {}

    # ------------------------------------------------------------------ setup

    def _new_agent(self, start: tuple[float, float], yaw: float) -> HumanAgent:
        return HumanAgent(
            self.id,
            self.world,
            self.traits,
            start,
            yaw,
            self.rng,
            self.eyes,
            walk_grid=self.walk_grid,
            look_period=self.look_period,
        )

    def _mesh_in_world(self, edge_m: float) -> dict[str, Any]:
        """The room's real surfaces in the headset's world, as a ``shape_msgs/Mesh``."""
        mesh = self.world.room_mesh
        v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
        if edge_m > 0:
            v, f = trimesh.remesh.subdivide_to_size(v, f, edge_m)  # type: ignore[no-untyped-call]
        v = np.asarray(v, dtype=np.float64) @ self.T_holo_map[:3, :3].T + self.T_holo_map[:3, 3]
        return mesh_msg(v, np.asarray(f, dtype=np.int64))

    def subscriptions(self) -> list[tuple[str, str, Callable[[Any, float], None]]]:
        """(topic, type, handler) of what the headset listens to."""
        s = rosmsg.STRING
        return [
            (self.topics["holograms"], rosmsg.TF_MESSAGE, self.on_holograms),
            (self.topics["events"], s, self.on_event),
            (self.topics["refusals"], s, self.on_refusal),
            (self.topics["offers"], s, self.on_offer),
        ]

    def count(self, name: str, n: int = 1) -> None:
        self.counters[name] = self.counters.get(name, 0) + n

    def reject(self, what: str, err: Exception) -> None:
        """Count bad input from the gateway by where it came and why, and drop it."""
        cause = "bad_value" if isinstance(err, rosmsg.ConversionError) else "bad_shape"
        self.rejected[f"{what}.{cause}"] = self.rejected.get(f"{what}.{cause}", 0) + 1

    def _guard(self, what: str, fn: Callable[[], None]) -> None:
        try:
            fn()
        except (BadInput, SarwError, KeyError, TypeError, ValueError, AttributeError, IndexError) as err:
            self.reject(what, err)

    # ------------------------------------------------------------------ from the gateway

    def on_holograms(self, msg: Any, now: float) -> None:
        """``/<id>/holograms``: each transform names a hologram, in the headset's world."""

        def read() -> None:
            if not isinstance(msg, dict):
                raise BadInput(f"expected an object, got {type(msg).__name__}")
            got = []
            for sp in rosmsg.tf_from_msg(msg, Axes.ROS):
                hid = keys.check_id(sp.child, "child_frame_id")
                got.append((hid, self.T_map_holo @ matrix_from_pose_msg(sp.pose)))
            for hid, T in got:
                self.poses[hid] = T
            self.count("transforms", len(got))

        self._guard("holograms", read)

    def on_list(self, values: Any, sent: float) -> None:
        """A ``/sarw/list_holograms`` answer (poses in ``map``), asked at ``sent``."""

        def read() -> None:
            items = values.get("holograms") if isinstance(values, dict) else None
            if not isinstance(items, list):
                raise BadInput("holograms: expected a list")
            listed: dict[str, FloatArray] = {}
            owners: dict[str, str] = {}
            for it in items:
                hid = it.get("hologram_id") if isinstance(it, dict) else None
                if not isinstance(hid, str) or not isinstance(it.get("owner"), str):
                    raise BadInput("holograms[]: expected {hologram_id, owner, pose}")
                keys.check_id(hid, "hologram_id")
                listed[hid] = matrix_from_pose_msg(rosmsg.pose_from_msg(it.get("pose"), Axes.ROS, "pose"))
                owners[hid] = it["owner"]
            self.listed, self.owners = listed, owners
            for hid in [h for h in self.poses if h not in listed]:
                del self.poses[hid]  # removed
            for hid, hold in list(self.held.items()):
                # a grant older than the question that the coordinator no longer shows: the lease ended
                if hold.since < sent and owners.get(hid, "") != self.id and hid not in self.releasing:
                    self._lost(hid, sent)
            self.count("lists")

        self._guard("list", read)

    def on_refusal(self, msg: Any, now: float) -> None:
        def read() -> None:
            note = _json_note(msg, {"hologram_id": str, "owner": str})
            hid = keys.check_id(note["hologram_id"], "hologram_id")
            if note["owner"] and note["owner"] != self.id:
                self.owners[hid] = note["owner"]
            self.count("refusals")

        self._guard("refusals", read)

    def on_offer(self, msg: Any, now: float) -> None:
        def read() -> None:
            note = _json_note(msg, {"hologram_id": str, "from_agent": str, "offered": bool})
            hid = keys.check_id(note["hologram_id"], "hologram_id")
            if note["offered"]:
                self.offers[hid] = keys.check_id(note["from_agent"], "from_agent")
                self.count("offers")
            else:
                self.offers.pop(hid, None)

        self._guard("offers", read)

    def on_event(self, msg: Any, now: float) -> None:
        """``/<id>/events``: ``kind [hologram] [agent] [detail]``."""

        def read() -> None:
            parts = _text(msg).split()
            if not parts:
                raise BadInput("data: an empty event")
            kind = parts[0]
            if kind == "start":
                self._start(now, joined=False)
            elif kind == "end":
                self._end(now, parts[1] if len(parts) > 1 else "")
            elif kind in ("collected", "uncollected"):
                if len(parts) < 2:
                    raise BadInput(f"data: {kind!r} names no hologram")
                if not self.started:  # connected mid-game (between two games the next start comes)
                    self._start(now, joined=True)
                if self.ended:  # after the end, until the next start: nothing to credit
                    return
                if kind == "collected":
                    self.collected[parts[1]] = parts[2] if len(parts) > 2 else ""
                else:
                    self.collected.pop(parts[1], None)
            self.count(f"events_{kind}" if kind in ("start", "end", "collected", "uncollected") else "events_other")

        self._guard("events", read)

    def on_reply(self, call_id: int, ok: bool, values: Any, now: float) -> None:
        """The answer of the call ``call_id``: rosbridge's ``result`` and ``values``."""
        p = self._calls.pop(call_id, None)
        if p is None:
            late = self._expired.pop(call_id, None)
            granted = isinstance(values, dict) and values.get("granted") is True
            if late is not None and ok and granted and late.hologram_id not in self.held:
                self.count("late_grants_released")
                self._late_release.append(late.hologram_id)
            return
        if p.kind == LIST:
            if ok:
                self.on_list(values, p.sent)
            else:
                self.count("lists_failed")
            return
        if not isinstance(values, dict):
            self.reject(f"{p.kind}_answer", BadInput("values: expected an object"))
            values = {}
        if p.kind in (CLAIM, ACCEPT):
            granted = ok and values.get("granted") is True
            owner = values.get("owner")
            self._claimed(p.hologram_id, granted, owner if isinstance(owner, str) else "", now)
        elif p.kind == RELEASE:
            self._released(p.hologram_id, ok and values.get("ok") is True, str(values.get("reason", "")), now)

    # ------------------------------------------------------------------ the game

    def _start(self, now: float, joined: bool) -> None:
        if self.started and not self.ended:
            return
        self.game += 1
        if self.game > 1:  # a new game on a reset table: a fresh human where the last one stood
            s = self.agent.state
            self.agent = self._new_agent((s.x, s.y), s.yaw)
        self.started, self.ended, self.joined = True, False, joined
        self.started_at = now
        self.collected = {}
        self.count("games_joined" if joined else "games_started")

    def _end(self, now: float, result: str) -> None:
        if not self.started or self.ended:
            return
        self.ended = True
        mine = sorted(h for h, a in self.collected.items() if a == self.id)
        self.results.append(GameResult(self.game, self.id, now - self.started_at, mine, result, self.joined))

    def take_results(self) -> list[GameResult]:
        out, self.results = self.results, []
        return out

    @property
    def playing(self) -> bool:
        return self.started and not self.ended

    # ------------------------------------------------------------------ the view

    def view(self) -> dict[str, HoloView]:
        """Hologram -> pose in ``map`` and holder, as the human knows them."""
        out: dict[str, HoloView] = {}
        for hid in self.poses.keys() | self.listed.keys():
            T = self.poses.get(hid)
            owner = self.id if hid in self.held else self.owners.get(hid, "")
            out[hid] = HoloView(T if T is not None else self.listed[hid], owner)
        return out

    def _robots(self, view: dict[str, HoloView]) -> dict[str, tuple[float, float]]:
        """Where the robots are as the human sees them: the side channel's,
        else an offering robot where the hologram it offers is (in its hand)."""
        robots = dict(self.robots)
        for hid, robot in self.offers.items():
            v = view.get(hid)
            if robot not in robots and v is not None:
                robots[robot] = (float(v.T_map_hologram[0, 3]), float(v.T_map_hologram[1, 3]))
        return robots

    # ------------------------------------------------------------------ holds

    def _call(self, kind: str, args: dict[str, Any], now: float, hologram_id: str = "") -> Call:
        self._next_id += 1
        self._calls[self._next_id] = _Pending(kind, hologram_id, now, now + self.call_timeout_s)
        return Call(self._next_id, self.services[kind], _SERVICE_TYPES[kind], args)

    def _hold_call(self, kind: str, hologram_id: str, now: float) -> Call:
        self.count(f"{kind}s")
        return self._call(kind, {"hologram_id": hologram_id, "agent_id": self.id}, now, hologram_id)

    def _claimed(self, hid: str, granted: bool, owner: str, now: float) -> None:
        if granted:
            self.held[hid] = _Hold(now)
            self.count("grants")
        else:
            if owner and owner != self.id:
                self.owners[hid] = owner
            self.count("claims_refused")
        self.agent.on_claim(hid, granted, now, self.view())

    def _released(self, hid: str, ok: bool, reason: str, now: float) -> None:
        self.releasing.pop(hid, None)
        if ok:
            self.held.pop(hid, None)
            self.owners[hid] = ""
            self.count("released")
            self.agent.on_released(hid, True, now, self.view())
        elif reason == "not_holder":  # the coordinator gave it to nobody or to another
            self._lost(hid, now)
        else:
            self.count("releases_refused")
            self.agent.on_released(hid, False, now, self.view())

    def _lost(self, hid: str, now: float) -> None:
        """A hold this human no longer has (its lease ended, the connection
        dropped): the human lets it be, as after a refused claim."""
        self.held.pop(hid, None)
        self.releasing.pop(hid, None)
        self.count("holds_lost")
        a = self.agent
        if a.holding == hid:
            a.holding = ""
        if a.task.hologram_id == hid and a.task.mode in _CARRYING:
            a.task.mode = Mode.CLAIMING
            a.on_claim(hid, False, now, self.view())

    def disconnected(self, now: float) -> None:
        """The connection dropped: the gateway let go of every hold of it, and
        no call of it will be answered."""
        for hid in list(self.held):
            self._lost(hid, now)
        for call_id in list(self._calls):
            self._expire(call_id, now)

    def _expire(self, call_id: int, now: float) -> None:
        p = self._calls.pop(call_id)
        self.count("calls_timed_out")
        if p.kind in (CLAIM, ACCEPT):
            self._expired[call_id] = p
            self.agent.on_claim(p.hologram_id, False, now, self.view())
        elif p.kind == RELEASE:
            self._released(p.hologram_id, False, "timeout", now)

    # ------------------------------------------------------------------ the tick

    def tick(self, now: float) -> list[Out]:
        """Step the human to ``now``; what to publish and call."""
        out: list[Out] = []
        for call_id in [c for c, p in self._calls.items() if now >= p.deadline]:
            self._expire(call_id, now)
        for cid in [c for c, p in self._expired.items() if now >= p.deadline + 60.0]:
            del self._expired[cid]
        for hid in self._late_release:
            out.append(self._hold_call(RELEASE, hid, now))
        self._late_release = []
        if now >= self._next_mesh:
            self._next_mesh = now + self.mesh_period_s
            out.append(Publish(self.topics["mesh"], rosmsg.MESH, self._mesh))
            self.count("meshes")
        if now >= self._next_list and not any(p.kind == LIST for p in self._calls.values()):
            self._next_list = now + self.list_period_s
            out.append(self._call(LIST, {}, now))
        view = self.view()
        if self.playing and view:
            a = self.agent
            a.offers = dict(self.offers)
            a.robots = self._robots(view)
            a.bodies = list(self.bodies)
            out += self._act(a.step(now, view), now)
        elif self.ended:
            if self.agent.task.mode is not Mode.DONE:
                self.agent.step(now, view, game_over=True)
            for hid in [h for h in self.held if h not in self.releasing]:
                del self.held[hid]  # the game is over: let go of what is held, where it is
                out.append(self._hold_call(RELEASE, hid, now))
        out += self._releases(now)
        T = self.T_holo_map @ self.agent.T_map_head()
        out.append(Publish(self.topics["head"], rosmsg.POSE_STAMPED, _pose_stamped(T, self.frame_id, now)))
        self.count("heads")
        return out

    def _move(self, hid: str, T_map: FloatArray, now: float) -> Publish:
        self.count("moves")
        msg = _pose_stamped(self.T_holo_map @ T_map, self.frame_id, now)
        return Publish(f"/{self.id}/hologram/{hid}", rosmsg.POSE_STAMPED, msg)

    def _act(self, intents: list[Intent], now: float) -> list[Out]:
        out: list[Out] = []
        for it in intents:
            if isinstance(it, ClaimIntent):
                out.append(self._hold_call(CLAIM, it.hologram_id, now))
            elif isinstance(it, AcceptIntent):
                out.append(self._hold_call(ACCEPT, it.hologram_id, now))
            elif isinstance(it, MoveIntent):
                if it.hologram_id in self.held and it.hologram_id not in self.releasing:
                    out.append(self._move(it.hologram_id, it.T_map_hologram, now))
            elif isinstance(it, ReleaseIntent):
                if it.hologram_id in self.held:
                    self.releasing[it.hologram_id] = _Release(it.T_map_hologram, now)
                else:  # not held (any more): nothing to put down
                    self._lost(it.hologram_id, now)
        return out

    def _releases(self, now: float) -> list[Out]:
        """Each hologram being put down: on its spot until the gateway shows it
        there (or ``release_wait_s`` passed), then released."""
        out: list[Out] = []
        for hid, r in self.releasing.items():
            if r.called:
                continue
            T = self.poses.get(hid)
            there = T is not None and float(np.linalg.norm(T[:3, 3] - r.T_map_spot[:3, 3])) < 0.02
            if there or now - r.since >= self.release_wait_s:
                r.called = True
                out.append(self._hold_call(RELEASE, hid, now))
            else:
                out.append(self._move(hid, r.T_map_spot, now))
        return out


# ---------------------------------------------------------------------- the side channel


class TruthLink:
    """The simulated physical world's side channel on zenoh (client mode): the
    true head on ``sim/human/<id>/truth`` (HeadPose in ``map``, as
    ``sim-human`` publishes it) for simulated robot cameras, and the other
    bodies the human sees (``sim/robot/*/truth``, ``sim/human/*/truth``)."""

    def __init__(self, endpoint: str, workspace: str, human_id: str) -> None:
        from sarw_edge.bus.zenoh_bus import ZenohSettings, open_bus

        self.workspace = workspace
        self.human_id = human_id
        settings = ZenohSettings(mode="client", connect=(endpoint,), multicast_scouting=False)
        self.bus = open_bus(workspace, settings)
        self.key = keys.key(workspace, "sim.human", human_id=human_id)
        self.robots: dict[str, tuple[float, float]] = {}
        self.humans: dict[str, tuple[float, float]] = {}
        self.seq = 0
        self.bus.subscribe(keys.pattern(workspace, "sim.robot"), self._on_robot, RobotPose, latest=True)
        self.bus.subscribe(keys.pattern(workspace, "sim.human"), self._on_human, HeadPose, latest=True)

    def _on_robot(self, key: str, f: Frame) -> None:
        if isinstance(f, RobotPose):
            self.robots[f.robot_id] = (f.pose.position[0], f.pose.position[1])

    def _on_human(self, key: str, f: Frame) -> None:
        if isinstance(f, HeadPose) and f.human_id != self.human_id:
            self.humans[f.human_id] = (f.pose.position[0], f.pose.position[1])

    def bodies(self, body_radius: float) -> list[Body]:
        """The other bodies, with ``sim-human``'s clearances (radii plus how far one moves between two sightings)."""
        r = body_radius
        out = [Body(rid, x, y, r + 0.177 + 0.15) for rid, (x, y) in self.robots.items()]
        return out + [Body(hid, x, y, 2 * r + 0.35) for hid, (x, y) in self.humans.items()]

    def publish(self, T_map_head: FloatArray, stamp: float) -> None:
        self.seq += 1
        head = Header(stamp=stamp, frame_id="map", source=f"rosbridge-headset/{self.human_id}", seq=self.seq)
        self.bus.publish(self.key, HeadPose(head, self.human_id, pose_msg_from_matrix(T_map_head)))

    def drain(self) -> None:
        self.bus.inbox.drain()

    def close(self) -> None:
        self.bus.close()


# ---------------------------------------------------------------------- the connection


class LostConnection(SarwError):
    """The gateway went away and did not come back within ``reconnect_s``."""


def _roslibpy() -> Any:
    try:
        import roslibpy
    except ImportError:
        raise ConfigError(NEEDS_ROSLIBPY, field="roslibpy") from None
    return roslibpy


class RosbridgeHeadset:
    """A :class:`SimulatedHeadset` on a rosbridge connection (roslibpy), ticked
    at ``rate_hz``. roslibpy's callbacks (its own thread) only queue what
    came; the tick handles it, so the headset itself runs on one thread.
    roslibpy connects again after a drop; a drop longer than
    ``reconnect_s`` ends :meth:`run` with :class:`LostConnection`."""

    def __init__(
        self,
        url: str,
        core: SimulatedHeadset,
        token: str = "",
        rate_hz: float = 10.0,
        games: int = 1,
        truth: TruthLink | None = None,
        connect_timeout_s: float = 15.0,
        reconnect_s: float = 15.0,
        out: TextIO | None = None,
    ) -> None:
        if not rate_hz > 0:
            raise ConfigError(f"rate_hz: expected > 0, got {rate_hz}", field="rate_hz")
        if games < 0:
            raise ConfigError(f"games: expected >= 0 (0: for ever), got {games}", field="games")
        if not url.startswith(("ws://", "wss://")):
            raise ConfigError(f"url: expected ws://host:port or wss://host:port, got {url!r}", field="url")
        self.roslibpy = _roslibpy()
        self.url = url
        self.core = core
        self.token = token
        self.rate_hz = rate_hz
        self.games = games
        self.truth = truth
        self.connect_timeout_s = connect_timeout_s
        self.reconnect_s = reconnect_s
        self.out = out if out is not None else sys.stdout
        self.inbox: queue.SimpleQueue[Callable[[float], None]] = queue.SimpleQueue()
        self.stop = threading.Event()
        self.connected = False
        self.lost_at: float | None = None
        self.games_done = 0
        self.ros: Any = None
        self._topics: dict[str, Any] = {}
        self._services: dict[str, Any] = {}

    # ---- roslibpy's thread: queue only

    def _queue(self, fn: Callable[[Any, float], None]) -> Callable[[Any], None]:
        def cb(msg: Any) -> None:
            self.inbox.put(lambda now: fn(msg, now))

        return cb

    def _on_ready(self, _proto: Any) -> None:
        self.inbox.put(lambda now: self._set_connected(True, now))

    def _on_close(self, _proto: Any) -> None:
        self.inbox.put(lambda now: self._set_connected(False, now))

    def _set_connected(self, up: bool, now: float) -> None:
        if up and not self.connected:
            self.connected, self.lost_at = True, None
        elif not up and self.connected:
            self.connected, self.lost_at = False, now
            self.core.disconnected(now)
            self.core.count("disconnects")

    # ---- the loop's thread

    def connect(self) -> None:
        r = self.roslibpy
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else None
        try:
            self.ros = r.Ros(self.url, headers=headers, transport="asyncio")
        except TypeError:  # roslibpy before 2.1: one transport
            self.ros = r.Ros(self.url, headers=headers)
        # try again every second at most (roslibpy's backoff grows to an hour): a
        # headset started beside its gateway connects as soon as the gateway listens
        self.ros.factory.maxDelay = RETRY_S
        self.ros.on("ready", self._on_ready)
        self.ros.on("close", self._on_close)
        try:
            self.ros.run(timeout=self.connect_timeout_s)
        except Exception as err:
            raise LostConnection(f"cannot connect to {self.url} within {self.connect_timeout_s:g} s ({err})") from None
        self.connected = True
        for topic, typ, handler in self.core.subscriptions():
            self._topic(topic, typ).subscribe(self._queue(handler))

    def _topic(self, name: str, typ: str) -> Any:
        t = self._topics.get(name)
        if t is None:
            t = self._topics[name] = self.roslibpy.Topic(self.ros, name, typ)
        return t

    def _do(self, o: Out, now: float) -> None:
        r = self.roslibpy
        if isinstance(o, Publish):
            if self.connected:
                self._topic(o.topic, o.type).publish(r.Message(o.msg))
            return
        if not self.connected:  # never answered: it times out
            return
        svc = self._services.get(o.service)
        if svc is None:
            svc = self._services[o.service] = r.Service(self.ros, o.service, o.type)
        cid = o.call_id

        def answered(ok: bool) -> Callable[[Any], None]:
            def cb(values: Any) -> None:  # a ServiceResponse (a mapping), or what the gateway sent
                v = dict(values) if isinstance(values, Mapping) else values
                self.inbox.put(lambda now: self.core.on_reply(cid, ok, v, now))

            return cb

        svc.call(r.ServiceRequest(o.args), answered(True), answered(False))

    def step(self, now: float) -> list[GameResult]:
        """One tick: what came, the human's step, what goes out; the games that ended."""
        while True:
            try:
                fn = self.inbox.get_nowait()
            except queue.Empty:
                break
            fn(now)
        if self.truth is not None:
            self.truth.drain()
            self.core.robots = dict(self.truth.robots)
            self.core.bodies = self.truth.bodies(self.core.traits.body_radius)
        for o in self.core.tick(now):
            self._do(o, now)
        if self.truth is not None:
            self.truth.publish(self.core.agent.T_map_head(), time.time())
        if self.lost_at is not None and now - self.lost_at > self.reconnect_s:
            raise LostConnection(
                f"lost the connection to {self.url} and could not make it again in {self.reconnect_s:g} s"
            )
        return self.core.take_results()

    def run(self) -> int:
        """Connect and play until ``games`` games ended (0: for ever) or
        :attr:`stop` is set; prints each game's JSON line. Raises
        :class:`LostConnection`."""
        self.connect()
        period = 1.0 / self.rate_hz
        due = time.monotonic()
        try:
            while not self.stop.is_set():
                for res in self.step(time.monotonic()):
                    print(res.line(self.core.rejected), file=self.out, flush=True)
                    self.games_done += 1
                if self.games and self.games_done >= self.games:
                    break
                due += period
                self.stop.wait(max(0.0, due - time.monotonic()))
                due = max(due, time.monotonic() - period)  # a late tick does not make a burst
        finally:
            self.close()
        return 0

    def close(self) -> None:
        if self.ros is not None and self.connected:
            with contextlib.suppress(Exception):
                self.ros.close(timeout=2)
        if self.truth is not None:
            self.truth.close()


# ---------------------------------------------------------------------- CLI


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        prog="python -m sarw_edge.sim.rosbridge_headset",
        description="A simulated headset worn by the simulated human, speaking rosbridge v2 to a gateway.",
    )
    ap.add_argument("--url", required=True, help="the gateway: ws://host:port (wss:// under TLS)")
    ap.add_argument("--human", required=True, help="the human id (the headset's topics are /<human>/...)")
    ap.add_argument("--scenario", default="compact-1h1r", help="a built-in scenario or a scenario file")
    ap.add_argument(
        "--offset",
        nargs=4,
        type=float,
        metavar=("X", "Y", "Z", "YAW_DEG"),
        help="T_map_holo: where the headset's own world sits in map (default: the scenario's)",
    )
    ap.add_argument("--token", default="", help="the gateway's token (sent as a Bearer header)")
    ap.add_argument("--seed", type=int, default=0, help="draws the human's traits")
    ap.add_argument("--rate-hz", type=float, default=10.0)
    ap.add_argument("--mesh-period-s", type=float, default=10.0)
    ap.add_argument(
        "--mesh-edge-m", type=float, default=0.5, help="the spatial mesh's triangle size (0: the room's own)"
    )
    ap.add_argument("--games", type=int, default=1, help="exit after this many games (0: never)")
    ap.add_argument("--look-hz", type=float, default=0.0, help="how often the human looks (0: every tick)")
    ap.add_argument(
        "--reconnect-s", type=float, default=15.0, help="a lost connection not made again in this long ends it"
    )
    ap.add_argument("--connect-timeout-s", type=float, default=15.0)
    ap.add_argument(
        "--truth-connect", default="", metavar="ENDPOINT", help="publish the true head on zenoh (sim/human/<id>/truth)"
    )
    ap.add_argument("--workspace", default="", help="the workspace of --truth-connect")
    return ap.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    a = parse_args(argv)
    truth: TruthLink | None = None
    try:
        _roslibpy()
        if a.truth_connect and not a.workspace:
            raise ConfigError("--truth-connect needs --workspace", field="workspace")
        core = SimulatedHeadset(
            a.human,
            a.scenario,
            a.offset,
            a.seed,
            mesh_period_s=a.mesh_period_s,
            mesh_edge_m=a.mesh_edge_m,
            look_hz=a.look_hz,
        )
        if a.truth_connect:
            truth = TruthLink(a.truth_connect, a.workspace, a.human)
        headset = RosbridgeHeadset(
            a.url,
            core,
            token=a.token,
            rate_hz=a.rate_hz,
            games=a.games,
            truth=truth,
            connect_timeout_s=a.connect_timeout_s,
            reconnect_s=a.reconnect_s,
        )
    except SarwError as err:
        if truth is not None:
            truth.close()
        print(f"error: {err}", file=sys.stderr)
        return 2

    def on_signal(signum: int, frame: FrameType | None) -> None:
        headset.stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    try:
        return headset.run()
    except LostConnection as err:
        print(f"error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())


__all__ = [
    "NEEDS_ROSLIBPY",
    "Call",
    "GameResult",
    "LostConnection",
    "Publish",
    "RosbridgeHeadset",
    "SimulatedHeadset",
    "TruthLink",
    "main",
]
