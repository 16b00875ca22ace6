"""``--robot-model ideal`` is the study as it was before the robot got its
measured traits: the same seed gives the same results.json."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from sarw_edge.apps.study.study import StudyConfig, run_study

GOLDEN = Path(__file__).parent / "golden" / "study_ideal_seed7_trials2.json"


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


def test_the_ideal_model_reproduces_the_golden_results_for_seed_7() -> None:
    golden = json.loads(GOLDEN.read_text())
    got = run_study(StudyConfig(trials=golden["trials_per_group"], seed=7, robot_model="ideal"))
    assert got["robot_model"] == "ideal"
    for key, want in golden.items():
        if key == "version":
            continue
        assert _same(got[key], want), f"{key}: expected {want!r}, got {got[key]!r}"
