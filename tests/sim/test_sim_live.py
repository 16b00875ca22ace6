"""The live game over real processes: ``sarw-edge up`` of a device file that
plays the compact scenario ends by itself, exit 0, every hologram collected."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import yaml

from sarw_edge.apps.study.layout import device_file
from sarw_edge.workspace.files import load_scenario
from tests.support.procs import REPO, free_port


def test_sarw_edge_up_plays_a_game_and_stops(tmp_path: Path) -> None:
    sc = load_scenario("compact-1h1r")
    port = free_port()
    dev = device_file(sc, "compact-1h1r", listen=f"tcp/127.0.0.1:{port}", workspace=f"live{port}", time_limit_s=240.0)
    path = tmp_path / "game.yaml"
    path.write_text(yaml.safe_dump(dev, sort_keys=False))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "sarw_edge", "up", str(path)],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        out, _ = proc.communicate(timeout=280)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, out[-3000:]
    assert "game started" in out
    assert "4/4 collected, complete" in out, out[-3000:]
    assert "stopping device" in out
