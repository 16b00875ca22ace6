"""The coordinator's hologram table as every other node mirrors it, sans I/O.

A coordinator's versions are pairs ``(epoch, version)`` (protocols/SPEC.md,
Versions): ``epoch`` counts its incarnations (journaled, raised at every
start), ``version`` grows within one. A :class:`TableMirror` applies
``HologramStates`` frames by these rules:

* a frame of an **older epoch** than the mirror's is stale (a frame of a
  dead incarnation still in flight): ignored, counted in ``stale``;
* a frame of a **newer epoch** is the new incarnation speaking: a snapshot
  replaces the table whatever its counters; a change is applied and the
  mirror asks for the snapshot (``wants_snapshot``);
* in the **same epoch** a state replaces the mirror's only when its version
  is higher (one change arrives on the batched and the per-hologram key);
  a snapshot replaces the table, keeping a state it already has newer.

The coordinator's liveliness token (``coord/epoch/<n>``) tells the mirror
which incarnation is current (:meth:`coordinator_up`): an epoch lower than
the mirror's (a journal lost, so the counter started again) is taken as
current too, and its snapshot asked for. Mirrors: the nodes' table
(:mod:`sarw_edge.node.hologram_table`), the VPT worker's, the gateway's and
:class:`~sarw_edge.manipulation.ClaimLink`'s.

States come from the live coordinator only (the security rules): once a
coordinator's token has been seen, a frame of a **newer epoch with no live
token** is refused (cause ``not_coordinator``: anyone may write a big epoch,
only the coordinator declares its token, which the access rules allow it
alone), and within the epoch a version more than :data:`MAX_STEP` beyond what
the incarnation has shown is refused (cause ``version_jump``: no coordinator
counts that fast), so a forged version can neither replace the table nor
stick in it. Refusals raise :class:`~sarw_edge.errors.ValidationError`, which
the node's handler guard counts per cause. Before any token is seen (a test's
probe, a node alone) frames are taken as they come.
"""

from __future__ import annotations

from dataclasses import replace

from sarw_edge.errors import ValidationError
from sarw_edge.protocol.frames import HologramState, HologramStates

#: the most a version may exceed what the followed incarnation has shown (a
#: coordinator changes a hologram at most some hundred times a second)
MAX_STEP = 1 << 32


class TableMirror:
    """``states``: hologram id -> its latest :class:`HologramState` (removed ones
    leave; the dict is updated in place, never replaced). ``epoch``: the
    coordinator incarnation the table is from (-1: none yet)."""

    def __init__(self) -> None:
        self.states: dict[str, HologramState] = {}
        self.epoch = -1
        #: frames of an older epoch ignored
        self.stale = 0
        self.snapshots = 0
        #: a newer incarnation spoke before its snapshot came: ask for it
        self.wants_snapshot = False
        self._adopt = False
        #: epochs whose coordinator token is alive (None: no token seen yet)
        self._live: set[int] | None = None
        #: the highest version the followed incarnation has shown
        self._max = 0

    def coordinator_down(self, epoch: int) -> None:
        """The coordinator token of ``epoch`` went (the table stays)."""
        if self._live is not None:
            self._live.discard(epoch)

    def coordinator_up(self, epoch: int) -> bool:
        """The coordinator of ``epoch`` is alive (its token appeared). Returns
        whether the mirror should ask it for a snapshot (a new incarnation)."""
        self._live = (self._live or set()) | {epoch}
        if epoch == self.epoch:
            return False
        self.epoch = epoch
        self.wants_snapshot = True
        self._adopt = True  # its first snapshot replaces the table whatever its counters
        return True

    def apply(self, frame: HologramStates) -> list[HologramState]:
        """Apply one frame; the states that changed (a hologram gone from a
        snapshot, or removed, comes back with ``removed=True``)."""
        if frame.epoch < self.epoch:
            self.stale += 1
            return []
        live = self._live
        if live is not None and frame.epoch > self.epoch and frame.epoch not in live:
            raise ValidationError(
                "epoch", f"a live coordinator's ({sorted(live)})", frame.epoch, cause="not_coordinator"
            )
        changed: list[HologramState] = []
        new_epoch = frame.epoch > self.epoch or (self._adopt and frame.snapshot)
        if not new_epoch and live is not None:
            limit = self._max + MAX_STEP
            for i, st in enumerate(frame.states):
                if st.version > limit:
                    raise ValidationError(
                        f"states[{i}].version",
                        f"at most {limit} (this coordinator's so far)",
                        st.version,
                        cause="version_jump",
                    )
        if new_epoch:
            self.epoch = frame.epoch
            self._max = 0
            self.wants_snapshot = not frame.snapshot
        if frame.snapshot:
            self.snapshots += 1
            self.wants_snapshot = self._adopt = False
            present = {s.hologram_id for s in frame.states}
            for hid in [h for h in self.states if h not in present]:
                changed.append(replace(self.states.pop(hid), removed=True))
        states = self.states
        for s in frame.states:
            old = states.get(s.hologram_id)
            if old is not None and not new_epoch and s.version <= old.version:
                continue
            if s.removed:
                states.pop(s.hologram_id, None)
            else:
                states[s.hologram_id] = s
            self._max = max(self._max, s.version)
            changed.append(s)
        return changed
