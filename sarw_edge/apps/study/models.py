"""The robot models the study can run (``--robot-model``), and the node
parameters each gives the robot agent, the simulated base and the simulated
human.

A model combines four assumptions, each one a thing the paper's robot did or
might have done:

* **traits**: ``measured`` (the TurtleBot2 as its navigation stack runs it:
  :func:`sarw_edge.sim.traits.sample_robot_traits`, drawn per trial) or
  ``ideal`` (:data:`sarw_edge.sim.traits.IDEAL_ROBOT`: the base's limits, a
  perfect pose, no planning delay, no dwell);
* **delivery**: ``handover`` (the robot brings the hologram to the human, who
  takes it and puts it on the table) or ``table`` (the robot puts it there);
* **rule**: which holograms it goes for (:mod:`sarw_edge.planning.priority`);
* **bodies**: whether humans and robots keep clear of each other's bodies.

``paper`` is the default: the paper's behaviour with the measured traits.
``ideal`` is an idealised robot (the golden results of
``tests/sim/golden`` come from it). The others each change one assumption of
``paper``, so the report can say what each one is worth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sarw_edge.errors import ConfigError
from sarw_edge.planning.priority import TaskPriority
from sarw_edge.robot import Delivery
from sarw_edge.sim.traits import IDEAL_ROBOT, RobotTraits, sample_robot_traits


@dataclass(frozen=True)
class RobotModel:
    name: str
    traits: str  # "measured" | "ideal"
    delivery: Delivery
    rule: TaskPriority
    bodies: bool
    description: str


MODELS: dict[str, RobotModel] = {
    m.name: m
    for m in (
        RobotModel(
            "paper",
            "measured",
            Delivery.HANDOVER,
            TaskPriority.HARDEST_NEAREST,
            True,
            "the default: measured traits, hand-over to the human, the prototype's rule (nearest of the "
            "hardest class), bodies avoided",
        ),
        RobotModel(
            "ideal",
            "ideal",
            Delivery.TABLE,
            TaskPriority.OCCLUDED_THEN_COST,
            False,
            "an idealised robot: the base's limits, a perfect pose, no delays, the robot puts holograms on the "
            "table itself, every hologram a candidate, bodies pass through each other",
        ),
        RobotModel(
            "paper-table",
            "measured",
            Delivery.TABLE,
            TaskPriority.HARDEST_NEAREST,
            True,
            "paper, but the robot puts the holograms on the table itself (no hand-over)",
        ),
        RobotModel(
            "paper-rule",
            "measured",
            Delivery.HANDOVER,
            TaskPriority.OCCLUDED_THEN_COST,
            True,
            "paper, but with the rule of the paper's text: every hologram, occluded first, then the costliest",
        ),
        RobotModel(
            "paper-ideal-traits",
            "ideal",
            Delivery.HANDOVER,
            TaskPriority.HARDEST_NEAREST,
            True,
            "paper, but with the ideal robot's traits (what the navigation stack's limits and delays cost)",
        ),
    )
}

DEFAULT_MODEL = "paper"


def robot_model(name: str) -> RobotModel:
    try:
        return MODELS[name]
    except KeyError:
        raise ConfigError(f"robot model: expected one of {sorted(MODELS)}, got {name!r}", field="robot_model") from None


def draw_traits(model: RobotModel, seed: int, robot_index: int, max_linear: float = 0.0) -> RobotTraits:
    """The traits of robot ``robot_index`` of a trial (its own stream of the
    trial's seed, so the draws do not disturb the nodes' own). ``max_linear``
    > 0 fixes the speed (the sweep's speed factor)."""
    if model.traits == "ideal":
        t = IDEAL_ROBOT
    else:
        t = sample_robot_traits(np.random.default_rng([seed, 17, robot_index]))
    if max_linear > 0:
        t = RobotTraits(**{**vars(t), "max_linear": max_linear})
    return t


def node_params(model: RobotModel, traits: RobotTraits) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """``(agent, base, human)`` parameters of ``model`` for a robot of ``traits``.
    The ideal model gives only what differs from the nodes' defaults (so its
    games are those of ``tests/sim/golden``)."""
    handover = model.delivery is Delivery.HANDOVER
    agent: dict[str, Any] = {
        "rule": model.rule.value,
        "delivery": model.delivery.value,
        "avoid_bodies": model.bodies,
        "needs_vpt": model.name != "ideal",
    }
    base: dict[str, Any] = {"avoid_bodies": model.bodies}
    human: dict[str, Any] = {"accept_offers": handover, "avoid_bodies": model.bodies}
    if traits != IDEAL_ROBOT:
        agent.update(
            replan_s=traits.replan_s,
            plan_delay_s=traits.plan_delay_s,
            yaw_tolerance=traits.yaw_tolerance,
            pick_dwell_s=traits.pick_dwell_s,
            drop_dwell_s=traits.drop_dwell_s,
            robot_radius=traits.radius,
            # modelling choice: the goal tolerance plus a margin for the pose's error
            arrive_m=traits.goal_tolerance + 0.1,
        )
        base.update(
            max_linear=traits.max_linear,
            max_angular_deg=math.degrees(traits.max_angular),
            linear_accel=traits.linear_accel,
            angular_accel=traits.angular_accel,
            goal_tolerance=traits.goal_tolerance,
            loc_error_m=traits.loc_error_m,
            loc_yaw_deg=math.degrees(traits.loc_yaw),
            loc_tau_s=traits.loc_tau_s,
            radius=traits.radius,
        )
    return agent, base, human
