"""The robot's decisions, pure: :class:`RobotBrain` steps with the time and a
:class:`View` of what the robot knows and returns intents for its node
(``robot-agent``) to carry out on the bus; :class:`RobotAgentParams` steer it."""

from __future__ import annotations

from sarw_edge.robot.brain import Phase, RobotBrain
from sarw_edge.robot.params import Delivery, RobotAgentParams, check_map, game_of
from sarw_edge.robot.view import (
    Claim,
    Count,
    Intent,
    MoveHologram,
    News,
    Offer,
    Release,
    SendPath,
    Stop,
    View,
    Withdraw,
)

__all__ = [
    "Claim",
    "Count",
    "Delivery",
    "Intent",
    "MoveHologram",
    "News",
    "Offer",
    "Phase",
    "Release",
    "RobotAgentParams",
    "RobotBrain",
    "SendPath",
    "Stop",
    "View",
    "Withdraw",
    "check_map",
    "game_of",
]
