"""One recorded lockstep study shared by the recording tests: one trial per
group of the compact scenario, through ``run_study`` with ``record_dir`` (the
path of ``sarw-edge sim study --record DIR``)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from sarw_edge.apps.study.study import StudyConfig, run_study

SCENARIO = "compact-1h1r"


@dataclass
class Study:
    out: Path
    recordings: Path
    results: dict[str, Any]
    trials: list[dict[str, Any]]

    @property
    def robot_trial(self) -> Path:
        return self.recordings / "human_robot_000.mcap"


@pytest.fixture(scope="session")
def study(tmp_path_factory: pytest.TempPathFactory) -> Study:
    out = tmp_path_factory.mktemp("study")
    cfg = StudyConfig(trials=1, seed=0, scenario=SCENARIO, time_limit_s=240.0, record_dir=out / "mcap")
    results = run_study(cfg, out)
    trials = json.loads((out / "trials.json").read_text())
    return Study(out, out / "mcap", results, trials)
