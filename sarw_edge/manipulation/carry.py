"""Carrying a hologram: the manipulation mode of the paper (section III-D), as
a pure state machine.

::

    IDLE --start--> CLAIMING --granted--> CARRYING --put_down--> RELEASING --released--> IDLE
                       |                     |                       |
                       +--refused--> IDLE    +--lost--> IDLE         +--lost--> IDLE

At :meth:`Carry.start` the grasp offset ``T_robot_holo = inv(T_map_robot) @
T_map_holo`` is fixed (``robot`` is whatever frame carries it: ``base_link``
of a ground robot, the end effector of a manipulator). While CARRYING,
:meth:`Carry.follow` gives the hologram's pose ``T_map_holo = T_map_robot @
T_robot_holo`` at most at ``rate_hz``: the :class:`HologramMove` poses to
publish. :meth:`Carry.put_down` gives the pose to release at (where it is,
optionally lowered to a surface height, or an explicit place).
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import SarwError
from sarw_edge.geometry.transforms import check_transform, invert_transform, matrix_from_pose_msg, pose_msg_from_matrix
from sarw_edge.protocol.frames import Pose


class CarryState(StrEnum):
    IDLE = "idle"
    CLAIMING = "claiming"
    CARRYING = "carrying"
    RELEASING = "releasing"


class CarryError(SarwError):
    """A transition the carry state machine does not have."""

    cause = "carry"


def as_matrix(T: ArrayLike | Pose, field: str) -> NDArray[np.float64]:
    """``(4, 4)`` float64 of a matrix or a protocol :class:`Pose`."""
    if isinstance(T, Pose):
        return matrix_from_pose_msg(T)
    return check_transform(T, field)


class Carry:
    """One agent carrying at most one hologram."""

    def __init__(self, rate_hz: float = 30.0) -> None:
        if rate_hz <= 0:
            raise CarryError(f"rate_hz: expected > 0, got {rate_hz}", field="rate_hz")
        self.rate_hz = rate_hz
        self.state = CarryState.IDLE
        self.hologram_id = ""
        #: ``T_robot_holo`` (4, 4), fixed at :meth:`start`
        self.grasp: NDArray[np.float64] = np.eye(4)
        self._last_sent = -np.inf
        self._last_pose: Pose | None = None

    def _expect(self, *states: CarryState, what: str) -> None:
        if self.state not in states:
            raise CarryError(
                f"carry {what}: expected state {' or '.join(s.value for s in states)}, got {self.state.value}",
                field="state",
            )

    def start(self, hologram_id: str, T_map_robot: ArrayLike | Pose, T_map_holo: ArrayLike | Pose) -> None:
        """IDLE -> CLAIMING; fixes the grasp offset from the two poses now."""
        self._expect(CarryState.IDLE, what="start")
        T_r = as_matrix(T_map_robot, "T_map_robot")
        T_h = as_matrix(T_map_holo, "T_map_holo")
        self.grasp = invert_transform(T_r) @ T_h
        self.hologram_id = hologram_id
        self.state = CarryState.CLAIMING
        self._last_sent = -np.inf
        self._last_pose = None

    def granted(self) -> None:
        """CLAIMING -> CARRYING."""
        self._expect(CarryState.CLAIMING, what="granted")
        self.state = CarryState.CARRYING

    def refused(self) -> None:
        """CLAIMING -> IDLE."""
        self._expect(CarryState.CLAIMING, what="refused")
        self._reset()

    def pose_at(self, T_map_robot: ArrayLike | Pose) -> Pose:
        """The hologram's pose ``T_map_holo`` for the robot at ``T_map_robot``."""
        return pose_msg_from_matrix(as_matrix(T_map_robot, "T_map_robot") @ self.grasp)

    def follow(self, T_map_robot: ArrayLike | Pose, now: float) -> Pose | None:
        """While CARRYING: the pose to publish now, or ``None`` when the last one
        was sent less than ``1 / rate_hz`` ago (or not carrying)."""
        if self.state is not CarryState.CARRYING:
            return None
        if now - self._last_sent < 1.0 / self.rate_hz - 1e-9:
            return None
        self._last_sent = now
        self._last_pose = self.pose_at(T_map_robot)
        return self._last_pose

    def put_down(
        self, T_map_robot: ArrayLike | Pose | None = None, place: Pose | None = None, floor_z: float | None = None
    ) -> Pose | None:
        """CARRYING -> RELEASING. The pose to release at: ``place`` when given,
        else where the robot's pose puts it (or its last sent pose), with z set
        to ``floor_z`` when given. ``None``: release where the coordinator has it."""
        self._expect(CarryState.CARRYING, what="put_down")
        self.state = CarryState.RELEASING
        if place is not None:
            return place
        pose = self.pose_at(T_map_robot) if T_map_robot is not None else self._last_pose
        if pose is not None and floor_z is not None:
            x, y, _ = pose.position
            pose = Pose((x, y, float(floor_z)), pose.orientation)
        return pose

    def released(self) -> None:
        """RELEASING -> IDLE."""
        self._expect(CarryState.RELEASING, what="released")
        self._reset()

    def lost(self) -> None:
        """Any state -> IDLE (the coordinator ended the lease, or it was removed)."""
        self._reset()

    def _reset(self) -> None:
        self.state = CarryState.IDLE
        self.hologram_id = ""
        self.grasp = np.eye(4)
        self._last_pose = None
