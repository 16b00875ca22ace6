"""Every node kind's ``USES`` declaration matches what it does on the bus.

A game (coordinator, alignment, VPT worker, augment nodes, robot agent,
simulated headset, human and robot, referee), a gateway driven by an inline
client, echo nodes and a claimer run under the lockstep driver; every bus
call of every node is recorded. Each key a node touched must be covered by
its declaration (else the access rules would cut it off), and every entry a
kind declares must have been used by some node of that kind here (else the
rules would allow more than it does)."""

from __future__ import annotations

import base64
import json
from collections import defaultdict
from typing import Any

import cv2
import numpy as np
import pytest
import zenoh

from sarw_edge.apps.study.layout import Rates, game_nodes
from sarw_edge.bus.memory import MemoryBus
from sarw_edge.gateway.server import InlineRunner
from sarw_edge.kinds import kinds, node_class
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.node.uses import COMMON, Action, entry_keys, parse_entry
from sarw_edge.workspace.files import load_scenario
from sarw_testkit.procs import REPO

WS = "decl"
SCENARIO = "compact-1h1r"
#: a second robot that puts what it collects on the table itself (the first hands it over)
TABLE_ROBOT = "  - {id: r2, start: [-1.8, -1.8], yaw_deg: 45.0}\n"

Touched = dict[str, set[tuple[Action, str]]]


def record(ls: Lockstep) -> Touched:
    """Wrap every endpoint the network makes so its bus calls are recorded
    (endpoint name -> {(action, key expression)})."""
    touched: Touched = defaultdict(set)
    make = ls.network.endpoint

    def endpoint(workspace: str, name: str) -> MemoryBus:
        bus = make(workspace, name)
        seen = touched[name]

        def wrap(method: str, action: Action) -> None:
            inner = getattr(bus, method)

            def call(keyexpr: str, *args: Any, **kw: Any) -> Any:
                seen.add((action, str(keyexpr)))
                if action is Action.ANSWER:
                    handler = args[0]

                    def answer(key: str, payload: Any) -> Any:
                        replies = handler(key, payload)
                        for rk, _ in replies if isinstance(replies, list) else []:
                            seen.add((Action.ANSWER, rk))
                        return replies

                    return inner(keyexpr, answer, *args[1:], **kw)
                return inner(keyexpr, *args, **kw)

            setattr(bus, method, call)

        for method, action in (
            ("publish", Action.PUBLISH),
            ("publish_bytes", Action.PUBLISH),
            ("subscribe", Action.SUBSCRIBE),
            ("subscribe_raw", Action.SUBSCRIBE),
            ("declare_queryable", Action.ANSWER),
            ("request", Action.QUERY),
            ("query", Action.QUERY),
            ("declare_token", Action.TOKEN),
            ("watch_liveliness", Action.WATCH),
        ):
            wrap(method, action)
        return bus

    ls.network.endpoint = endpoint  # type: ignore[method-assign]
    return touched


def covered(declared: list[str], touched: str) -> bool:
    return any(zenoh.KeyExpr(d).includes(zenoh.KeyExpr(touched)) for d in declared)


def drive_gateway(ls: Lockstep) -> None:
    """An inline rosbridge client doing what a headset app does: head poses,
    a mesh, a camera image, a hologram move (claimed for the human), a
    release, pass-through topics and services between two gateways."""
    gw, gw2 = ls.node("gateway"), ls.node("gateway-2")
    run, run2 = gw.runner, gw2.runner
    assert isinstance(run, InlineRunner) and isinstance(run2, InlineRunner)
    c, provider = run.connect(), run2.connect()

    def send(r: InlineRunner, client: Any, **msg: Any) -> None:
        r.feed(client, json.dumps(msg))
        ls.run_until(ls.clock.now() + 0.05)

    q = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    pose = {"header": {"frame_id": "holo/h1"}, "pose": {"position": {"x": 1.0, "y": 0.0, "z": 1.6}, "orientation": q}}
    send(run, c, op="publish", topic="/h1/head", msg=pose)
    tri = [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 1.0, "y": 0.0, "z": 0.0}, {"x": 0.0, "y": 1.0, "z": 0.0}]
    send(
        run,
        c,
        op="publish",
        topic="/h1/spatial_mesh",
        msg={"vertices": tri, "triangles": [{"vertex_indices": [0, 1, 2]}]},
    )
    send(run, c, op="publish", topic="/h1/camera/compressed", msg={"format": "jpeg", "data": "/9j/4A=="})
    send(run, c, op="publish", topic="/chatter", msg={"data": "hi"})
    send(run, c, op="subscribe", topic="/h1/events")
    holo = load_scenario(SCENARIO).holograms[0].id
    move = {"header": {"frame_id": "holo/h1"}, "pose": {"position": {"x": 0.5, "y": 0.5, "z": 0.5}, "orientation": q}}
    send(run, c, op="publish", topic=f"/h1/hologram/{holo}", msg=move)
    ls.run_until(ls.clock.now() + 0.5)
    send(run, c, op="publish", topic=f"/h1/hologram/{holo}", msg=move)
    send(run, c, op="publish", topic="/h1/release", msg={"data": holo})
    send(run, c, op="call_service", service="/sarw/list_holograms", id="l")
    # a model fetched from the coordinator's store, as GET /models/<hash>.glb does
    got_model: list[Any] = []
    gw.fetch_model(gw.states[holo].model_hash, got_model.append)
    ls.run_until(ls.clock.now() + 0.1)
    assert got_model and got_model[0] is not None
    # spawns and a removal the coordinator refuses (the id is taken, unknown): the
    # queries are made all the same, and the game's table stays as it is
    spawn = {"id": holo, "model": "tomato", "pose": {"position": {"x": 1.0, "y": 0.0, "z": 0.5}, "orientation": q}}
    send(run, c, op="call_service", service="/sarw/spawn_hologram", id="s", args=spawn)
    mesh_b64 = base64.b64encode((REPO / "sarw_edge" / "data" / "models" / "apple.glb").read_bytes()).decode()
    mesh = {**spawn, "model": "", "mesh_b64": mesh_b64, "mesh_format": "glb"}
    send(run, c, op="call_service", service="/sarw/spawn_hologram", id="s2", args=mesh)
    send(run, c, op="call_service", service="/sarw/remove_hologram", id="r", args={"id": "no-such-hologram"})
    # the same from a connection that speaks for no human: as the connection itself
    bare = run.connect()
    send(run, bare, op="call_service", service="/sarw/spawn_hologram", id="s3", args=spawn)
    send(run, bare, op="call_service", service="/sarw/remove_hologram", id="r2", args={"id": "no-such-hologram"})
    # a hand-over's two halves, refused (nobody offered h1 that hologram, h1 holds nothing)
    send(run, c, op="call_service", service="/sarw/accept", id="acc", args={"hologram_id": holo})
    send(run, c, op="call_service", service="/sarw/offer", id="off", args={"hologram_id": holo, "to_agent": "r1"})
    send(run2, provider, op="advertise_service", service="/add", type="rospy_tutorials/AddTwoInts")
    send(run, c, op="call_service", service="/add", id="a", args={"a": 1, "b": 2})
    ls.run_until(ls.clock.now() + 1.0)


@pytest.fixture(scope="module")
def touched(tmp_path_factory: pytest.TempPathFactory) -> tuple[Touched, dict[str, Any]]:
    tmp = tmp_path_factory.mktemp("decl")
    (tmp / "color").mkdir()
    (tmp / "depth").mkdir()
    for i in range(2):  # a robot camera's images, and their depth
        cv2.imwrite(str(tmp / "color" / f"{i:04d}.png"), np.full((48, 64, 3), 40 * i, np.uint8))
        cv2.imwrite(str(tmp / "depth" / f"{i:04d}.png"), np.full((48, 64), 1500, np.uint16))
    game = tmp / "game.yaml"
    game.write_text((REPO / "sarw_edge" / "data" / "scenarios" / f"{SCENARIO}.yaml").read_text() + TABLE_ROBOT)
    sc = load_scenario(str(game))
    rates = Rates(camera_hz=1.0, keypoints_hz=5.0, vpt_regions_hz=0.5)
    ls = Lockstep(workspace=WS, seed=0, health=True)
    got = record(ls)
    nodes: dict[str, Any] = {}
    try:
        specs = [(s.kind, s.id, s.params) for s in game_nodes(sc, str(game), rates, aligned_headsets=False)]
        for kind, _, params in specs:
            if kind == "coordinator":
                params["per_hologram_state"] = True
            if kind == "sim-robot":
                params["avoid_bodies"] = True  # as the paper's model runs it: other robots' truths
            if kind == "robot-agent" and params.get("robot_id") == "r2":
                params["delivery"] = "table"
        holo = sc.holograms[-1].id
        specs += [
            # the variants of kinds whose subscriptions depend on parameters
            ("alignment", "alignment-px", {"pixel_keypoints": True}),
            (
                "robot-agent",
                "agent-mesh",
                {"robot_id": "r9", "map": "", "map_source": "spatial-mesh", "game": SCENARIO},
            ),
            ("robot-agent", "agent-topic", {"robot_id": "r8", "map": "", "map_source": "topic", "game": SCENARIO}),
            ("augment-cloud", "augment-cloud", {"robot_id": "r1", "sample_count": 64}),
            ("augment-cloud", "augment-tf", {"robot_id": "r1", "sample_count": 64, "transforms": "tf"}),
            ("augment-image", "augment-image", {"robot_id": "r1", "sample_count": 64}),
            ("augment-image", "augment-image-tf", {"robot_id": "r1", "sample_count": 64, "transforms": "tf"}),
            ("sim-headset", "headset-map", {"human_id": "h1", "scenario": SCENARIO, "publish_map": True}),
            ("gateway", "gateway", {"serve": False, "publish_head_map": True, "headsets": [{"human_id": "h1"}]}),
            ("gateway", "gateway-2", {"serve": False, "headsets": [{"human_id": "h2"}]}),
            ("echo", "echo-a", {"rate_hz": 2.0}),
            ("echo", "echo-b", {"rate_hz": 2.0, "listen": "echo-a"}),
            ("claimer", "claimer", {"hologram": holo, "claim_after_s": 1.0, "release_after_s": 1.0}),
            # a robot that sees the humans the bus tells of (its base someone else's, so it adds no robot)
            (
                "sim-robot",
                "base-heads",
                {
                    "robot_id": "r7",
                    "scenario": SCENARIO,
                    "start": [0.0, 0.0, 0.0],
                    "motion": "bus",
                    "humans_from": ["head", "head_map"],
                },
            ),
            # a referee of a series: after the game it asks the coordinator to reset the table
            (
                "game-referee",
                "referee-series",
                {"game": str(game), "games": 2, "between_s": 0.5, "print_progress": False, "finish": False},
            ),
            (
                "camera",
                "camera",
                {
                    "robot_id": "r1",
                    "source": str(tmp / "color"),
                    "depth": str(tmp / "depth"),
                    "fps": 2.0,
                    "loop": True,
                    "intrinsics": [50, 50, 32, 24],
                },
            ),
            ("human-detector", "detector", {"robot_id": "r1"}),
            ("record", "record", {"output": str(tmp / "game.mcap")}),
            ("view", "view", {"port": 0}),
        ]
        for kind, node_id, params in specs:
            nodes[node_id] = ls.add(node_class(kind), node_id, params)
        for node_id in ("echo-a", "echo-b"):
            bus = ls.network.endpoint(WS, "probe")
            bus.query(f"sarw/{WS}/ros/echo/{node_id}/count")
        drive_gateway(ls)
        ls.run_until(until=lambda: getattr(nodes["referee"], "result", None) is not None, t_end=400.0)
        assert getattr(nodes["referee"], "result", None) is not None, "the game did not end"
        ls.run_until(until=lambda: nodes["referee-series"].resets >= 1, t_end=ls.clock.now() + 30.0)
        assert nodes["referee-series"].resets == 1, "the series' referee did not reset the table"
    finally:
        ls.close()
    return got, nodes


def declared(node: Any) -> dict[Action, list[str]]:
    out: dict[Action, list[str]] = defaultdict(list)
    for action, text in (type(node).USES + COMMON).entries():
        out[action] += entry_keys(parse_entry(text), WS, node.params, node.ctx.device_id, node.node_id)
    return out


def test_every_key_a_node_touches_is_declared(touched: tuple[Touched, dict[str, Any]]) -> None:
    got, nodes = touched
    missing = []
    for node_id, node in nodes.items():
        d = declared(node)
        for action, keyexpr in sorted(got[node_id]):
            if not covered(d[action], keyexpr):
                missing.append(f"{node.KIND} {node_id}: {action.value} {keyexpr}")
    assert missing == []


def test_every_declared_entry_is_used(touched: tuple[Touched, dict[str, Any]]) -> None:
    """Declarations stay tight: each entry was used by a node of its kind."""
    got, nodes = touched
    unused = []
    by_kind: dict[str, list[Any]] = defaultdict(list)
    for n in nodes.values():
        by_kind[n.KIND].append(n)
    for kind, of_kind in by_kind.items():
        for action, text in (type(of_kind[0]).USES + COMMON).entries():
            entry = parse_entry(text)
            hit = False
            for n in of_kind:
                d = entry_keys(entry, WS, n.params, n.ctx.device_id, n.node_id)
                if any(a is action and covered(d, k) for a, k in got[n.node_id]):
                    hit = True
            if not hit:
                unused.append(f"{kind}: {action.value} {text}")
    assert unused == [], "\n".join(unused)


def test_the_ros2_bridge_subscribes_what_it_declares() -> None:
    """The bridge runs only as a process (rclpy): started on a recorded bus with
    every topic on, its subscriptions and queries are its declaration's. (What it
    publishes comes from ROS messages; its tests across rclpy cover that.)"""
    from sarw_edge.bus.memory import MemoryNetwork
    from sarw_edge.kinds.ros2_bridge import Ros2Bridge
    from sarw_edge.node.base import NodeContext
    from sarw_edge.node.clock import WallClock
    from sarw_edge.params import parse_params

    net = MemoryNetwork()
    ls = Lockstep(workspace=WS)
    ls.network = net
    got = record(ls)
    bus = net.endpoint(WS, "bridge")
    params = parse_params(Ros2Bridge.Params, {"robot_id": "r1", "domain_id": 77})
    node = Ros2Bridge(NodeContext(WS, "robot1", "bridge", "ros2-bridge", bus, WallClock()), params)
    node.open()
    try:
        d = declared(node)
        used = got["bridge"]
        assert [x for x in used if not covered(d[x[0]], x[1])] == []
        # every subscription at start; the snapshot asked (models are asked when states come)
        assert {k for a, k in used if a is Action.SUBSCRIBE} == set(d[Action.SUBSCRIBE])
        assert (Action.QUERY, f"sarw/{WS}/coord/snapshot") in used
    finally:
        node.close()


def test_the_sim_world_for_ros2_subscribes_what_it_declares() -> None:
    """Like the bridge, a process only: its subscriptions are its declaration's."""
    from sarw_edge.bus.memory import MemoryNetwork
    from sarw_edge.kinds.sim_world_ros2 import SimWorldRos2
    from sarw_edge.node.base import NodeContext
    from sarw_edge.node.clock import WallClock
    from sarw_edge.params import parse_params

    net = MemoryNetwork()
    ls = Lockstep(workspace=WS)
    ls.network = net
    got = record(ls)
    bus = net.endpoint(WS, "world")
    params = parse_params(SimWorldRos2.Params, {"domain_id": 77})
    node = SimWorldRos2(NodeContext(WS, "laptop", "world", "sim-world-ros2", bus, WallClock()), params)
    node.open()
    try:
        d = declared(node)
        used = got["world"]
        assert [x for x in used if not covered(d[x[0]], x[1])] == []
        assert {k for a, k in used if a is Action.SUBSCRIBE} == set(d[Action.SUBSCRIBE])
    finally:
        node.close()


def test_every_kind_takes_part() -> None:
    """A new kind must be added to the run above (and declare its keys)."""
    names = {"claimer", "echo", "gateway", "augment-cloud", "augment-image", "alignment", "robot-agent"}
    names |= {"camera", "human-detector", "record", "view", "ros2-bridge", "sim-world-ros2"}
    names |= {s.kind for s in game_nodes(load_scenario(SCENARIO), SCENARIO, aligned_headsets=False)}
    assert set(kinds()) <= names
