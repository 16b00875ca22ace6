"""The robot's decisions, one per test, as a script: the views the brain is
given, in order, and the intents each step must return (no bus, no node).

The room is an empty 6 m square, the table at (0, 2); the robot r1 starts at
the origin; the human h1 sees every hologram (a fresh VPT)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from sarw_edge.geometry import matrix_from_yaw
from sarw_edge.holograms.sphere import Sphere
from sarw_edge.manipulation import CarryState, ClaimStatus, ClaimView
from sarw_edge.planning import OccupancyGrid, TaskPriority
from sarw_edge.protocol.frames import GoalState, GoalStatus, Header, HologramState, Pose, VptObject
from sarw_edge.robot import (
    Claim,
    Count,
    Delivery,
    Intent,
    MoveHologram,
    Offer,
    Phase,
    Release,
    RobotAgentParams,
    RobotBrain,
    SendPath,
    Stop,
    View,
    Withdraw,
)
from sarw_edge.workspace.game import DropZone, Game, HologramSpec

GAME = Game(
    "test",
    DropZone((0.0, 2.0), (1.0, 0.6), height=0.75),
    [HologramSpec("apple", "apple", (2.0, -2.0, 0.0)), HologramSpec("cup", "cup", (-2.0, -2.0, 0.0))],
)
GRID = OccupancyGrid.empty((-3.0, -3.0, 3.0, 3.0), 0.1)
#: the robot's own parameters: the table, the paper text's rule, no stop, no turn, no dwell
TABLE_RUN = RobotAgentParams(robot_id="r1", delivery=Delivery.TABLE, rule=TaskPriority.OCCLUDED_THEN_COST)
HANDOVER = replace(TABLE_RUN, delivery=Delivery.HANDOVER)
#: a hologram's position in front of the robot, reachable from the origin (the interaction rule)
NEAR = (0.3, 0.0)


def holo(hid: str, x: float, y: float, z: float = 0.0, owner: str = "") -> HologramState:
    return HologramState(hid, "m", Pose((x, y, z), (0.0, 0.0, 0.0, 1.0)), owner)


def at(x: float, y: float, yaw: float = 0.0) -> np.ndarray[Any, np.dtype[np.float64]]:
    return matrix_from_yaw(yaw, (x, y, 0.0))


def seen(t: float, costs: dict[str, float]) -> dict[str, tuple[float, list[VptObject]]]:
    """h1's VPT at ``t``: every hologram of ``costs`` in view, not occluded."""
    return {"h1": (t, [VptObject(h, 0.1, 0.1, c, 1.0, False, True, 2.0) for h, c in costs.items()])}


def view(t: float, **kw: Any) -> View:
    """The view at ``t``: apple at (2, -2) and cup at (-2.5, -2.5), both free,
    seen by h1 standing at (-1, 1), the robot at the origin; ``kw`` replaces any field."""
    base: dict[str, Any] = {
        "pose": at(0.0, 0.0),
        "grid": GRID,
        "holograms": {"apple": holo("apple", 2.0, -2.0), "cup": holo("cup", -2.5, -2.5)},
        "spheres": {"m": Sphere((0.0, 0.0, 0.05), 0.05)},
        "robots": {"r1": (0.0, 0.0)},
        "humans": {"h1": (-1.0, 1.0)},
        "vpt": seen(t, {"apple": 0.9, "cup": 0.2}),
    }
    return View(**{**base, **kw})


def news(t: float, *items: ClaimView | GoalStatus, **kw: Any) -> View:
    return replace(view(t, **kw), news=items, tick=False)


def stalled(goal_id: str) -> GoalStatus:
    return GoalStatus(Header(), "r1", goal_id, GoalState.STALLED)


@dataclass(frozen=True)
class Like:
    """An intent of ``kind`` whose named fields are these (the others any)."""

    kind: type
    fields: dict[str, Any]

    def matches(self, i: Intent) -> bool:
        return isinstance(i, self.kind) and all(getattr(i, k) == v for k, v in self.fields.items())


def like(kind: type, **fields: Any) -> Like:
    return Like(kind, fields)


Script = list[tuple[float, View, list[Intent | Like]]]


def play(brain: RobotBrain, script: Script) -> list[list[Intent]]:
    """Step ``brain`` through ``script``; each step's intents must be the expected ones."""
    out = []
    for t, v, want in script:
        got = brain.step(t, v)
        ok = len(got) == len(want) and all(
            w.matches(g) if isinstance(w, Like) else w == g for g, w in zip(got, want, strict=True)
        )
        assert ok, f"t={t}: expected {want}, got {got}"
        out.append(got)
    return out


def phase(brain: RobotBrain) -> Phase:
    return brain.phase


def path_end(i: Intent) -> tuple[float, float]:
    assert isinstance(i, SendPath)
    return i.path[-1][0], i.path[-1][1]


# --------------------------------------------------------------------------- the decisions


def test_plan_a_path_to_the_costliest_hologram_in_view() -> None:
    brain = RobotBrain(replace(TABLE_RUN, plan_delay_s=0.4), GAME)
    (steps,) = play(brain, [(0.0, view(0.0), [like(SendPath, goal_id="apple", delay_s=0.4)])])
    # to a spot from which the interaction rule fires: within reach of the apple
    assert math.dist(path_end(steps[0]), (2.0, -2.0)) < 0.45
    assert phase(brain) is Phase.GOTO and brain.decisions == [(0.0, "target", "apple")]
    # the same goal, before ``replan_s``: no new path; after it: planned again
    play(brain, [(1.0, view(1.0), []), (3.5, view(3.5), [like(SendPath, goal_id="apple")])])


def test_nothing_to_do_without_a_fresh_vpt_or_before_the_game_starts() -> None:
    brain = RobotBrain(TABLE_RUN, GAME)
    play(
        brain,
        [
            (0.0, view(0.0, started=False), []),
            (10.0, view(10.0, vpt=seen(0.0, {"apple": 0.9})), []),  # 10 s old
            (10.2, view(10.2, pose=None), []),
        ],
    )
    assert phase(brain) is Phase.IDLE


def test_claim_when_the_interaction_rule_fires() -> None:
    brain = RobotBrain(TABLE_RUN, GAME)
    table = {"apple": holo("apple", *NEAR)}
    play(brain, [(0.0, view(0.0, holograms=table), [Stop("apple"), Claim("apple"), Count("claims")])])
    assert phase(brain) is Phase.CLAIMING and brain.carry.hologram_id == "apple"


def test_claim_after_turning_to_it_and_the_pick_dwell() -> None:
    brain = RobotBrain(replace(TABLE_RUN, yaw_tolerance=0.2, pick_dwell_s=1.0), GAME)
    table = {"apple": holo("apple", *NEAR)}
    facing_away = at(0.0, 0.0, math.pi / 2)
    (turn,), *_ = play(
        brain,
        [
            (0.0, view(0.0, holograms=table, pose=facing_away), [like(Stop, goal_id="")]),  # turn to it
            (0.2, view(0.2, holograms=table), [Stop()]),  # facing it: stop, the dwell starts
            (0.6, view(0.6, holograms=table, speed=(0.1, 0.0)), []),  # still braking: the dwell starts again
            (1.0, view(1.0, holograms=table), []),
            (1.6, view(1.6, holograms=table), [Claim("apple"), Count("claims")]),
        ],
    )
    assert isinstance(turn, Stop) and math.isclose(turn.angular, -math.pi)  # toward it, as fast as the base may
    assert brain.decisions == [(0.0, "target", "apple")] and phase(brain) is Phase.CLAIMING


def test_carry_a_granted_hologram_to_the_table_and_release_it_there() -> None:
    brain = RobotBrain(TABLE_RUN, GAME)
    table = {"apple": holo("apple", *NEAR), "cup": holo("cup", -2.5, -2.5)}
    play(brain, [(0.0, view(0.0, holograms=table), [Stop("apple"), Claim("apple"), Count("claims")])])
    (steps,) = play(
        brain, [(0.1, news(0.1, ClaimView("apple", ClaimStatus.GRANTED), holograms=table), [like(SendPath)])]
    )
    assert phase(brain) is Phase.CARRY
    by_table = path_end(steps[0])
    assert math.dist(by_table, (0.0, 2.0)) < 1.0
    # on its way: the hologram follows the robot (at most ``move_hz``)
    play(
        brain,
        [
            (0.2, view(0.2, holograms=table), [like(MoveHologram, hologram_id="apple")]),
            (0.25, view(0.25, holograms=table), []),
        ],
    )
    # there: put it down on a free slot of the table, release it
    (there,) = play(
        brain,
        [
            (
                5.0,
                view(5.0, holograms=table, pose=at(*by_table)),
                [like(MoveHologram), Stop(), like(Release, hologram_id="apple")],
            )
        ],
    )
    rel = there[2]
    assert isinstance(rel, Release) and rel.pose is not None and GAME.drop_zone.contains(rel.pose.position)
    assert phase(brain) is Phase.RELEASING
    play(brain, [(5.1, news(5.1, ClaimView("apple", ClaimStatus.RELEASED)), [Count("delivered")])])
    assert phase(brain) is Phase.IDLE and brain.carry.state is CarryState.IDLE
    assert [k for _, k, _ in brain.decisions] == ["target", "carry", "released"]


def test_offer_to_the_nearest_human_who_takes_it() -> None:
    brain = RobotBrain(HANDOVER, GAME)
    table = {"apple": holo("apple", *NEAR)}
    humans = {"h1": (-2.0, 2.0), "h2": (0.5, 0.8)}
    play(brain, [(0.0, view(0.0, holograms=table), [Stop("apple"), Claim("apple"), Count("claims")])])
    play(brain, [(0.1, news(0.1, ClaimView("apple", ClaimStatus.GRANTED), humans=humans), [like(SendPath)])])
    assert phase(brain) is Phase.DELIVER and brain.recipient == "h2"
    # within ``handover_range_m`` of h2: stop, offer
    play(
        brain,
        [(0.2, view(0.2, humans=humans), [like(MoveHologram), Stop(), Offer("apple", "h2"), Count("offers")])],
    )
    assert phase(brain) is Phase.OFFERING
    play(brain, [(3.0, news(3.0, ClaimView("apple", ClaimStatus.TRANSFERRED)), [Count("handed_over")])])
    assert phase(brain) is Phase.IDLE and brain.carry.state is CarryState.IDLE


def test_an_offer_not_taken_is_withdrawn_and_the_hologram_goes_to_the_table() -> None:
    brain = RobotBrain(replace(HANDOVER, handover_timeout_s=10.0), GAME)
    table = {"apple": holo("apple", *NEAR)}
    humans = {"h2": (0.5, 0.8)}
    play(brain, [(0.0, view(0.0, holograms=table), [Stop("apple"), Claim("apple"), Count("claims")])])
    play(brain, [(0.1, news(0.1, ClaimView("apple", ClaimStatus.GRANTED), humans=humans), [like(SendPath)])])
    play(
        brain,
        [
            (0.2, view(0.2, humans=humans), [like(MoveHologram), Stop(), Offer("apple", "h2"), Count("offers")]),
            (10.2, view(10.2, humans=humans), [like(MoveHologram)]),  # the offer still stands
        ],
    )
    (steps,) = play(
        brain,
        [
            (
                10.4,
                view(10.4, humans=humans),
                [like(MoveHologram), Withdraw("apple"), Count("handovers_timed_out"), like(SendPath)],
            )
        ],
    )
    assert phase(brain) is Phase.CARRY and math.dist(path_end(steps[-1]), (0.0, 2.0)) < 1.0
    assert [k for _, k, _ in brain.decisions] == ["target", "carry", "offer", "offer_withdrawn"]


def test_adopt_an_orphan_through_the_claim_and_let_go_of_one_on_the_table() -> None:
    """A new incarnation (a restart mid-game) that the coordinator names the
    holder of two holograms: it lets go of the one on the table, claims the
    other again as any claim, and carries it on once granted."""
    brain = RobotBrain(TABLE_RUN, GAME)
    table = {"apple": holo("apple", 0.3, 0.0, 0.5, owner="r1"), "cup": holo("cup", 0.0, 2.0, 0.75, owner="r1")}
    script: Script = [
        (
            0.0,
            view(0.0, holograms=table, orphans=("cup", "apple")),
            [Release("cup"), Claim("apple"), Count("holds_adopted")],
        ),
        (0.1, view(0.1, holograms=table, orphans=()), []),  # waiting for the answer
        (0.2, news(0.2, ClaimView("apple", ClaimStatus.GRANTED), holograms=table), [like(SendPath, goal_id="apple")]),
    ]
    play(brain, script)
    assert phase(brain) is Phase.CARRY and brain.carry.state is CarryState.CARRYING
    assert [k for _, k, _ in brain.decisions] == ["adopt", "carry"]


def test_a_robot_that_rejoins_waits_for_the_game_then_plays() -> None:
    brain = RobotBrain(TABLE_RUN, GAME)
    play(
        brain,
        [
            (0.0, view(0.0, started=False, orphans=("apple",)), []),
            (0.2, view(0.2), [like(SendPath, goal_id="apple")]),
        ],
    )


def test_a_stall_replans_at_once_and_a_second_leaves_the_target_a_while() -> None:
    brain = RobotBrain(TABLE_RUN, GAME)
    play(
        brain,
        [
            (0.0, view(0.0), [like(SendPath, goal_id="apple")]),
            (0.2, news(0.2, stalled("apple")), [Count("goals_stalled")]),
            (0.4, view(0.4), [like(SendPath, goal_id="apple")]),  # at once, not after replan_s
            (0.6, news(0.6, stalled("apple")), [Count("goals_stalled"), Stop()]),
            (0.8, view(0.8), [like(SendPath, goal_id="cup")]),  # the apple is left alone for backoff_s
        ],
    )
    assert brain.refused == {"apple": 0.6}
    assert brain.decisions == [(0.0, "target", "apple"), (0.8, "target", "cup")]


def test_a_refused_claim_backs_off_from_the_hologram() -> None:
    brain = RobotBrain(TABLE_RUN, GAME)
    table = {"apple": holo("apple", *NEAR)}
    later = TABLE_RUN.backoff_s + 0.5
    play(
        brain,
        [
            (0.0, view(0.0, holograms=table), [Stop("apple"), Claim("apple"), Count("claims")]),
            (0.1, news(0.1, ClaimView("apple", ClaimStatus.REFUSED, "h1", "held")), [Count("claims_refused")]),
            (0.2, view(0.2, holograms=table), []),  # within ``backoff_s``: not a candidate
            (later, view(later, holograms=table), [Stop("apple"), Claim("apple"), Count("claims")]),
        ],
    )
    assert phase(brain) is Phase.CLAIMING


def test_news_of_another_hologram_leaves_the_one_in_hand() -> None:
    brain = RobotBrain(TABLE_RUN, GAME)
    table = {"apple": holo("apple", *NEAR), "cup": holo("cup", -2.5, -2.5)}
    play(brain, [(0.0, view(0.0, holograms=table), [Stop("apple"), Claim("apple"), Count("claims")])])
    play(brain, [(0.1, news(0.1, ClaimView("apple", ClaimStatus.GRANTED)), [like(SendPath)])])
    play(
        brain,
        [
            (0.2, news(0.2, ClaimView("cup", ClaimStatus.REFUSED, "h1", "timeout")), [Count("claims_refused")]),
            (0.3, news(0.3, ClaimView("cup", ClaimStatus.LOST)), []),
        ],
    )
    assert phase(brain) is Phase.CARRY and brain.carry.hologram_id == "apple"


def test_paths_keep_clear_of_the_bodies() -> None:
    """A human standing between the robot and the hologram: the path goes round them."""
    human = (1.0, 0.0)
    table = {"apple": holo("apple", 2.5, 0.0)}
    for avoid, clear in ((True, True), (False, False)):
        brain = RobotBrain(replace(TABLE_RUN, avoid_bodies=avoid), GAME)
        (steps,) = play(brain, [(0.0, view(0.0, holograms=table, humans={"h1": human}), [like(SendPath)])])
        p = steps[0]
        assert isinstance(p, SendPath)
        pts = np.array([(0.0, 0.0)] + [(x, y) for x, y, _ in p.path])
        along = np.concatenate([np.linspace(a, b, 20) for a, b in itertools.pairwise(pts)])
        nearest = float(np.min(np.hypot(along[:, 0] - human[0], along[:, 1] - human[1])))
        assert (nearest >= TABLE_RUN.human_radius + TABLE_RUN.robot_radius) is clear, nearest
