"""``sarw-edge sim sweep``: the same seed gives the same sweep, in parallel or
not; a sweep resumes from its cache; the scenario variants hide what they say."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sarw_edge.apps.study.cli import main
from sarw_edge.apps.study.sweep import DEFAULT, Cell, SweepConfig, run_sweep
from sarw_edge.sim.eyes import Eyes
from sarw_edge.sim.human import yaw_pitch_matrix
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.generate import MAX_OCCLUDED, scenario_data, variant
from sarw_edge.workspace.scenario import parse_scenario
from sarw_edge.workspace.world import World

TINY = [DEFAULT, Cell(factor="robots", level="0", robots=0)]


def _games(sweep: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    return {k: [{f: v for f, v in r.items() if f != "wall_s"} for r in rs] for k, rs in sweep["records"].items()}


def test_the_same_seed_gives_the_same_sweep_and_a_sweep_resumes(tmp_path: Path) -> None:
    a = SweepConfig(trials=1, seed=3, out=tmp_path / "a", workers=2, time_limit_s=12.0, cells=TINY)
    b = SweepConfig(trials=1, seed=3, out=tmp_path / "b", workers=1, time_limit_s=12.0, cells=TINY)
    first = run_sweep(a)
    assert first["played"] == 2
    assert _games(first) == _games(run_sweep(b))  # two processes or one: the same games
    again = run_sweep(a)
    assert again["played"] == 0 and _games(again) == _games(first)  # all from the cache
    (tmp_path / "a" / "cache" / DEFAULT.key / "0.json").unlink()  # a sweep cut short
    assert run_sweep(a)["played"] == 1


def test_the_cli_refuses_an_unknown_factor(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "--factor", "colour"]) == 2
    assert "error: --factor" in capsys.readouterr().err


@pytest.mark.parametrize("occluded", range(MAX_OCCLUDED + 1))
def test_a_variant_hides_as_many_holograms_as_it_says(occluded: int) -> None:
    sc = variant(load_scenario("paper-1h1r"), humans=3, robots=3, occluded=occluded)
    assert parse_scenario(scenario_data(sc)) == sc  # what the sweep writes is what the nodes read
    assert len(sc.humans) == 3 and len(sc.robots) == 3
    world = World.build(sc)
    h = sc.humans[0]
    sight = Eyes(world).look(
        np.array([h.start[0], h.start[1], 1.6]),
        yaw_pitch_matrix(0.0, 0.0),
        {x.id: world.start_pose(x.id) for x in sc.holograms},
    )
    assert sum(o.occluded for o in sight.objects) == occluded
