"""A short soak: ``tools/bench/soak.py`` (two humans and two robots of
``deploy/sim-team.yaml``, the referee playing game after game with the table
reset between them, cameras and augmentation on, a recorder and a live view,
all under ``sarw-edge up``) measured for half a minute once in play. No node
restarts, every frame a subscriber of the router saw is in the recording,
and no node's resident set grows by more than 50 MB."""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

from sarw_testkit.procs import REPO

SOAK = REPO / "tools" / "bench" / "soak.py"
SECONDS = 36
#: how much a node's resident set may grow over the run (MB)
GROWTH_MB = 50.0


def run_soak(*args: str, timeout: float) -> list[dict[str, Any]]:
    proc = subprocess.run([sys.executable, str(SOAK), *args], cwd=REPO, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]


def test_a_short_soak_loses_nothing_restarts_nothing_and_does_not_grow() -> None:
    lines = run_soak(
        "--seconds",
        str(SECONDS),
        "--warmup-s",
        "5",
        "--window-s",
        "12",
        "--sample-s",
        "2",
        "--split-s",
        "12",
        "--between-s",
        "3",
        "--time-limit-s",
        "20",
        timeout=240,
    )
    by_name: dict[str, list[dict[str, Any]]] = {}
    for line in lines:
        by_name.setdefault(line["name"], []).append(line)
    shown = "\n".join(json.dumps(line) for line in lines)
    print(shown)  # the figures, shown with a failure

    [restarts] = by_name["soak_restarts"]
    assert restarts["report"] and not restarts["device_exited"], shown
    assert restarts["value"] == 0, shown

    [lost] = by_name["soak_frames_lost"]
    assert lost["seen"] > 1000 and lost["files"] >= 2, shown  # frames flowed, split files were read back
    assert lost["value"] == 0, shown

    rss = {line["node"]: line for line in by_name["soak_rss_slope_mb_per_h"]}
    assert {"up", "coordinator", "record", "view", "augment-cloud-r1", "augment-image-r2"} <= set(rss), shown
    for node, line in rss.items():
        assert line["samples"] >= 10, (node, shown)
        assert line["growth_mb"] < GROWTH_MB, (node, shown)

    # the game was played: moves went from the agents to the coordinator's states
    assert any(w["moves"] > 0 for w in by_name["soak_move_p99_ms"]), shown
    [cpu] = by_name["soak_cpu_pct"]
    assert cpu["in_play"] and 0 < cpu["value"] <= 100 and cpu["view_messages"] > 0, shown
