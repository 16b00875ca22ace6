"""What the harness watches, as a node on the workspace's bus (the same
class under the lockstep driver and live, where it runs in the harness's
process on its own Zenoh session).

It records, from ``measure_from`` on:

* every ``human/*/vpt/objects`` frame (when it came, per human);
* every hologram state the coordinator publishes (``holograms/state``):
  per hologram, each new position with its version and when it came, and
  every state older than one already seen (out of order);
* every ``hologram/*/move`` (its sender's stamp and position: the start of a
  move's fan-out), and moves by an agent that does not hold the hologram;
* ownership events: a grant for a hologram another agent holds is a
  conflict (two owners);
* its own claimant's claim latency: it claims the hologram ``claim_id`` (on
  the table, where no agent of the game wants it) at ``claim_hz`` and
  releases it as soon as it is granted;
* with ``carry``, it carries those holograms itself (claims them and moves
  each at ``move_hz`` around a circle of ``carry_radius`` over the table):
  a steady stream of moves to time, and the coordinator profile's robots;
* presence (node kinds and process ids) and the newest health of every node;
* the humans' true heads (``sim/human/*/truth``), for the live headset apps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from sarw_edge.apps.scale.headset import HeadTrack, PosKey, pos_key
from sarw_edge.bus.base import Handle
from sarw_edge.errors import KeyExprError, ProtocolError
from sarw_edge.manipulation import ClaimLink, ClaimStatus, ClaimView
from sarw_edge.node.base import Node
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    AgentKind,
    Frame,
    HeadPose,
    HologramMove,
    HologramStates,
    NodeHealth,
    NodePresence,
    OwnershipGrant,
    OwnershipRelease,
    Pose,
)
from sarw_edge.protocol.sample import decode_sample


@dataclass(frozen=True)
class ProbeParams:
    measure_from: float = 0.0
    claim_id: str = ""
    claim_hz: float = 2.0
    carry: list[str] = field(default_factory=list)
    move_hz: float = 10.0
    carry_radius: float = 0.5
    tick_hz: float = 50.0


@dataclass
class Seen:
    """One hologram's states as the probe saw them: (version, position, when)
    for each new position."""

    states: list[tuple[int, PosKey, float]] = field(default_factory=list)
    version: int = -1


class ScaleProbe(Node[ProbeParams]):
    KIND = "scale-probe"
    Params = ProbeParams

    def start(self) -> None:
        p = self.params
        self.vpt: dict[str, list[float]] = {}
        self.seen: dict[str, Seen] = {}
        self.out_of_order = 0
        self.moves: dict[tuple[str, PosKey], tuple[float, str]] = {}
        self.foreign_moves = 0
        self.owners: dict[str, str] = {}
        self.conflicts = 0
        self.claim_ms: list[float] = []
        self.claims_refused = 0
        #: grants of ``claim_id`` so far, measured or not (the run waits for one)
        self.granted = 0
        self.present: dict[str, NodePresence] = {}
        self._health: dict[str, bytes] = {}  # key -> the newest health frame, undecoded
        self._raw: list[Handle] = []
        self.heads: dict[str, HeadTrack] = {}
        #: from when on it records (the live harness sets it once every node runs)
        self.measure_from = p.measure_from
        self._claimed_at = -1.0
        self._next_claim = 0.0
        self._carried: dict[str, float] = {}  # hologram -> phase
        self._retry: dict[str, float] = {}  # hologram -> when to claim it again
        self.refusals: list[tuple[str, str, str]] = []
        self._next_move = 0.0
        # undecoded: the probe only counts them, and decoding every human's
        # hundred rows ten times a second would take its process's GIL from
        # the moves it times
        self._raw.append(self.bus.subscribe_raw(self.pattern("human.vpt.objects"), self.on_vpt))
        self.subscribe(self.pattern("holograms.state"), HologramStates, self.on_states)
        self.subscribe(self.pattern("hologram.move"), HologramMove, self.on_move)
        self.subscribe(self.pattern("coord.ownership"), None, self.on_ownership)
        self.subscribe(self.pattern("presence"), NodePresence, self.on_presence)
        self._raw.append(self.bus.subscribe_raw(self.pattern("health"), self.on_health))
        self.subscribe(self.pattern("sim.human"), HeadPose, self.on_truth)
        self.claims = ClaimLink(self, AgentKind.ROBOT, on_change=self.on_claim, timeout_s=10.0)
        self.tick_hz = p.tick_hz

    @property
    def measuring(self) -> bool:
        return self.clock.now() >= self.measure_from

    # ------------------------------------------------------------------ inputs

    def on_vpt(self, key: str, data: bytes, encoding: str | None) -> None:
        if self.measuring:
            try:
                human = keys.parse(key).ids.get("human_id", "")
            except KeyExprError:
                return
            self.vpt.setdefault(human, []).append(self.clock.now())

    def on_states(self, key: str, frame: HologramStates) -> None:
        now = self.clock.now()
        for s in frame.states:
            seen = self.seen.setdefault(s.hologram_id, Seen())
            if s.version < seen.version:
                self.out_of_order += 1
                continue
            seen.version = s.version
            k = pos_key(s.pose.position)
            if not seen.states or seen.states[-1][1] != k:
                seen.states.append((s.version, k, now))

    def on_move(self, key: str, frame: HologramMove) -> None:
        # informative only: a move may overtake its grant (another publisher,
        # another key); the coordinator refuses a non-holder's moves itself
        if self.owners.get(frame.hologram_id, frame.agent_id) != frame.agent_id:
            self.foreign_moves += 1
        self.moves.setdefault((frame.hologram_id, pos_key(frame.pose.position)), (frame.header.stamp, frame.agent_id))

    def on_ownership(self, key: str, frame: Frame) -> None:
        if isinstance(frame, OwnershipGrant):
            old = self.owners.get(frame.hologram_id, "")
            if old and old != frame.agent_id:
                self.conflicts += 1
            self.owners[frame.hologram_id] = frame.agent_id
        elif isinstance(frame, OwnershipRelease) and self.owners.get(frame.hologram_id) == frame.agent_id:
            del self.owners[frame.hologram_id]

    def on_presence(self, key: str, frame: NodePresence) -> None:
        self.present[frame.node_id] = frame

    def on_health(self, key: str, data: bytes, encoding: str | None) -> None:
        self._health[key] = data

    @property
    def health(self) -> dict[str, NodeHealth]:
        """The newest health frame of every node, by node id (decoded when asked)."""
        out: dict[str, NodeHealth] = {}
        for key, data in self._health.items():
            try:
                h = decode_sample(key, data, NodeHealth)
            except ProtocolError:
                continue
            out[h.node_id] = h
        return out

    def stop(self) -> None:
        for h in self._raw:
            h.undeclare()

    def on_truth(self, key: str, frame: HeadPose) -> None:
        self.heads.setdefault(frame.human_id, HeadTrack()).update(frame.header.stamp, frame.pose)

    def head_at(self, human_id: str, t: float) -> Pose | None:
        """A human's head at ``t``, as its headset tracks it (any thread may ask)."""
        track = self.heads.get(human_id)
        return track.at(t) if track is not None else None

    # ------------------------------------------------------------------ claims and carrying

    def on_claim(self, view: ClaimView) -> None:
        hid = view.hologram_id
        if hid == self.params.claim_id:
            if view.status is ClaimStatus.GRANTED:
                self.granted += 1
                if self._claimed_at >= 0 and self.measuring:
                    self.claim_ms.append((self.clock.now() - self._claimed_at) * 1e3)
                self._claimed_at = -1.0
                self.claims.release(hid)
            elif view.status is ClaimStatus.REFUSED:
                self.claims_refused += 1
                self._claimed_at = -1.0
        elif hid in self.params.carry and view.status is ClaimStatus.GRANTED:
            self._carried[hid] = 2.0 * math.pi * len(self._carried) / max(1, len(self.params.carry))
        elif hid in self.params.carry and view.status in (ClaimStatus.REFUSED, ClaimStatus.LOST):
            self._carried.pop(hid, None)  # the tick claims it again after a second
            self._retry[hid] = self.clock.now() + 1.0
            self.refusals.append((hid, view.owner, view.reason))

    def tick(self, now: float) -> None:
        self.claims.tick(now)
        p = self.params
        free = (ClaimStatus.NONE, ClaimStatus.RELEASED, ClaimStatus.REFUSED)
        if (
            p.claim_id
            and p.claim_hz > 0
            and now >= self._next_claim
            and self._claimed_at < 0
            and self.claims.status(p.claim_id) in free
        ):
            self._next_claim = now + 1.0 / p.claim_hz
            self._claimed_at = now
            self.claims.claim(p.claim_id)
        for hid in p.carry:
            if self.claims.status(hid) in free and hid not in self._carried and now >= self._retry.get(hid, 0.0):
                self._retry[hid] = now + 1.0
                self.claims.claim(hid)
        if self._carried and now >= self._next_move:
            self._next_move = max(self._next_move + 1.0 / p.move_hz, now)
            for hid, phase in self._carried.items():
                a = phase + now * 0.5
                r = p.carry_radius
                pose = Pose((r * math.cos(a), r * math.sin(a), 1.2), (0.0, 0.0, 0.0, 1.0))
                self.publish(
                    self.key("hologram.move", hologram_id=hid, agent_id=self.node_id),
                    HologramMove(self.header("map", stamp=now, stream="move"), hid, self.node_id, pose),
                )

    def summary(self) -> dict[str, Any]:
        return {
            "out_of_order": self.out_of_order,
            "conflicts": self.conflicts,
            "foreign_moves": self.foreign_moves,
            "claims": len(self.claim_ms),
            "claims_refused": self.claims_refused,
        }
