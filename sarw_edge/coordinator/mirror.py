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
(:mod:`sarw_edge.kinds._hologram_table`), the VPT worker's and the gateway's.
"""

from __future__ import annotations

from dataclasses import replace

from sarw_edge.protocol.frames import HologramState, HologramStates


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

    def coordinator_up(self, epoch: int) -> bool:
        """The coordinator of ``epoch`` is alive (its token appeared). Returns
        whether the mirror should ask it for a snapshot (a new incarnation)."""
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
        changed: list[HologramState] = []
        new_epoch = frame.epoch > self.epoch or (self._adopt and frame.snapshot)
        if new_epoch:
            self.epoch = frame.epoch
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
            changed.append(s)
        return changed
