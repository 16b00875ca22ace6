"""Versions never go backwards across coordinator incarnations:
the journaled epoch, the mirrors' rules, the journal by default, the preload."""

from __future__ import annotations

from pathlib import Path

import pytest

from sarw_edge.coordinator.mirror import TableMirror
from sarw_edge.errors import ConfigError
from sarw_edge.kinds.claimer import Claimer
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.node import Lockstep, Node, NoParams
from sarw_edge.node.hologram_table import HologramTable
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Header, HologramRemove, HologramState, HologramStates, Pose, Reply
from sarw_edge.store import ENV_RUN_DIR, journal_path
from tests.coordinator.test_coordinator_node import WS, coordinator_params


def _st(hid: str, version: int, x: float = 0.0, owner: str = "") -> HologramState:
    return HologramState(hid, "m", Pose((x, 0.0, 0.0)), owner, owner, version)


def _frame(epoch: int, *states: HologramState, snapshot: bool = False) -> HologramStates:
    return HologramStates(Header(), list(states), snapshot=snapshot, epoch=epoch)


def test_the_mirror_orders_by_epoch_then_version() -> None:
    m = TableMirror()
    m.apply(_frame(1, _st("a", 10, 1.0), _st("b", 11), snapshot=True))
    assert m.apply(_frame(1, _st("a", 9, 9.0))) == []  # older in the same epoch
    assert m.apply(_frame(0, _st("a", 99, 9.0))) == [] and m.stale == 1  # a dead incarnation's frame
    # a new incarnation's snapshot replaces the table whatever its counters
    changed = m.apply(_frame(2, _st("a", 3, 2.0), snapshot=True))
    assert m.states["a"].pose.position[0] == 2.0 and m.epoch == 2
    assert "b" not in m.states and any(s.hologram_id == "b" and s.removed for s in changed)
    # a change from a newer epoch is taken, and the mirror wants that epoch's snapshot
    m.apply(_frame(3, _st("a", 1, 3.0)))
    assert m.states["a"].pose.position[0] == 3.0 and m.wants_snapshot
    # a coordinator whose journal was lost starts again at epoch 1: its token makes it current
    assert m.coordinator_up(1) and m.epoch == 1
    m.apply(_frame(1, _st("a", 1, 4.0), snapshot=True))
    assert m.states["a"].pose.position[0] == 4.0


class Watcher(Node[NoParams]):
    KIND = "watcher"
    Params = NoParams

    def start(self) -> None:
        self.table = HologramTable()
        self.table.attach(self)


def test_every_start_raises_the_epoch_and_mirrors_adopt_the_new_table(tmp_path: Path) -> None:
    db = str(tmp_path / "coord.db")
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params(db, flush_interval_ms=100.0))
    watcher = ls.add(Watcher, "w")
    ls.add(Claimer, "r1", {"hologram": "h", "carry_hz": 50.0})
    ls.run_until(1.03)
    assert coord.epoch == 1 and watcher.table.epoch == 1
    seen = watcher.table.states["h"]
    ls.kill("coord")  # as SIGKILL: the last moves were never flushed to the journal
    coord2 = ls.add(CoordinatorNode, "coord", coordinator_params(db))
    restored = coord2.core.state("h")
    assert coord2.epoch == 2 and restored is not None
    assert restored.version <= seen.version  # the mirror had newer counters ...
    ls.settle()
    assert watcher.table.epoch == 2
    assert watcher.table.states["h"] == restored  # ... and adopted the new incarnation's table anyway
    ls.run_until(2.0)
    assert watcher.table.states["h"] == coord2.core.state("h")
    assert watcher.table.states["h"].version > seen.version  # versions resume above every one handed out
    ls.close()


def test_a_fresh_journal_takes_the_preload_an_existing_one_wins(tmp_path: Path) -> None:
    db = str(tmp_path / "coord.db")
    ls = Lockstep(WS)
    coord = ls.add(CoordinatorNode, "coord", coordinator_params(db))
    assert coord.core.state("h") is not None
    probe = ls.network.endpoint(WS, "probe")
    got: list[Reply] = []
    probe.request(
        keys.key(WS, "coord.remove", hologram_id="h", agent_id="op"),
        HologramRemove(Header(), "h", "op"),
        lambda rs: got.extend(f for _, f in rs if isinstance(f, Reply)),
    )
    ls.settle()
    assert got and got[0].ok and got[0].epoch == 1
    ls.kill("coord")
    coord2 = ls.add(CoordinatorNode, "coord", coordinator_params(db))
    assert coord2.epoch == 2 and coord2.core.state("h") is None  # the journal wins: removed stays removed
    ls.close()


def test_the_journal_is_never_in_memory_for_a_process(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ConfigError, match="keeps no journal"):
        journal_path(":memory:", "coord")
    assert journal_path("", "coord", simulated=True) == (":memory:", False)
    assert journal_path(str(tmp_path / "c.db"), "coord") == (str(tmp_path / "c.db"), False)
    monkeypatch.setenv(ENV_RUN_DIR, str(tmp_path))
    # under `sarw-edge up`: a file of the device's run, which outlives the node's restarts
    assert journal_path("", "coord") == (str(tmp_path / "coord.journal.sqlite"), False)
    monkeypatch.delenv(ENV_RUN_DIR)
    path, remove = journal_path("", "coord")
    assert remove and Path(path).parent.is_dir() and not Path(path).exists()


def test_a_release_sent_during_an_outage_is_delivered_when_the_coordinator_is_back(tmp_path: Path) -> None:
    db = str(tmp_path / "coord.db")
    ls = Lockstep(WS)
    ls.add(CoordinatorNode, "coord", coordinator_params(db))
    r1 = ls.add(Claimer, "r1", {"hologram": "h", "release_after_s": 1.0})
    ls.run_until(0.8)
    ls.kill("coord")
    ls.run_until(2.0)  # r1 puts it down at about 1.0 s, with nobody to hear it
    assert r1.link.status("h").value == "releasing" and r1.counters["released"] == 0.0
    coord2 = ls.add(CoordinatorNode, "coord", coordinator_params(db))
    # its token comes up with it, and r1's release goes out at once
    assert coord2.core.owner("h") == "" and r1.counters["released"] == 1.0
    assert coord2.core.counters.get("releases") == 1 and r1.link.client.counters["releases_undelivered"] == 0
    ls.run_until(6.0)  # past the restart grace: still free, nothing undone
    assert coord2.core.owner("h") == ""
    ls.close()
