"""Who the gateway's connections are and where its headsets' worlds lie (sans I/O).

* :class:`Clients`: the human each connection speaks for, the headset of that
  human, and each connection's liveliness token (``<node_id>.c<client>``:
  the token its claims name, so a dropped connection ends its leases);
* :class:`Alignments`: each headset's world against ``map``, from its newest
  Alignment (``T_map_holo`` and its inverse, composed as poses in plain
  floats; the identity until one comes).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from sarw_edge.gateway.effects import Live
from sarw_edge.gateway.mapping import HeadsetParams
from sarw_edge.geometry import compose_pose_msgs, invert_pose_msg
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Alignment, Pose

#: a headset world not aligned yet is ``map`` itself
_IDENTITY = Pose()


class Clients:
    def __init__(
        self, workspace: str, device_id: str, node_id: str, incarnation: str, headsets: Sequence[HeadsetParams]
    ) -> None:
        self.workspace = workspace
        self.device_id = device_id
        self.node_id = node_id
        self.incarnation = incarnation
        self.headsets = tuple(headsets)
        #: connection -> the human whose mapped topics it published on
        self.human: dict[int, str] = {}
        self._tokens: dict[int, str] = {}

    def token(self, client: int, declare: Callable[[Live], None]) -> str:
        """The liveliness token of ``client``; a new one goes to ``declare`` first."""
        tok = self._tokens.get(client)
        if tok is None:
            tok = self._tokens[client] = keys.key(
                self.workspace,
                "live",
                device_id=self.device_id,
                node_id=f"{self.node_id}.c{client}",
                incarnation=self.incarnation,
            )
            declare(Live(client, tok))
        return tok

    def closed(self, client: int) -> bool:
        """Forget ``client``; whether it had a token (to undeclare)."""
        self.human.pop(client, None)
        return self._tokens.pop(client, None) is not None

    def human_of(self, client: int, humans: frozenset[str] | None) -> str:
        """The human a connection speaks for: the one whose topics it
        published on, else the only one its token (``humans``) names."""
        h = self.human.get(client)
        if h is None:
            h = next(iter(humans)) if humans is not None and len(humans) == 1 else ""
        return h

    def headset_of(self, client: int, humans: frozenset[str] | None) -> HeadsetParams | None:
        """The headset of that human (its axes and world), or the only one there is."""
        human = self.human_of(client, humans)
        for hs in self.headsets:
            if hs.human_id == human:
                return hs
        return self.headsets[0] if len(self.headsets) == 1 else None


class Alignments:
    def __init__(self) -> None:
        #: human -> (T_map_holo, T_holo_map) of the newest Alignment, as poses
        self.poses: dict[str, tuple[Pose, Pose]] = {}

    def update(self, frame: Alignment) -> None:
        self.poses[frame.human_id] = (frame.transform, invert_pose_msg(frame.transform))

    def to_map(self, human_id: str, pose: Pose) -> Pose:
        """``pose``, given in the headset world of ``human_id``, in ``map`` (normalised)."""
        aligned = self.poses.get(human_id)
        return compose_pose_msgs(aligned[0] if aligned is not None else _IDENTITY, pose)

    def to_world(self, human_id: str, pose: Pose) -> Pose:
        """``pose``, given in ``map``, in the headset world of ``human_id``."""
        aligned = self.poses.get(human_id)
        return pose if aligned is None else compose_pose_msgs(aligned[1], pose)
