"""The coordinator: the authoritative hologram table and exclusive ownership,
as a sans-I/O state machine (paper section III-D).

::

    core = Coordinator(CoordinatorConfig(claim_window_s=0.02))
    effects = core.handle(Claim("h1", "robot1", AgentKind.ROBOT, token), now)

Events (:mod:`~sarw_edge.coordinator.events`): Spawn, Remove, Claim, Release,
Offer, Accept (a hand-over), Move, Reset (holograms back at their start, all
free), TokenSeen, TokenGone, ModelAdded, Tick. Effects: Answer (the reply),
Journal* (durable before what follows them), StatesChanged, OwnershipChanged,
Spawned, KeepAlive, FlushPoses. The rules are in
:mod:`~sarw_edge.coordinator.core`; the node that wires it to the bus and the
SQLite journal is :mod:`sarw_edge.kinds.coordinator`.
"""

from sarw_edge.coordinator.core import KIND_RANK, Coordinator, CoordinatorConfig, check_token, claim_rank
from sarw_edge.coordinator.events import (
    Accept,
    Ack,
    Answer,
    Claim,
    ClaimAnswer,
    ClaimResult,
    Effect,
    Event,
    FlushPoses,
    JournalRemove,
    JournalRow,
    JournalVersions,
    KeepAlive,
    ModelAdded,
    Move,
    Offer,
    Offered,
    OwnershipChanged,
    Release,
    Remove,
    Reset,
    ResetHologram,
    Row,
    Spawn,
    Spawned,
    StatesChanged,
    Tick,
    TokenGone,
    TokenSeen,
)

__all__ = [
    "KIND_RANK",
    "Accept",
    "Ack",
    "Answer",
    "Claim",
    "ClaimAnswer",
    "ClaimResult",
    "Coordinator",
    "CoordinatorConfig",
    "Effect",
    "Event",
    "FlushPoses",
    "JournalRemove",
    "JournalRow",
    "JournalVersions",
    "KeepAlive",
    "ModelAdded",
    "Move",
    "Offer",
    "Offered",
    "OwnershipChanged",
    "Release",
    "Remove",
    "Reset",
    "ResetHologram",
    "Row",
    "Spawn",
    "Spawned",
    "StatesChanged",
    "Tick",
    "TokenGone",
    "TokenSeen",
    "check_token",
    "claim_rank",
]
