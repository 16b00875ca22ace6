"""The simulated headset over rosbridge (``python -m sarw_edge.sim.rosbridge_headset``)
playing the compact game against real node processes: a zenoh router in this
process, the coordinator, the gateway serving headset h1, and the game's
referee; the headset a process of its own that speaks only rosbridge.

* its world is ``map`` (offset 0, the gateway's headset ``world_frame: map``):
  h1 collects every hologram, the gateway counted its head frames and mesh;
* its world is its own (a non-zero offset no node is told): the test
  publishes the Alignment the alignment node would, and the game completes
  all the same; the gateway's head frames are the true head (the side
  channel's) in the headset's world, and its mesh is the room there.

And the headset's own checks without a gateway: bad input counted and
dropped, the transforms read back into ``map``, a missing roslibpy and a
gateway that is not there.
"""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from sarw_edge import geometry as g
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Alignment, Frame, Header, HeadPose, NodeHealth, SpatialMesh
from sarw_edge.sim.rosbridge_headset import NEEDS_ROSLIBPY, Publish, SimulatedHeadset
from sarw_edge.workspace.files import load_scenario
from sarw_testkit.browser import Workspace, on_table
from sarw_testkit.procs import (
    REPO,
    endpoint,
    free_port,
    kill_all,
    listening,
    open_test_bus,
    process_log,
    spawn,
    spawn_node,
    stop_process,
    zenoh_router,
)

SCENARIO = "compact-1h1r"
#: the human's traits: a quick player of the compact game (about 40 s alone)
SEED = 4
#: a headset world well away from map: 0.7 m, -0.4 m, 5 cm up, turned 25 degrees
OFFSET = (0.7, -0.4, 0.05, 25.0)


@dataclass
class Seen:
    heads: list[tuple[float, HeadPose]] = field(default_factory=list)
    truth: list[tuple[float, HeadPose]] = field(default_factory=list)
    meshes: list[SpatialMesh] = field(default_factory=list)
    health: dict[str, NodeHealth] = field(default_factory=dict)

    def on_head(self, _k: str, f: Frame) -> None:
        if isinstance(f, HeadPose):
            self.heads.append((time.monotonic(), f))

    def on_truth(self, _k: str, f: Frame) -> None:
        if isinstance(f, HeadPose):
            self.truth.append((time.monotonic(), f))

    def on_mesh(self, _k: str, f: Frame) -> None:
        if isinstance(f, SpatialMesh):
            self.meshes.append(f)

    def on_health(self, _k: str, f: Frame) -> None:
        if isinstance(f, NodeHealth):
            self.health[f.node_id] = f


def headset_command(ws_port: int, offset: tuple[float, ...], *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "sarw_edge.sim.rosbridge_headset",
        "--url",
        f"ws://127.0.0.1:{ws_port}",
        "--human",
        "h1",
        "--scenario",
        SCENARIO,
        "--offset",
        *(str(v) for v in offset),
        "--seed",
        str(SEED),
        "--rate-hz",
        "10",
        *extra,
    ]


@dataclass
class Game:
    ws: Workspace
    seen: Seen
    headset: subprocess.Popen[bytes]
    wall_s: float
    result: dict[str, Any]


def _holograms() -> list[dict[str, Any]]:
    return [
        {
            "id": h.id,
            "model": h.model,
            "position": list(h.position),
            "orientation": list(map(float, g.quat_from_yaw(math.radians(h.yaw_deg)))),
        }
        for h in load_scenario(SCENARIO).holograms
    ]


def play(offset: tuple[float, ...], world_frame: str = "", align: bool = False, truth: bool = False) -> Game:
    """One game of h1's rosbridge headset: the coordinator and the gateway come
    up with the headset; the referee starts once the headset's head comes
    through the gateway (so the headset sees the start)."""
    t0 = time.monotonic()
    sc = load_scenario(SCENARIO)
    port, ws_port = free_port(), free_port()
    workspace = f"rh{port}"
    T_map_holo = g.matrix_from_yaw(math.radians(offset[3]), offset[:3])
    with zenoh_router(port, workspace), contextlib.closing(open_test_bus(port, workspace)) as bus:
        procs: list[Any] = []
        ws = Workspace(bus, workspace, "h1", ws_port, sc.drop_zone, {h.id: h.position for h in sc.holograms}, procs)
        seen = Seen()
        bus.subscribe(keys.pattern(workspace, "holograms.state"), ws.on_states)
        bus.subscribe(keys.pattern(workspace, "hologram.state"), ws.on_states)
        bus.subscribe(keys.pattern(workspace, "game.events"), ws.on_event)
        bus.subscribe(keys.pattern(workspace, "human.head"), seen.on_head)
        bus.subscribe(keys.pattern(workspace, "sim.human"), seen.on_truth)
        bus.subscribe(keys.pattern(workspace, "human.mesh"), seen.on_mesh)
        bus.subscribe(keys.pattern(workspace, "health"), seen.on_health)
        headset: subprocess.Popen[bytes] | None = None
        aligned_at = [-math.inf]

        def pump(cond: Any, timeout: float) -> bool:
            """Drain the bus until ``cond()``; meanwhile publish h1's alignment
            every half second, as the alignment node would."""

            def step() -> bool:
                if align and time.monotonic() - aligned_at[0] > 0.5:
                    aligned_at[0] = time.monotonic()
                    bus.publish(
                        keys.key(workspace, "human.alignment", human_id="h1"),
                        Alignment(Header(time.time(), "map"), "h1", g.pose_msg_from_matrix(T_map_holo), 0.95),
                    )
                return bool(cond())

            return ws.wait(step, timeout)

        def logs() -> str:
            return ws.logs() + ("" if headset is None else f"\n--- headset\n{process_log(headset)[-3000:]}")

        try:
            procs.append(
                spawn_node("coordinator", "coordinator", port, {"holograms": _holograms(), "tick_hz": 50.0}, workspace)
            )
            hs: dict[str, Any] = {"human_id": "h1"}
            if world_frame:
                hs["world_frame"] = world_frame
            gw = {"host": "127.0.0.1", "port": ws_port, "headsets": [hs]}
            procs.append(spawn_node("gateway", "gateway", port, gw, workspace))
            extra = ["--truth-connect", endpoint(port), "--workspace", workspace] if truth else []
            # roslibpy tries again until the gateway listens (--connect-timeout-s)
            headset = spawn(headset_command(ws_port, offset, *extra), "headset")
            assert pump(lambda: listening(ws_port) and len(ws.states) == len(sc.holograms), 40), logs()
            assert pump(lambda: len(seen.heads) >= 5, 40), logs()
            procs.append(
                spawn_node(
                    "game-referee",
                    "referee",
                    port,
                    {"game": SCENARIO, "start_delay_s": 0.5, "finish": False, "print_progress": False},
                    workspace,
                )
            )
            assert pump(lambda: headset.poll() is not None, 90), logs()
            wall = time.monotonic() - t0
            assert headset.returncode == 0, logs()
            lines = [json.loads(ln) for ln in process_log(headset).splitlines() if ln.startswith("{")]
            assert len(lines) == 1, logs()
            # the gateway's next health frame counts every head frame of the game
            done = time.time()
            gw_health = seen.health.get
            pump(lambda: (h := gw_health("gateway")) is not None and h.header.stamp > done, 5)
            return Game(ws, seen, headset, wall, lines[0])
        finally:
            if headset is not None:
                stop_process(headset)
            for p in procs:
                stop_process(p)
            kill_all()


def assert_h1_collected_everything(game: Game) -> None:
    ws, res = game.ws, game.result
    ids = sorted(h.id for h in load_scenario(SCENARIO).holograms)
    assert res["human"] == "h1" and res["result"] == "complete", res
    assert res["collected"] == len(ids) and res["holograms"] == ids, res
    assert res["rejected"] == {}, res
    assert all(on_table(ws, hid) for hid in ids), ws.states
    credited = {e.hologram_id: e.agent_id for e in ws.events if e.kind == "collected"}
    assert credited == dict.fromkeys(ids, "h1"), ws.events
    end = [e for e in ws.events if e.kind == "end"]
    assert len(end) == 1 and end[0].detail == "complete" and end[0].humans == ["h1"], end
    gw = game.seen.health["gateway"].counters
    # 10 head frames a second from the headset, each counted by the gateway
    assert gw.get("head_poses", 0.0) >= 8 * res["seconds"], gw
    assert gw.get("meshes", 0.0) >= 1, gw
    assert len(game.seen.meshes) >= 1


def test_the_rosbridge_headset_plays_the_compact_game_in_map() -> None:
    game = play((0.0, 0.0, 0.0, 0.0), world_frame="map")
    assert_h1_collected_everything(game)
    print(f"\nmap world: game {game.result['seconds']:.1f} s, wall {game.wall_s:.1f} s")
    assert game.seen.meshes[-1].header.frame_id == "map"


def test_the_rosbridge_headset_in_its_own_world_plays_through_the_alignment() -> None:
    game = play(OFFSET, align=True, truth=True)
    assert_h1_collected_everything(game)
    print(f"\nown world: game {game.result['seconds']:.1f} s, wall {game.wall_s:.1f} s")
    T_map_holo = g.matrix_from_yaw(math.radians(OFFSET[3]), OFFSET[:3])
    seen = game.seen
    # the head the gateway got is the true head (the side channel's) in the headset's world
    heads = [(t, f) for t, f in seen.heads if f.header.frame_id == "holo/h1"]
    assert len(heads) >= 100 and len(seen.truth) >= 100
    t_heads = np.array([t for t, _ in heads])
    err_aligned, err_raw = [], []
    for t, f in seen.truth[::5]:
        k = int(np.argmin(np.abs(t_heads - t)))
        if abs(t_heads[k] - t) > 0.05:
            continue
        p_holo = np.asarray(heads[k][1].pose.position)
        p_true = np.asarray(f.pose.position)
        err_aligned.append(np.linalg.norm((T_map_holo[:3, :3] @ p_holo + T_map_holo[:3, 3]) - p_true))
        err_raw.append(np.linalg.norm(p_holo - p_true))
    assert len(err_aligned) >= 20
    # within what a walking human covers between two frames taken 50 ms apart
    assert float(np.median(err_aligned)) < 0.1, np.median(err_aligned)
    assert float(np.median(err_raw)) > 0.5, np.median(err_raw)
    # the spatial mesh is the room's surfaces in the headset's world
    mesh = seen.meshes[-1]
    assert mesh.header.frame_id == "holo/h1"
    v = np.asarray(mesh.vertices, dtype=np.float64)
    in_map = v @ T_map_holo[:3, :3].T + T_map_holo[:3, 3]
    room = np.asarray(load_room().vertices)
    assert np.allclose(in_map.min(0), room.min(0), atol=1e-3) and np.allclose(in_map.max(0), room.max(0), atol=1e-3)
    assert not np.allclose(v.min(0), room.min(0), atol=0.1)


def load_room() -> Any:
    from sarw_edge.workspace.world import World

    return World.build(load_scenario(SCENARIO)).room_mesh


# ---------------------------------------------------------------------- the headset alone (pure)


def _tf(child: str, T: np.ndarray[Any, Any]) -> dict[str, Any]:
    p, q = g.pose_from_matrix(T)
    return {
        "transforms": [
            {
                "header": {"frame_id": "holo/h1", "stamp": {"secs": 1, "nsecs": 0}},
                "child_frame_id": child,
                "transform": {
                    "translation": dict(zip("xyz", map(float, p), strict=True)),
                    "rotation": dict(zip("xyzw", map(float, q), strict=True)),
                },
            }
        ]
    }


def test_bad_input_from_the_gateway_is_counted_and_dropped() -> None:
    h = SimulatedHeadset("h1", SCENARIO, OFFSET, SEED)
    T_map = g.matrix_from_yaw(0.3, (1.0, -0.5, 0.8))
    h.on_holograms(_tf("apple", h.T_holo_map @ T_map), 0.0)
    assert np.allclose(h.poses["apple"], T_map)  # its world, read back into map
    nan = _tf("apple", h.T_holo_map @ g.matrix_from_yaw(0.0, (5.0, 5.0, 5.0)))
    nan["transforms"][0]["transform"]["translation"]["x"] = math.nan
    far = _tf("apple", g.matrix_from_yaw(0.0, (1e6, 0.0, 0.0)))
    h.on_holograms(nan, 0.1)
    h.on_holograms(far, 0.1)
    h.on_holograms([1, 2], 0.1)
    h.on_holograms({"transforms": "apple"}, 0.1)
    h.on_holograms(_tf("", T_map), 0.1)
    h.on_event({"data": 5}, 0.1)
    h.on_event("start", 0.1)
    h.on_event({"data": "  "}, 0.1)
    h.on_offer({"data": "not json"}, 0.1)
    h.on_offer({"data": json.dumps({"hologram_id": "apple", "offered": True})}, 0.1)
    h.on_refusal({"data": "[]"}, 0.1)
    assert np.allclose(h.poses["apple"], T_map)
    assert not h.started and h.offers == {}
    out = h.tick(0.2)
    (ask,) = [o for o in out if not isinstance(o, Publish)]
    assert ask.service == "/sarw/list_holograms"
    h.on_reply(ask.call_id, True, {"holograms": "apple"}, 0.3)
    assert h.rejected == {
        "holograms.bad_value": 3,
        "holograms.bad_shape": 2,
        "events.bad_value": 1,
        "events.bad_shape": 2,
        "offers.bad_shape": 2,
        "refusals.bad_shape": 1,
        "list.bad_shape": 1,
    }
    # and what it publishes: the head in its own world, the room's mesh there
    head = next(o for o in out if isinstance(o, Publish) and o.topic == "/h1/head")
    p = head.msg["pose"]["position"]
    T_holo_head = h.T_holo_map @ h.agent.T_map_head()
    assert np.allclose([p["x"], p["y"], p["z"]], T_holo_head[:3, 3])
    assert any(isinstance(o, Publish) and o.topic == "/h1/spatial_mesh" for o in out)


def test_a_game_is_one_result_with_what_the_referee_credited_to_this_human() -> None:
    h = SimulatedHeadset("h1", SCENARIO, OFFSET, SEED)
    for t, text in enumerate(["start", "collected apple h1", "collected bottle r1", "collected tomato h1"]):
        h.on_event({"data": text}, 10.0 + t)
    h.on_event({"data": "uncollected tomato h1"}, 14.0)
    h.on_event({"data": "end complete"}, 20.0)
    (res,) = h.take_results()
    assert (res.game, res.seconds, res.collected, res.result, res.joined) == (1, 10.0, ["apple"], "complete", False)
    line = json.loads(res.line(h.rejected))
    assert line["collected"] == 1 and line["holograms"] == ["apple"]
    # a second game starts a fresh human where the first one stood
    first = h.agent
    h.on_event({"data": "start"}, 30.0)
    assert h.game == 2 and h.agent is not first and h.playing


# ---------------------------------------------------------------------- the CLI's errors


def _cli(*args: str, pre: str = "") -> subprocess.CompletedProcess[str]:
    code = f"import sys; {pre}from sarw_edge.sim.rosbridge_headset import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=REPO, capture_output=True, text=True, timeout=60)


def test_without_roslibpy_it_says_which_extra_to_install() -> None:
    r = _cli("--url", "ws://127.0.0.1:9", "--human", "h1", pre="sys.modules['roslibpy'] = None; ")
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == f"error: {NEEDS_ROSLIBPY}" and "sarw-edge[rosbridge]" in r.stderr


def test_no_gateway_is_an_error_not_a_hang() -> None:
    port = free_port()
    r = _cli("--url", f"ws://127.0.0.1:{port}", "--human", "h1", "--connect-timeout-s", "2")
    assert r.returncode == 1, r.stderr
    assert r.stderr.startswith(f"error: cannot connect to ws://127.0.0.1:{port} within 2 s"), r.stderr


@pytest.mark.parametrize("bad", [["--human", "h9"], ["--offset", "0", "0", "nan", "0"], ["--rate-hz", "0"]])
def test_bad_arguments_are_errors(bad: list[str]) -> None:
    args = ["--url", "ws://127.0.0.1:9", "--human", "h1", *bad]
    r = _cli(*args)
    assert r.returncode == 2 and r.stderr.startswith("error: "), r.stderr
