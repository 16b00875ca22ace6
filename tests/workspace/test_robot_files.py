"""A robot's device file names its map and its game by file: ``check``
loads them (errors name the file and the field), and ``robot-agent`` and
``game-referee`` play a whole game from them under the lockstep driver."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sarw_edge.apps.study.cli import main as sim_main
from sarw_edge.apps.study.study import run_game
from sarw_edge.cli import main
from sarw_edge.kinds.robot_agent import RobotAgent
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.runtime.device import load_device
from sarw_edge.workspace.files import load_scenario

SCENARIO = "compact-1h1r"


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A robot's folder: its maps (exported from the scenario's room) and its game."""
    root = tmp_path_factory.mktemp("lab")
    assert sim_main(["export", SCENARIO, "--out", str(root / "maps"), "--resolution", "0.1"]) == 0
    return root


def device(root: Path, agent: str, referee: str = "game: maps/compact-1h1r-game.yaml") -> Path:
    path = root / "robot.yaml"
    path.write_text(
        "workspace: lab\ndevice: robot1\nnodes:\n"
        f"  - id: agent\n    kind: robot-agent\n    params: {{robot_id: r1, {agent}}}\n"
        f"  - id: referee\n    kind: game-referee\n    params: {{{referee}}}\n"
    )
    return path


@pytest.mark.parametrize(
    ("map_file", "kind"), [("maps/compact-1h1r.yaml", "map_server"), ("maps/compact-1h1r.ply", "mesh")]
)
def test_robot_agent_plays_from_a_device_files_map_and_game(lab: Path, map_file: str, kind: str) -> None:
    dev = load_device(device(lab, f"map: {map_file}, game: maps/compact-1h1r-game.yaml"))
    agent, referee = dev.nodes
    # the device file's relative names are made absolute against its folder
    assert agent.params["map"] == str(lab / map_file) and Path(agent.params["game"]).is_file()
    assert referee.params["game"] == str(lab / "maps/compact-1h1r-game.yaml")
    sc = load_scenario(SCENARIO)
    tr = run_game(sc, SCENARIO, seed=1, agent_params=agent.params, referee_params=referee.params)
    assert tr.reason == "complete"
    assert sorted(tr.collected_by) == sorted(h.id for h in sc.holograms)
    assert any(e["kind"] == "grant" and e["agent_id"] == "r1" for e in tr.events)  # it fetched (and handed over)
    assert tr.agent_counters["agent-r1"].get(f"map_{kind}") == 1  # it planned on that map
    assert tr.conflicts == 0 and tr.foreign_moves == 0


def test_a_map_server_map_is_the_grid_the_scenario_gives(lab: Path) -> None:
    """The exported map, read back, is cell for cell the grid the agent builds
    from the scenario itself (at the map's resolution)."""
    ls = Lockstep(workspace="t", seed=0, health=False)
    try:
        a = ls.add(RobotAgent, "a", {"map": SCENARIO})
        b = ls.add(RobotAgent, "b", {"map": str(lab / "maps/compact-1h1r.yaml"), "game": SCENARIO})
        assert a.grid is not None and b.grid is not None
        assert a.grid.origin == b.grid.origin and np.array_equal(a.grid.occupied, b.grid.occupied)
        assert a.brain.drop == b.brain.drop and a.brain.n_slots == b.brain.n_slots == 4
    finally:
        ls.close()


@pytest.mark.parametrize(
    ("agent", "field", "message"),
    [
        ("map: maps/none.yaml", "params.map", "none.yaml': no such file"),
        ("map: maps/broken.yaml, game: maps/compact-1h1r-game.yaml", "params.map", "broken.yaml.resolution:"),
        ("map: maps/compact-1h1r.yaml", "params.game", "is not a scenario, so it names no game"),
        ("map: maps/compact-1h1r.yaml, game: maps/none-game.yaml", "params.game", "none-game.yaml': no such file"),
        ("map: maps/bad.pgm", "params.map", "expected a built-in scenario name"),
        ("map: no-such-room", "params.map", "scenario 'no-such-room': no such file"),
        ("map: maps/compact-1h1r.ply, mesh_up: sideways", "params.map", "mesh_up: expected auto, y or z"),
    ],
)
def test_check_names_the_file_and_the_field(
    lab: Path, capsys: pytest.CaptureFixture[str], agent: str, field: str, message: str
) -> None:
    (lab / "maps/broken.yaml").write_text((lab / "maps/compact-1h1r.yaml").read_text().replace("0.1", "-1"))
    (lab / "maps/bad.pgm").write_bytes(b"P5\n")
    path = device(lab, agent)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}:6: nodes[0].{field}: "), err
    assert message in err and "Traceback" not in err, err


def test_check_loads_the_referees_game(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = device(lab, "map: maps/compact-1h1r.yaml, game: maps/compact-1h1r-game.yaml", "game: maps/nope.yaml")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}:9: nodes[1].params.game: "), err
    path = device(lab, "map: maps/compact-1h1r.ply, game: maps/compact-1h1r-game.yaml")
    assert main(["check", str(path)]) == 0
    assert f"map: {lab / 'maps/compact-1h1r.ply'}" in capsys.readouterr().out.replace("'", "")
