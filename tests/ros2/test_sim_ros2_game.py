"""The paper's game with the robot on ROS 2 (deploy/sim-ros2.yaml), live under
`sarw-edge up` in a network namespace of its own, with a ROS 2 peer watching:
every hologram ends on the table, the robot collects some through goals on
Nav2's topic, and the peer sees the robot's goals and the holograms."""

from __future__ import annotations

import re
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from sarw_testkit.procs import REPO, process_log, stop_process
from tests.ros2.netns import netns, netns_available, ros2_available

pytestmark = pytest.mark.skipif(
    not (netns_available() and ros2_available()), reason="needs the ros2 extra and unshare/nsenter"
)


@pytest.fixture(scope="module")
def game() -> Iterator[dict[str, Any]]:
    with netns() as ns:
        tmp = Path(tempfile.mkdtemp(prefix="sarw-simros2-"))
        text = (REPO / "deploy" / "sim-ros2.yaml").read_text()
        text = text.replace('ROS_DOMAIN_ID: "42"', f'ROS_DOMAIN_ID: "{ns.domain}"')  # a domain of this test's own
        dev = tmp / "sim-ros2.yaml"
        dev.write_text(text)
        peer = ns.peer(str(tmp / "peer.jsonl"), "--record", "goal_pose:PoseStamped", "sarw/holograms:MarkerArray")
        up = ns.spawn([sys.executable, "-m", "sarw_edge", "up", str(dev)], "sim-ros2")
        try:
            up.wait(240)
        finally:
            code = stop_process(up)
            peer.stop()
        yield {"code": code, "log": process_log(up), "peer": peer}


def test_the_game_completes_with_every_hologram_on_the_table(game: dict[str, Any]) -> None:
    log = game["log"]
    assert game["code"] == 0, log[-4000:]
    m = re.search(r"(\d)/6 collected, complete", log)
    assert m and m.group(1) == "6", log[-4000:]
    by_robot = re.search(r"r1: (\d) hologram", log)
    assert by_robot and int(by_robot.group(1)) >= 1, log[-3000:]


def test_a_ros2_peer_sees_the_robots_goals(game: dict[str, Any]) -> None:
    goals = game["peer"].lines("goal_pose")
    assert len(goals) >= 3, game["peer"].log()[-2000:]
    assert all(g["frame"] == "map" for g in goals)
    assert all(-4.5 < g["x"] < 4.5 and -4.5 < g["y"] < 4.5 for g in goals)  # inside the paper's room


def test_a_ros2_peer_sees_every_hologram_with_its_owner(game: dict[str, Any]) -> None:
    arrays = game["peer"].lines("sarw/holograms")
    assert arrays, game["peer"].log()[-2000:]
    last = arrays[-1]["markers"]
    meshes = {m["ns"] for m in last if m["type"] == 11}  # TRIANGLE_LIST
    assert meshes == {"bottle", "roman_tomato", "apple", "carrot", "tomato", "cabbage"}, meshes
    assert all(m["points"] > 0 and m["points"] % 3 == 0 and m["frame"] == "map" for m in last if m["type"] == 11)
    texts = [m["text"] for a in arrays for m in a["markers"] if m["type"] == 9]  # TEXT_VIEW_FACING
    assert any("[r1]" in t for t in texts) and any("[h1]" in t for t in texts), texts[-12:]
