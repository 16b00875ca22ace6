"""Playing it yourself (``deploy/play.yaml``): a referee that plays game after
game, resetting the table between them, and a simulated robot that sees a
person known only by the head pose their headset reports in ``map`` (a
browser), under the lockstep driver; and the device file itself, checked and
run as real processes."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from sarw_edge.coordinator.mirror import TableMirror
from sarw_edge.geometry import matrix_from_pose_msg, yaw_of_transform
from sarw_edge.geometry.quaternions import quat_from_yaw
from sarw_edge.kinds import node_class
from sarw_edge.manipulation import ClaimLink, ClaimStatus
from sarw_edge.node.base import Node
from sarw_edge.node.game_watch import GameWatch
from sarw_edge.node.hologram_table import HologramTable
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import AgentKind, Frame, GameEvent, HeadPose, HologramStates, Pose, VptObjects
from sarw_edge.workspace.files import load_game
from sarw_testkit.procs import REPO, free_port

SCENARIO = "compact-1h1r"
MOUNT = [0.10, 0.0, 0.50, 0.0, -0.2, 0.0]


class Tap:
    """A probe on the network: every game event, and the table (as a mirror
    sees it) at each game's start."""

    def __init__(self, ls: Lockstep) -> None:
        self.events: list[GameEvent] = []
        self.mirror = TableMirror()
        self.at_start: dict[int, dict[str, tuple[Pose, str]]] = {}
        bus = ls.network.endpoint(ls.workspace, "tap")
        bus.subscribe(keys.pattern(ls.workspace, "holograms.state"), self.on_states, HologramStates)
        bus.subscribe(keys.pattern(ls.workspace, "game.events"), self.on_event, GameEvent)

    def on_states(self, key: str, frame: Frame) -> None:
        assert isinstance(frame, HologramStates)
        self.mirror.apply(frame)

    def on_event(self, key: str, ev: Frame) -> None:
        assert isinstance(ev, GameEvent)
        self.events.append(ev)
        if ev.kind == "start":
            self.at_start[ev.game] = {h: (s.pose, s.owner) for h, s in self.mirror.states.items()}

    def of(self, kind: str) -> list[GameEvent]:
        return [e for e in self.events if e.kind == kind]


def start_poses() -> dict[str, tuple[float, float, float]]:
    return {h.id: tuple(map(float, h.position)) for h in load_game(SCENARIO).holograms}  # type: ignore[misc]


def test_two_games_back_to_back_with_the_table_reset_between() -> None:
    """The first game times out with a hologram still held; the reset frees it
    and puts every hologram back, and the second game completes."""
    ls = Lockstep(workspace="play2", seed=0, health=False)
    try:
        tap = Tap(ls)
        coord = ls.add(node_class("coordinator"), "coordinator", {"game": SCENARIO, "tick_hz": 10.0})
        ls.add(node_class("sim-robot"), "base-r1", {"scenario": SCENARIO, "rate_hz": 10.0, "keypoints_hz": 0.0})
        robot = {"map": SCENARIO, "delivery": "table", "needs_vpt": False, "wait_for_start": True, "move_hz": 5.0}
        ls.add(node_class("robot-agent"), "agent-r1", robot)
        # someone holds the cabbage through the first game, drifting away with it
        holder = ls.add(node_class("claimer"), "hx", {"hologram": "cabbage", "kind": "human", "speed": 0.02})
        referee = ls.add(
            node_class("game-referee"),
            "referee",
            {
                "game": SCENARIO,
                "games": 2,
                "between_s": 2.0,
                "start_delay_s": 1.0,
                "time_limit_s": 40.0,
                "print_progress": False,
                "linger_s": 0.5,
            },
        )
        ls.run_until(until=lambda: referee.finished, t_end=300.0)
        assert referee.finished
        assert (referee.results[0].reason, round(referee.results[0].t)) == ("timeout", 40)
        assert referee.results[1].reason == "complete"
        assert referee.resets == 1 and coord.core.counters["resets"] == 1
        # the holder's lease ended with the reset; the second game began from the start
        assert holder.counters["lost"] == 1.0 and coord.core.counters["reset_releases"] == 1
        starts = start_poses()
        assert tap.at_start[1]["cabbage"][1] == "hx"
        table = tap.at_start[2]
        assert set(table) == set(starts)
        for hid, (pose, owner) in table.items():
            assert owner == "" and np.allclose(pose.position, starts[hid]), (hid, pose, owner)
        # each event names its game; each end who played
        assert [(e.kind, e.game) for e in tap.events if e.kind in ("start", "end")] == [
            ("start", 1),
            ("end", 1),
            ("start", 2),
            ("end", 2),
        ]
        ends = tap.of("end")
        assert [e.detail for e in ends] == ["timeout", "complete"]
        assert all(e.robots == ["r1"] and e.humans == [] for e in ends)
        second = [e for e in tap.of("collected") if e.game == 2]
        assert sorted(e.hologram_id for e in second) == sorted(starts)
        assert {e.agent_id for e in second} == {"r1"}
    finally:
        ls.close()


class Player(Node[Any]):
    """A person at a browser, scripted: their headset's world is ``map`` and
    it reports the head at 10 Hz where they stand, facing the robot's start;
    while the game runs they take a free hologram (claimed as ``p1``, a
    human), carry it onto the table at 1.5 m/s and let go, then rest
    ``REST_S`` before the next."""

    KIND = "test-player"
    HEAD = (0.3, 0.0, 1.6)
    ORDER = ("bottle", "apple", "tomato", "cabbage")
    REST_S = 15.0

    def start(self) -> None:
        self.link = ClaimLink(self, AgentKind.HUMAN, agent_id="p1")
        self.table = HologramTable()
        self.table.attach(self)
        self.game = GameWatch(self)
        self.drop = load_game(SCENARIO).drop_zone
        self.target = ""
        self.rest_until = 0.0
        self.delivered: list[str] = []
        yaw = math.atan2(1.8 - self.HEAD[1], -1.8 - self.HEAD[0])
        self.head = Pose(self.HEAD, tuple(map(float, quat_from_yaw(yaw))))  # type: ignore[arg-type]
        self.tick_hz = 10.0

    def tick(self, now: float) -> None:
        self.link.tick(now)
        self.game.tick(now)
        self.publish(
            self.key("human.head", human_id="p1"),
            HeadPose(self.header("map", stamp=now, stream="head"), "p1", self.head),
        )
        if not self.game.started or self.game.ended or now < self.rest_until:
            return
        if not self.target:
            for hid in self.ORDER:
                s = self.table.states.get(hid)
                if s is not None and not s.owner and not self.drop.contains(np.asarray(s.pose.position)):
                    self.target = hid
                    self.link.claim(hid)
                    return
            return
        status = self.link.status(self.target)
        if status is ClaimStatus.REFUSED:
            self.target = ""
        elif status is ClaimStatus.GRANTED:
            here = np.asarray(self.table.states[self.target].pose.position)
            goal = np.asarray(self.drop.slot(3 - len(self.delivered), 4))
            step = goal - here
            if np.linalg.norm(step) > 0.15:
                pos = here + 0.15 * step / np.linalg.norm(step)
                self.link.move(self.target, Pose((float(pos[0]), float(pos[1]), float(pos[2]))))
            else:
                self.link.release(self.target, Pose((float(goal[0]), float(goal[1]), float(goal[2]))))
                self.delivered.append(self.target)
                self.target = ""
                self.rest_until = now + self.REST_S


def test_a_player_known_only_by_their_head_pose_is_seen_aligned_and_helped() -> None:
    """The robot's simulated camera sees p1 where their headset says their head
    is (``humans_from: [head]``): the alignment aligns p1's world (map itself)
    from those sightings, the VPT worker takes the head in map, the robot agent
    ranks with p1's VPT and collects with them; the referee names who played."""
    ls = Lockstep(workspace="play1", seed=1, health=False)
    try:
        tap = Tap(ls)
        ls.add(node_class("coordinator"), "coordinator", {"game": SCENARIO, "tick_hz": 10.0})
        align = ls.add(node_class("alignment"), "alignment", {"camera_mount": MOUNT})
        ls.add(node_class("vpt-worker"), "vpt", {"objects_hz": 2.0, "regions_hz": 0.0, "samples": 32})
        base = ls.add(
            node_class("sim-robot"),
            "base-r1",
            {
                "scenario": SCENARIO,
                "rate_hz": 10.0,
                "keypoints_hz": 5.0,
                "camera_mount": MOUNT,
                "humans_from": ["head"],
            },
        )
        agent = ls.add(
            node_class("robot-agent"),
            "agent-r1",
            {"map": SCENARIO, "rule": "occluded-then-cost", "delivery": "table", "wait_for_start": True},
        )
        vpt_of: list[str] = []
        probe = ls.network.endpoint("play1", "vpt-tap")
        probe.subscribe(keys.pattern("play1", "human.vpt.objects"), lambda k, f: vpt_of.append(f.human_id), VptObjects)
        player = ls.add(Player, "player")
        referee = ls.add(
            node_class("game-referee"),
            "referee",
            {"game": SCENARIO, "start_delay_s": 1.0, "time_limit_s": 300.0, "print_progress": False},
        )
        ls.run_until(until=lambda: referee.result is not None, t_end=400.0)
        assert referee.result is not None and referee.result.reason == "complete"
        # the robot saw p1 (a sighting is a detection from the head pose in map) ...
        assert base.counters["sightings"] > 10
        # ... the alignment matched them to p1's headset: its world is map itself
        est = align.aligner.alignment("p1")
        assert est is not None
        assert np.linalg.norm(est.T_map_holo[:3, 3]) < 0.1 and abs(yaw_of_transform(est.T_map_holo)) < 0.1
        # ... the VPT worker and the robot agent took p1's view
        assert "p1" in vpt_of and "p1" in agent.views
        assert agent.brain.decisions and player.delivered
        by = {e.hologram_id: e.agent_id for e in tap.of("collected")}
        assert set(by.values()) == {"p1", "r1"} and len(by) == 4
        (end,) = tap.of("end")
        assert end.humans == ["p1"] and end.robots == ["r1"] and end.game == 1
        head = matrix_from_pose_msg(player.head)
        assert np.allclose(head[:3, 3], Player.HEAD)
    finally:
        ls.close()


def test_play_yaml_checks_and_starts_every_node_and_prints_where_to_play(tmp_path: Path) -> None:
    """``sarw-edge check`` takes the shipped file; ``up --for`` on free ports
    starts every node and prints the URL to open."""
    shipped = REPO / "deploy" / "play.yaml"
    exe = [sys.executable, "-m", "sarw_edge"]
    check = subprocess.run([*exe, "check", str(shipped)], capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
    zport, wport = free_port(), free_port()
    text = shipped.read_text().replace("7447", str(zport)).replace("9090", str(wport))
    dev = tmp_path / "play.yaml"
    dev.write_text(text)
    up = subprocess.run([*exe, "up", str(dev), "--for", "20"], capture_output=True, text=True, timeout=90)
    out = up.stdout + up.stderr
    assert up.returncode == 0, out[-3000:]
    ids = re.findall(r"^  - id: ([\w-]+)$", text, re.M)
    assert len(ids) == 7
    for nid in ids:
        assert re.search(rf"\[{nid}\] .* incarnation \w+ running", out), (nid, out[-3000:])
    assert f"open http://127.0.0.1:{wport}/?human=p1&mesh=room to play" in out
    assert "Traceback" not in out
