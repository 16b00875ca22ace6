"""One game under the default (paper) robot model: the robot stays within its
traits, hands a hologram over that the human takes, and no two bodies meet."""

from __future__ import annotations

import itertools
import math

import pytest

from sarw_edge.apps.study.study import Trial, run_game, seed_of
from sarw_edge.workspace.files import load_scenario


@pytest.fixture(scope="module")
def game() -> Trial:
    sc = load_scenario("paper-1h1r")
    # a seed whose game has a hand-over (most have one or two)
    return run_game(sc, "paper-1h1r", seed_of(7, "human_robot", 0), alignment=True, model="paper")


def test_the_game_completes_with_a_hand_over(game: Trial) -> None:
    assert game.reason == "complete"
    assert game.conflicts == 0 and game.foreign_moves == 0
    assert any(e["kind"] == "grant" and str(e.get("detail", "")).startswith("transferred") for e in game.events)


def test_the_robot_never_exceeds_its_traits(game: Trial) -> None:
    tr = game.traits["base-r1"]
    m = game.motion["base-r1"]
    assert len(m) > 100
    eps = 1e-9
    for (t0, x0, y0, _, v0, w0), (t1, x1, y1, _, v1, w1) in itertools.pairwise(m):
        dt = t1 - t0
        if dt <= 0:
            continue
        assert abs(v1) <= tr["max_linear"] + eps
        assert abs(w1) <= tr["max_angular"] + eps
        assert math.hypot(x1 - x0, y1 - y0) <= tr["max_linear"] * dt + 1e-6  # what the trajectory shows
        assert abs(v1 - v0) <= tr["linear_accel"] * dt + 1e-6
        assert abs(w1 - w0) <= tr["angular_accel"] * dt + 1e-6
    # the draw is the navigation stack's, not the base's
    assert 0.3 <= tr["max_linear"] <= 0.5 and tr["linear_accel"] <= 0.6


def test_a_hand_over_completes_only_when_the_human_takes_it(game: Trial) -> None:
    handed = [e for e in game.events if e["kind"] == "grant" and str(e.get("detail", "")).startswith("transferred")]
    assert handed
    for g in handed:
        hid = g["hologram_id"]
        before = [e for e in game.events if e["hologram_id"] == hid and e["t"] <= g["t"] and e is not g]
        offer = [e for e in before if e["kind"] == "offer"]
        # the robot offered it to this human, held it until the human's accept, never let it go between
        assert offer and offer[-1]["agent_id"] == "r1" and offer[-1]["detail"] == g["agent_id"]
        assert not [e for e in before if e["kind"] == "release" and e["t"] >= offer[-1]["t"]]
        grants = [e for e in before if e["kind"] == "grant"]
        assert grants and grants[-1]["agent_id"] == "r1"
        # and the human, who took it, put it on the table
        assert game.collected_by[hid] == g["agent_id"]


def test_humans_and_robots_never_overlap(game: Trial) -> None:
    robot = {round(t, 3): (x, y) for t, x, y, *_ in game.motion["base-r1"]}
    r_h, r_r = game.traits["human-h1"]["body_radius"], game.traits["base-r1"]["radius"]
    checked = 0
    for t, x, y in game.traces["human-h1"]:
        at = robot.get(round(t, 3))
        if at is None:
            continue
        checked += 1
        assert math.hypot(x - at[0], y - at[1]) >= r_h + r_r, f"bodies overlap at t = {t}"
    assert checked > 100
