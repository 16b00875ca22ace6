"""``--robot-model ideal``, the idealised robot without the measured traits,
is deterministic: the same seed gives the same results.json."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from sarw_edge.apps.study.study import StudyConfig, run_study

GOLDEN = Path(__file__).parent / "golden" / "study_ideal_seed7_trials2.json"


def _same(got: Any, want: Any) -> bool:
    """The same games; statistics equal to the precision results.json keeps
    (the times to the clock's 0.1 s, statistics to 0.01)."""
    if isinstance(want, dict):
        return isinstance(got, dict) and all(k in got and _same(got[k], v) for k, v in want.items())
    if isinstance(want, list):
        return isinstance(got, list) and len(got) == len(want) and all(map(_same, got, want))
    if isinstance(want, float) and isinstance(got, int | float):
        if math.isnan(want):
            return math.isnan(got)
        return abs(got - want) <= 0.01 * max(1.0, abs(want)) * 0.01 + 0.006
    return bool(got == want)


def test_the_ideal_model_reproduces_the_golden_results_for_seed_7() -> None:
    golden = json.loads(GOLDEN.read_text())
    got = run_study(StudyConfig(trials=golden["trials_per_group"], seed=7, robot_model="ideal"))
    assert got["robot_model"] == "ideal"
    for key, want in golden.items():
        if key == "version":
            continue
        assert _same(got[key], want), f"{key}: expected {want!r}, got {got[key]!r}"
