"""Mirrors of the hologram table take states from the live coordinator only:
a forged state (an epoch no live coordinator holds, a version no coordinator
reaches) is refused, counted, and cannot stick. (The epoch rules themselves:
test_coordinator_epochs.py.)"""

from __future__ import annotations

import pytest

from sarw_edge.coordinator.mirror import MAX_STEP, TableMirror
from sarw_edge.errors import ValidationError
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.kinds.game_referee import GameReferee
from sarw_edge.kinds.gateway import Gateway
from sarw_edge.kinds.vpt_worker import VptWorker
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Header, HologramState, HologramStates, Pose

WS = "m"
MODEL = "ab" * 32
HUGE = 10**15


def states(version: int, epoch: int = 1, x: float = 0.0, snapshot: bool = False) -> HologramStates:
    st = HologramState("h", MODEL, Pose((x, 0.0, 0.0)), version=version)
    return HologramStates(Header(source="dev/coord"), [st], snapshot, epoch=epoch)


def refused(m: TableMirror, frame: HologramStates) -> str:
    with pytest.raises(ValidationError) as info:
        m.apply(frame)
    return info.value.cause


def test_only_a_live_epoch_and_plausible_versions() -> None:
    m = TableMirror()
    m.coordinator_up(1)
    assert m.apply(states(1, snapshot=True)) and m.apply(states(2, x=1.0))
    # an epoch nobody's token holds: refused, however its frame is made
    assert refused(m, states(1, epoch=HUGE, snapshot=True)) == "not_coordinator"
    assert refused(m, states(3, epoch=2)) == "not_coordinator"
    # the live epoch, a version no coordinator reaches: refused
    assert refused(m, states(HUGE)) == "version_jump"
    assert m.states["h"].version == 2 and m.epoch == 1
    assert m.apply(states(2 + MAX_STEP - 10, x=3.0))  # a big gap, still plausible
    # the coordinator restarts (a new token): its snapshot wins whatever its counters
    m.coordinator_down(1)
    assert m.coordinator_up(2)
    assert m.apply(states(1, epoch=2, x=5.0, snapshot=True))
    assert m.states["h"].version == 1 and m.states["h"].pose.position[0] == 5.0


def test_before_any_coordinator_token_frames_are_taken_as_they_come() -> None:
    m = TableMirror()
    assert m.apply(states(3, epoch=4))
    assert m.epoch == 4


def test_a_forged_state_reaches_no_mirror_of_a_running_workspace() -> None:
    """A probe sends a state at version 10^15 with the live coordinator's own
    epoch (its token is public), and one at a huge epoch: every mirror
    refuses both and counts them; the tables stay the coordinator's."""
    ls = Lockstep(WS, health=False)
    try:
        coord = ls.add(
            CoordinatorNode, "coord", {"holograms": [{"id": "h", "model": "tomato", "position": [1.0, 0.0, 0.0]}]}
        )
        mirrors = [
            ls.add(Gateway, "gw", {"serve": False, "headsets": [{"human_id": "alice"}]}),
            ls.add(GameReferee, "referee", {"game": "compact-1h1r"}),
            ls.add(VptWorker, "vpt", {"objects_hz": 1.0, "regions_hz": 0.1}),
        ]
        ls.run_until(1.0)
        probe = ls.network.endpoint(WS, "probe")
        real = coord.core.state("h")
        assert real is not None
        forged = HologramState("h", real.model_hash, Pose((9.0, 9.0, 9.0)), "mallory", version=HUGE)
        key = keys.key(WS, "holograms.state")
        probe.publish(key, HologramStates(Header(source=coord.source), [forged], False, epoch=coord.epoch))
        probe.publish(key, HologramStates(Header(source=coord.source), [forged], True, epoch=HUGE))
        ls.run_until(3.0)
        for node in mirrors:
            table = (node.router.table if isinstance(node, Gateway) else node.table).states
            assert table["h"].owner == "" and table["h"].pose.position[0] == 1.0, node.node_id
            counts = node.rejections.counts
            assert counts.get("version_jump") == 1 and counts.get("not_coordinator") == 1, (node.node_id, counts)
    finally:
        ls.close()
