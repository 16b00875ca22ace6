"""A node's mirror of the coordinator's hologram table (shared by the
simulated devices, the robot agent and the game referee).

``HologramTable.attach(node)`` subscribes ``holograms.state`` and
``hologram.state``, watches the coordinator's ``coord/epoch/<n>`` token and
asks ``coord.snapshot`` at once and whenever a new coordinator incarnation
appears; frames are applied by the rules of
:class:`~sarw_edge.coordinator.mirror.TableMirror` (epochs first, then
versions).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sarw_edge.coordinator.mirror import TableMirror
from sarw_edge.geometry import matrix_from_pose_msg
from sarw_edge.node.base import Node
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame, HologramState, HologramStates


class HologramTable:
    """``states``: hologram id -> its latest :class:`HologramState`."""

    def __init__(self, on_change: Callable[[list[HologramState]], None] | None = None) -> None:
        self.mirror = TableMirror()
        self.on_change = on_change
        self._node: Node[Any] | None = None

    @property
    def states(self) -> dict[str, HologramState]:
        return self.mirror.states

    @property
    def snapshots(self) -> int:
        return self.mirror.snapshots

    @property
    def epoch(self) -> int:
        return self.mirror.epoch

    def attach(self, node: Node[Any]) -> None:
        self._node = node
        node.subscribe(node.pattern("holograms.state"), HologramStates, self.on_states)
        node.subscribe(node.pattern("hologram.state"), HologramStates, self.on_states)
        node.watch(node.pattern("coord.epoch"), self.on_coordinator)
        self.ask()

    def ask(self) -> None:
        """Ask the coordinator for its whole table."""
        if self._node is not None:
            self._node.request(self._node.key("coord.snapshot"), None, self.on_snapshot)

    def on_coordinator(self, token: str, alive: bool) -> None:
        if alive and self.mirror.coordinator_up(keys.epoch_of(token)):
            self.ask()

    def on_snapshot(self, replies: list[tuple[str, Frame]]) -> None:
        for key, frame in replies:
            if isinstance(frame, HologramStates):
                self.on_states(key, frame)

    def on_states(self, key: str, frame: HologramStates) -> None:
        changed = self.mirror.apply(frame)
        if self.mirror.wants_snapshot:
            self.mirror.wants_snapshot = False
            self.ask()
        if changed and self.on_change is not None:
            self.on_change(changed)

    def matrix(self, hologram_id: str) -> NDArray[np.float64]:
        """``T_map_hologram`` (4, 4)."""
        return matrix_from_pose_msg(self.states[hologram_id].pose)

    def position(self, hologram_id: str) -> NDArray[np.float64]:
        return np.asarray(self.states[hologram_id].pose.position, dtype=np.float64)
