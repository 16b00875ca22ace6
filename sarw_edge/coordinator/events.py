"""Events into the coordinator core and effects out of it.

The coordinator is a sans-I/O state machine (see :mod:`sarw_edge.coordinator.core`):
``handle(event, now) -> list[Effect]``. Events are what the network and the
clock tell it; effects are what the adapter must do, **in list order**:

* ``Journal*`` effects must be durable before any later effect of the same list
  runs (they precede every acknowledgement and every publication they back);
* :class:`Answer` is the reply to the request being handled (every request
  event gets exactly one);
* :class:`StatesChanged`, :class:`OwnershipChanged`, :class:`Spawned` and
  :class:`KeepAlive` are publications;
* :class:`FlushPoses` is the coalesced pose journal (at least every
  ``flush_interval_s``).

All poses are ``T_map_hologram``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from sarw_edge.protocol.frames import AgentKind, HologramState, Pose

# --------------------------------------------------------------------------- events


@dataclass(frozen=True, slots=True)
class Spawn:
    hologram_id: str
    agent_id: str
    model_hash: str
    pose: Pose


@dataclass(frozen=True, slots=True)
class Remove:
    hologram_id: str
    agent_id: str


@dataclass(frozen=True, slots=True)
class Claim:
    """``token`` is the claimant's liveliness key; ``stamp`` its claim's header stamp."""

    hologram_id: str
    agent_id: str
    agent_kind: AgentKind
    token: str
    stamp: float = 0.0
    priority: int = 0


@dataclass(frozen=True, slots=True)
class Release:
    """Put down at ``pose`` when given, else where it is. A candidate of an open
    claim window that releases withdraws its claim."""

    hologram_id: str
    agent_id: str
    pose: Pose | None = None
    reason: str = ""


@dataclass(frozen=True, slots=True)
class Offer:
    """The holder ``agent_id`` offers its hologram to ``to_agent`` (a hand-over);
    an empty ``to_agent`` withdraws the offer. The hologram stays the holder's
    until ``to_agent`` accepts."""

    hologram_id: str
    agent_id: str
    to_agent: str


@dataclass(frozen=True, slots=True)
class Accept:
    """``agent_id`` takes the hologram offered to it: ownership passes from the
    holder in one step (no moment in which the hologram is free)."""

    hologram_id: str
    agent_id: str
    agent_kind: AgentKind
    token: str
    stamp: float = 0.0


@dataclass(frozen=True, slots=True)
class Move:
    hologram_id: str
    agent_id: str
    pose: Pose


@dataclass(frozen=True, slots=True)
class ResetHologram:
    """One hologram of a :class:`Reset`: where it starts, and its model (to
    spawn it again if it was removed)."""

    hologram_id: str
    model_hash: str
    pose: Pose


@dataclass(frozen=True, slots=True)
class Reset:
    """Put ``holograms`` back at their poses, each free: a holder's lease ends
    (released with ``reason``), an open offer goes, a removed hologram is
    spawned again. Holograms not named are left as they are. ``agent_id``
    names who asked (counted, not checked: who may ask is the access rules'
    matter)."""

    holograms: tuple[ResetHologram, ...]
    agent_id: str
    reason: str = "reset"


@dataclass(frozen=True, slots=True)
class TokenSeen:
    token: str


@dataclass(frozen=True, slots=True)
class TokenGone:
    token: str


@dataclass(frozen=True, slots=True)
class ModelAdded:
    """The adapter stored the bytes of a model: spawns may now name its hash."""

    model_hash: str


@dataclass(frozen=True, slots=True)
class Tick:
    """Time passes: settle claim windows, end unconfirmed leases, flush, keep alive."""


Event = Spawn | Remove | Claim | Release | Offer | Accept | Move | Reset | TokenSeen | TokenGone | ModelAdded | Tick

# --------------------------------------------------------------------------- effects


class ClaimResult(StrEnum):
    GRANTED = "granted"
    REFUSED = "refused"
    #: the claim joined an open window; the decision comes at ``settle_at`` (as an
    #: ownership event, or as the answer to a claim sent again after it)
    PENDING = "pending"


@dataclass(frozen=True, slots=True)
class ClaimAnswer:
    """Answer to a :class:`Claim` (or an :class:`Accept`). ``owner`` is the holder (the winner) when
    refused; ``version`` the hologram's version when granted."""

    hologram_id: str
    agent_id: str
    result: ClaimResult
    owner: str = ""
    reason: str = ""
    version: int = 0
    token: str = ""
    settle_at: float = 0.0


@dataclass(frozen=True, slots=True)
class Ack:
    """Answer to a :class:`Spawn`, :class:`Remove`, :class:`Release`, :class:`Offer`
    or :class:`Reset` (whose ``version`` every hologram it put back has reached)."""

    ok: bool
    reason: str = ""
    version: int = 0


@dataclass(frozen=True, slots=True)
class Answer:
    reply: ClaimAnswer | Ack


@dataclass(frozen=True, slots=True)
class Row:
    """A durable row: what the journal keeps of one hologram."""

    hologram_id: str
    model_hash: str
    pose: Pose
    version: int
    owner: str = ""
    owner_kind: AgentKind | None = None
    token: str = ""
    #: the agent the holder offered it to ("" none)
    offer_to: str = ""


@dataclass(frozen=True, slots=True)
class JournalRow:
    """Write the whole row (spawn, ownership change, an offer made or ended). Durable before the ack."""

    row: Row


@dataclass(frozen=True, slots=True)
class JournalRemove:
    hologram_id: str
    version: int


@dataclass(frozen=True, slots=True)
class JournalVersions:
    """Versions up to ``reserved`` may be handed out; after a restart the
    counter resumes there, so versions only grow."""

    reserved: int


@dataclass(frozen=True, slots=True)
class FlushPoses:
    """Coalesced poses: ``(hologram_id, pose, version)`` of every hologram moved
    since the last flush."""

    poses: tuple[tuple[str, Pose, int], ...]


@dataclass(frozen=True, slots=True)
class StatesChanged:
    states: tuple[HologramState, ...]


@dataclass(frozen=True, slots=True)
class OwnershipChanged:
    """A grant (``granted``) or a release of ``hologram_id`` by or to ``agent_id``.
    ``reason`` of a grant: ``"granted"`` or ``"transferred"`` (an accepted
    offer: ``from_agent`` held it until now); of a release: ``"released"``,
    ``"lease_ended"``, ``"lease_unconfirmed"``, ``"removed"``, or a
    :class:`Reset`'s reason."""

    hologram_id: str
    agent_id: str
    granted: bool
    version: int
    token: str = ""
    pose: Pose | None = None
    reason: str = ""
    from_agent: str = ""


@dataclass(frozen=True, slots=True)
class Offered:
    """The holder offered ``hologram_id`` to ``to_agent`` (``""``: the offer was
    withdrawn, or ended with ``reason``): a publication. Offers are journaled
    (the row's ``offer_to``), so a restarted coordinator still has them."""

    hologram_id: str
    agent_id: str
    to_agent: str
    version: int
    reason: str = ""


@dataclass(frozen=True, slots=True)
class Spawned:
    """A hologram appeared: the adapter announces its model."""

    hologram_id: str
    model_hash: str


@dataclass(frozen=True, slots=True)
class KeepAlive:
    """The whole table, at the keep-alive rate."""

    states: tuple[HologramState, ...]


Effect = (
    Answer
    | JournalRow
    | JournalRemove
    | JournalVersions
    | FlushPoses
    | StatesChanged
    | OwnershipChanged
    | Offered
    | Spawned
    | KeepAlive
)

JOURNAL_EFFECTS = (JournalRow, JournalRemove, JournalVersions, FlushPoses)
