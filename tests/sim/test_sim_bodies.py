"""Bodies on the floor: how far an agent may go before it is too close to another."""

from __future__ import annotations

import math

import numpy as np

from sarw_edge.sim.bodies import Body, free_run, nearest_gap
from sarw_edge.sim.human import HumanAgent, Mode, _Task
from sarw_edge.sim.traits import HumanTraits
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.world import World


def test_a_body_ahead_stops_the_run_at_its_clearance() -> None:
    b = Body("r1", 2.0, 0.0, 0.5)
    assert free_run(0.0, 0.0, 0.0, [b]) == 1.5
    assert free_run(0.0, 0.0, math.pi, [b]) == math.inf  # moving away
    assert free_run(0.0, 0.6, 0.0, [b]) == math.inf  # passing beside it, farther than the clearance
    assert free_run(1.8, 0.0, 0.0, [b]) == 0.0  # already too close, and heading at it
    assert nearest_gap(0.0, 0.0, [b]) == 1.5


def test_a_human_inside_a_parked_robots_clearance_steps_out_and_walks_on() -> None:
    world = World.build(load_scenario("paper-1h1r"))
    # where a game of the sweep stuck: the robot parked by the human after a hand-over
    human = HumanAgent("h1", world, HumanTraits(), (0.015, -0.778), 0.0, np.random.default_rng(0))
    goal = (-1.3, 1.6)
    human.task = _Task(Mode.SEARCH, target=np.array([*goal, 0.0]), path=[goal], place=0)
    # a robot parked by the human, between it and where it goes
    robot = Body("r1", 0.241, -0.247, 0.25 + 0.177 + 0.15)
    human.bodies = [robot]
    for k in range(150):
        human.step(0.2 * k, {})
        s = human.state
        assert math.hypot(s.x - robot.x, s.y - robot.y) >= 0.25 + 0.177  # never into the robot's body
        if math.dist((s.x, s.y), goal) < 0.05:
            break
    assert math.dist((human.state.x, human.state.y), goal) < 0.05
