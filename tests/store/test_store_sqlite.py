"""The SQLite journal: what a coordinator step commits is there after a SIGKILL."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from sarw_edge.coordinator import (
    Claim,
    Coordinator,
    CoordinatorConfig,
    ModelAdded,
    Move,
    Spawn,
    Tick,
    TokenSeen,
)
from sarw_edge.errors import ConfigError
from sarw_edge.protocol.frames import AgentKind, Pose
from sarw_edge.store import Store

MODEL = "cd" * 32
TOKEN = "sarw/t/live/dev/r1/i1"


def test_round_trip_rows_versions_models(tmp_path: Path) -> None:
    db = tmp_path / "c.db"
    store = Store(db)
    core = Coordinator(CoordinatorConfig(claim_window_s=0.0, version_block=4))
    store.put_model(MODEL, "glb", b"bytes", "box")
    for ev in [ModelAdded(MODEL), TokenSeen(TOKEN)]:
        store.write(core.handle(ev, 0.0))
    for i in range(6):
        store.write(core.handle(Spawn(f"h{i}", "sys", MODEL, Pose((float(i), 0.0, 0.0))), 0.0))
    store.write(core.handle(Claim("h1", "r1", AgentKind.ROBOT, TOKEN), 0.0))
    store.write(core.handle(Move("h1", "r1", Pose((9.0, 1.0, 0.5))), 0.01))
    store.write(core.handle(Tick(), 0.2))
    store.close()

    again = Store(db)
    j = again.load()
    assert j.models == [MODEL]
    assert j.reserved >= core.version
    by_id = {r.hologram_id: r for r in j.rows}
    assert set(by_id) == {f"h{i}" for i in range(6)}
    assert by_id["h1"].owner == "r1" and by_id["h1"].owner_kind is AgentKind.ROBOT and by_id["h1"].token == TOKEN
    assert by_id["h1"].pose.position == (9.0, 1.0, 0.5)
    assert {r.hologram_id: r for r in core.rows()} == by_id
    m = again.model(MODEL)
    assert m is not None and m.data == b"bytes" and m.name == "box"
    assert again.model("ee" * 32) is None
    again.close()


def test_commit_survives_sigkill(tmp_path: Path) -> None:
    db = tmp_path / "k.db"
    script = textwrap.dedent(
        f"""
        import os, signal
        from sarw_edge.coordinator import Coordinator, CoordinatorConfig, ModelAdded, Spawn
        from sarw_edge.protocol.frames import Pose
        from sarw_edge.store import Store
        s = Store({str(db)!r})
        c = Coordinator(CoordinatorConfig())
        c.handle(ModelAdded({MODEL!r}), 0.0)
        for i in range(50):
            s.write(c.handle(Spawn(f"h{{i}}", "a", {MODEL!r}, Pose()), 0.0))
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], cwd=Path(__file__).resolve().parents[2], timeout=60)
    assert proc.returncode == -9
    j = Store(db).load()
    assert len(j.rows) == 50 and j.reserved >= 50


def test_bad_synchronous_names_the_field(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="synchronous"):
        Store(tmp_path / "x.db", synchronous="sometimes")
