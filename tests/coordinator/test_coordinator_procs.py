"""The coordinator across real processes over Zenoh: contention, SIGKILL of the
holder, SIGKILL and restart of the coordinator, late joiners."""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from sarw_edge.bus.zenoh_bus import ZenohBus
from sarw_edge.coordinator.mirror import TableMirror
from sarw_edge.holograms import content_hash
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    Frame,
    Header,
    HologramSpawn,
    HologramState,
    HologramStates,
    ModelBlob,
    NodeHealth,
    OwnershipGrant,
    OwnershipRelease,
    Pose,
    Reply,
)
from sarw_edge.store import ENV_RUN_DIR
from sarw_testkit.procs import (
    free_port,
    kill_all,
    open_test_bus,
    process_log,
    spawn_node,
    stop_process,
    wait_for,
    zenoh_router,
)

WS = "cp"
TIMEOUT = 40.0


@pytest.fixture
def net() -> Iterator[tuple[int, ZenohBus]]:
    port = free_port()
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:
        try:
            yield port, bus
        finally:
            kill_all()


def coordinator(port: int, db: Path, node_id: str = "coord", **kw: Any) -> subprocess.Popen[bytes]:
    params = {
        "db": str(db),
        "holograms": [{"id": "h", "model": "tomato", "position": [1.0, 0.0, 0.0]}],
        "restart_grace_s": 2.0,
        **kw,
    }
    return spawn_node("coordinator", node_id, port, params, workspace=WS)


def snapshot(bus: ZenohBus) -> dict[str, HologramState] | None:
    got = bus.query(keys.key(WS, "coord.snapshot"), None, timeout=2.0)
    for _, f in got:
        if isinstance(f, HologramStates):
            return {s.hologram_id: s for s in f.states}
    return None


class Watch:
    """Ownership events and the latest health of each node, from the test bus."""

    def __init__(self, bus: ZenohBus) -> None:
        self.events: list[Frame] = []
        self.health: dict[str, NodeHealth] = {}
        bus.subscribe(keys.pattern(WS, "coord.ownership"), lambda k, f: self.events.append(f))
        bus.subscribe(keys.pattern(WS, "health"), self._on_health, NodeHealth)

    def _on_health(self, key: str, f: NodeHealth) -> None:
        self.health[f.node_id] = f

    def why(self, *procs: subprocess.Popen[bytes]) -> str:
        """What happened, for a failing assertion."""
        ev = [(type(f).__name__, getattr(f, "agent_id", ""), getattr(f, "reason", "")) for f in self.events]
        counters = {n: h.counters for n, h in self.health.items()}
        logs = "\n".join(process_log(p)[-1500:] for p in procs)
        return f"events={ev}\ncounters={counters}\n{logs}"

    def counter(self, node: str, name: str) -> float:
        h = self.health.get(node)
        return h.counters.get(name, 0.0) if h is not None else -1.0


def test_three_contend_one_carries_and_its_death_frees_it(net: tuple[int, ZenohBus], tmp_path: Path) -> None:
    port, bus = net
    watch = Watch(bus)
    procs = {"coord": coordinator(port, tmp_path / "c.db", claim_window_ms=500.0)}
    try:
        assert wait_for(lambda: snapshot(bus) is not None, TIMEOUT, drain=bus), process_log(procs["coord"])
        # all three claim at one wall-clock instant, well after they are up
        claim_at = time.time() + 6.0
        for agent, kind in [("r1", "robot"), ("r2", "robot"), ("hum", "human")]:
            params = {"hologram": "h", "kind": kind, "claim_at": claim_at}
            procs[agent] = spawn_node("claimer", agent, port, params, workspace=WS)
        agents = ["r1", "r2", "hum"]
        ready = wait_for(lambda: all(a in watch.health for a in agents), 5.0, drain=bus)

        def decided() -> bool:
            return all(watch.counter(a, "granted") + watch.counter(a, "refused") == 1.0 for a in agents)

        assert wait_for(decided, TIMEOUT, drain=bus), watch.why(*procs.values())
        winners = [a for a in agents if watch.counter(a, "granted") == 1.0]
        assert len(winners) == 1
        (owner,) = winners
        if ready:
            # every claim fell in one claim window (500 ms): the rule puts the human first
            assert owner == "hum"
        grants = [f.agent_id for f in watch.events if isinstance(f, OwnershipGrant)]
        assert grants == [owner]
        snap = snapshot(bus)
        assert snap is not None and snap["h"].owner == owner
        x0 = snap["h"].pose.position[0]
        # it is carried: the pose moves
        assert wait_for(
            lambda: (s := snapshot(bus)) is not None and s["h"].pose.position[0] > x0 + 0.02, TIMEOUT, drain=bus
        ), watch.why(*procs.values())

        procs[owner].send_signal(signal.SIGKILL)

        def freed() -> bool:
            return any(isinstance(f, OwnershipRelease) and f.agent_id == owner for f in watch.events)

        assert wait_for(freed, TIMEOUT, drain=bus), watch.why(*procs.values())
        (rel,) = [f for f in watch.events if isinstance(f, OwnershipRelease)]
        assert rel.reason == "lease_ended"
        snap = snapshot(bus)
        assert snap is not None and snap["h"].owner == ""
    finally:
        for p in procs.values():
            stop_process(p)


def test_coordinator_killed_mid_carry_restarts_intact(net: tuple[int, ZenohBus], tmp_path: Path) -> None:
    port, bus = net
    watch = Watch(bus)
    db = tmp_path / "c.db"
    coord = coordinator(port, db)
    claimer = None
    try:
        assert wait_for(lambda: snapshot(bus) is not None, TIMEOUT, drain=bus), process_log(coord)
        # an acknowledged spawn (by an agent, of an already stored model) must survive the kill
        snap = snapshot(bus)
        assert snap is not None
        model_hash = snap["h"].model_hash
        spawn = HologramSpawn(Header(), "g", "tester", model_hash, Pose((3.0, 1.0, 0.0)))
        ((_, ack),) = bus.query(keys.key(WS, "coord.spawn", hologram_id="g", agent_id="tester"), spawn, timeout=5.0)
        assert isinstance(ack, Reply) and ack.ok

        claimer = spawn_node("claimer", "r1", port, {"hologram": "h", "speed": 0.3}, workspace=WS)
        assert wait_for(
            lambda: (s := snapshot(bus)) is not None and s["h"].owner == "r1" and s["h"].pose.position[0] > 1.05,
            TIMEOUT,
            drain=bus,
        ), watch.why(coord, claimer)
        coord.send_signal(signal.SIGKILL)
        coord.wait(10)
        before = snapshot(bus)
        assert before is None  # it is gone

        coord = coordinator(port, db)
        assert wait_for(lambda: snapshot(bus) is not None, TIMEOUT, drain=bus), process_log(coord)
        after = snapshot(bus)
        assert after is not None and set(after) == {"h", "g"}
        assert after["h"].owner == "r1"
        assert after["g"].pose.position == (3.0, 1.0, 0.0)
        # past the restart grace the live holder keeps it, and its moves apply again
        x1 = after["h"].pose.position[0]
        assert wait_for(
            lambda: (s := snapshot(bus)) is not None and s["h"].pose.position[0] > x1 + 0.3, TIMEOUT, drain=bus
        ), watch.why(coord, claimer)
        final = snapshot(bus)
        assert final is not None and final["h"].owner == "r1" and final["h"].version > after["h"].version

        # a late joiner gets the model bytes (stored durably) by hash
        with open_test_bus(port, WS) as late:
            ((_, blob),) = late.query(keys.key(WS, "model", model_hash=model_hash), None, timeout=5.0)
            assert isinstance(blob, ModelBlob) and content_hash(blob.data) == model_hash
    finally:
        stop_process(coord)
        if claimer is not None:
            stop_process(claimer)


def test_a_release_during_an_outage_is_delivered_when_the_coordinator_is_back(
    net: tuple[int, ZenohBus], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The holder puts the hologram down while the
    coordinator is down. The coordinator names no ``db`` (as in the shipped
    simulation files) and journals in its device's run directory, so it comes
    back with its table; the restored lease would then stay with the (alive)
    holder for ever, unless the release is sent again. (A journal file of the
    coordinator's own, ``db``, is the same code: tests/coordinator/test_coordinator_epochs.py.)"""
    port, bus = net
    watch = Watch(bus)
    mirror = TableMirror()
    bus.subscribe(keys.pattern(WS, "holograms.state"), lambda k, f: mirror.apply(f), HologramStates)
    monkeypatch.setenv(ENV_RUN_DIR, str(tmp_path))  # what `sarw-edge up` gives its nodes
    coord_params = {"holograms": [{"id": "h", "model": "tomato", "position": [1.0, 0.0, 0.0]}], "restart_grace_s": 2.0}

    def start() -> subprocess.Popen[bytes]:
        return spawn_node("coordinator", "coord", port, coord_params, workspace=WS, health_hz=5.0)

    coord = start()
    # started together: the claimer asks for the table until the coordinator is there
    claimer = spawn_node("claimer", "r1", port, {"hologram": "h", "release_after_s": 1.5}, workspace=WS, health_hz=5.0)
    try:
        assert wait_for(lambda: watch.counter("r1", "granted") == 1.0, TIMEOUT, drain=bus), watch.why(coord, claimer)
        assert mirror.epoch == 1
        coord.send_signal(signal.SIGKILL)
        coord.wait(10)
        # r1 puts it down meanwhile (1.5 s after its grant): nobody answers
        wait_for(lambda: False, 2.0, drain=bus)
        assert watch.counter("r1", "released") == 0.0
        coord = start()
        assert wait_for(lambda: watch.counter("r1", "released") == 1.0, TIMEOUT, drain=bus), watch.why(coord, claimer)
        snap = snapshot(bus)
        assert snap is not None and snap["h"].owner == ""
        assert wait_for(lambda: mirror.epoch == 2 and mirror.states.get("h") == snap["h"], TIMEOUT, drain=bus)
        assert watch.counter("r1", "released") == 1.0 and watch.health["coord"].counters["epoch"] == 2.0
    finally:
        stop_process(coord)
        stop_process(claimer)
