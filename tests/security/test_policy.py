"""Access rules from device files: roles bound them, relays forward, and the
zenoh config they make is what zenoh enforces (on loopback here; between
hosts in test_across_hosts.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sarw_edge.bus.zenoh_bus import ZenohSettings, open_bus
from sarw_edge.errors import ConfigError
from sarw_edge.node.uses import Action, Uses
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Header, HologramRemove, HologramStates, Pose, RobotPose
from sarw_edge.runtime.device import load_device, parse_device
from sarw_edge.security.policy import Policy, access_control, device_rules, minimal, node_rules
from sarw_testkit.procs import REPO, copy_lab, free_port, wait_for

LAB = REPO / "deploy" / "lab"


def lab_policy() -> Policy:
    p = Policy("lab")
    for f in ("coordinator", "robot", "gateway"):
        dr = device_rules(load_device(LAB / f"{f}.yaml", check_files=False))
        p.devices[dr.device] = dr
    return p


def test_rules_are_minimal_and_include_what_every_node_needs() -> None:
    dr = device_rules(load_device(LAB / "robot.yaml", check_files=False))
    pub = dr.rules[Action.PUBLISH]
    assert "sarw/lab/robot/robot1/cmd" in pub and "sarw/lab/health/robot1/agent" in pub
    assert not any("/robot/*/" in k for k in pub)  # a robot publishes its own robot's keys only
    assert dr.rules[Action.TOKEN] == ["sarw/lab/live/robot1/*/*"]
    assert minimal(["a/*/b", "a/x/b", "a/**", "c/d"]) == ["a/**", "c/d"]
    assert minimal(["a/*/b", "a/x/y"]) == ["a/*/b", "a/x/y"]


def test_a_role_refuses_streams_it_does_not_have() -> None:
    with pytest.raises(ConfigError, match="role 'robot' does not allow"):
        node_rules(Uses(publishes=("holograms.state",)), "lab", None, "r1", "n", "robot")
    with pytest.raises(ConfigError, match="only for its own robot_id"):
        node_rules(Uses(publishes=("robot.cmd",)), "lab", None, "r1", "n", "robot")
    got = node_rules(Uses(publishes=("robot.cmd(robot_id={@device})",)), "lab", None, "r1", "n", "robot")
    assert got[Action.PUBLISH] == ["sarw/lab/robot/r1/cmd"]
    with pytest.raises(ConfigError, match="role 'inspect' does not allow"):
        node_rules(Uses(publishes=("game.events",)), "lab", None, "i", "n", "inspect")


def test_hand_overs_are_bound_to_the_devices_own_agents() -> None:
    robot = device_rules(load_device(LAB / "robot.yaml", check_files=False)).rules[Action.QUERY]
    # the robot agent hands over (offers) and never takes: the rules allow what it declares
    assert "sarw/lab/coord/offer/*/robot1" in robot and not any("/coord/accept/" in k for k in robot)
    assert not any(k.startswith("sarw/lab/coord/offer/") and not k.endswith("/robot1") for k in robot)
    gateway = device_rules(load_device(LAB / "gateway.yaml", check_files=False)).rules[Action.QUERY]
    assert {"sarw/lab/coord/accept/*/alice", "sarw/lab/coord/accept/*/bob"} <= set(gateway)
    assert not any(k.startswith("sarw/lab/coord/accept/") and k.endswith("/robot1") for k in gateway)
    with pytest.raises(ConfigError, match="own agent_id"):
        node_rules(Uses(queries=("coord.offer",)), "lab", None, "r1", "n", "robot")


def test_a_gateway_spawns_and_removes_as_its_own_agents_only() -> None:
    """The lab gateway's rules (and the access control made of them) let it
    remove as its headsets' humans and its own connections, never as a robot;
    spawns the same."""
    p = lab_policy()
    gateway = p.devices["hololens-gw"].rules[Action.QUERY]
    acl = access_control(p, "coordinator")
    rules = {r["id"]: r for r in acl["rules"]}
    (pol,) = [x for x in acl["policies"] if x["id"] == "device:hololens-gw"]
    # what the coordinator's router lets in from the gateway's link: its queries
    asks = [
        k
        for rid in pol["rules"]
        if rid != "declarations" and "query" in rules[rid]["messages"] and "ingress" in rules[rid]["flows"]
        for k in rules[rid]["key_exprs"]
    ]
    for stream in ("coord.remove", "coord.spawn"):
        for agent, allowed in (("alice", True), ("bob", True), ("gateway.c3", True), ("robot1", False), ("r1", False)):
            key = keys.key("lab", stream, hologram_id="cube", agent_id=agent)
            assert any(keys.includes(k, key) for k in gateway) is allowed, (key, gateway)
            assert any(keys.includes(k, key) for k in asks) is allowed, (key, asks)
        assert not any(keys.includes(k, keys.key("lab", stream, hologram_id="cube", agent_id="gateway")) for k in asks)
    # the role bounds them to the device's own agents
    with pytest.raises(ConfigError, match="only for its own agent_id"):
        node_rules(Uses(queries=("coord.remove",)), "lab", None, "gw", "g", "gateway")
    with pytest.raises(ConfigError, match="only for its own agent_id"):
        node_rules(Uses(queries=("coord.remove(agent_id=r$*)",)), "lab", None, "gw", "g", "gateway")
    got = node_rules(Uses(queries=("coord.remove(agent_id={@node}.c$*)",)), "lab", None, "gw", "g", "gateway")
    assert got[Action.QUERY] == ["sarw/lab/coord/remove/*/g.c$*"]


def test_certs_refuse_an_agent_named_after_another_devices_node() -> None:
    """A robot whose id falls in the gateway's pattern of its connections
    (``gateway.c$*``) could be removed as by the gateway: the policy is refused."""
    p = lab_policy()
    p.check_agents()
    robot = p.devices["robot1"]
    robot.rules[Action.QUERY] = [k.replace("/robot1", "/gateway.c1") for k in robot.rules[Action.QUERY]]
    with pytest.raises(ConfigError, match=r"'gateway\.c1'"):
        p.check_agents()


def test_zenoh_lets_a_gateways_removals_through_as_its_own_agents_only(tmp_path: Path) -> None:
    """A router with the lab gateway's rules (its ``<node>.c$*`` pattern
    included): its nodes' removals as alice and as a connection of its own
    reach the coordinator's queryable, one as robot1 does not."""
    port = free_port()
    acl = "access_control:" + json.dumps(access_control(lab_policy(), "hololens-gw"))
    router = ZenohSettings(mode="router", listen=(f"tcp/127.0.0.1:{port}",), multicast_scouting=False, cfg=(acl,))
    client = ZenohSettings(mode="client", connect=(f"tcp/127.0.0.1:{port}",), multicast_scouting=False)
    with open_bus("lab", router), open_bus("lab", client) as coord, open_bus("lab", client) as gw:
        asked: list[str] = []
        coord.declare_queryable(keys.pattern("lab", "coord.remove"), lambda k, f: asked.append(k) or [])
        sent = {a: keys.key("lab", "coord.remove", hologram_id="cube", agent_id=a) for a in ("alice", "gateway.c3")}
        robot = keys.key("lab", "coord.remove", hologram_id="cube", agent_id="robot1")
        for _ in range(20):  # until the queryable's declaration has reached the router
            for agent, key in [("robot1", robot), *sent.items()]:
                gw.request(key, HologramRemove(Header(), "cube", agent), lambda replies: None, timeout=0.2)
            if wait_for(lambda: set(sent.values()) <= set(asked), timeout=0.25, drain=coord):
                break
        wait_for(lambda: False, timeout=0.5, drain=coord)
        assert sorted(set(asked)) == ["sarw/lab/coord/remove/cube/alice", "sarw/lab/coord/remove/cube/gateway.c3"]


def test_a_relay_may_forward_what_any_device_may_send() -> None:
    p = lab_policy()
    acl = access_control(p, "robot1")
    assert acl["enabled"] and acl["default_permission"] == "deny"
    assert all(r["permission"] == "allow" for r in acl["rules"])  # allow lists only: no deny to be undone
    rules = {r["id"]: r for r in acl["rules"]}

    def keys_of(device: str, flow: str, message: str) -> set[str]:
        (pol,) = [x for x in acl["policies"] if x["id"] == f"device:{device}"]
        out: set[str] = set()
        for rid in pol["rules"]:
            r = rules[rid]
            if flow in r["flows"] and message in r["messages"] and rid != "declarations":
                out |= set(r["key_exprs"])
        return out

    # the coordinator relays the gateway's head poses to the robot ...
    assert "sarw/lab/human/alice/head" in keys_of("coordinator", "ingress", "put")
    # ... but the gateway's own link may only send its humans' keys
    gw_put = keys_of("hololens-gw", "ingress", "put")
    assert "sarw/lab/human/alice/head" in gw_put and not any("robot" in k for k in gw_put)
    subjects = {s["id"]: s for s in acl["subjects"]}
    assert subjects["cert:robot1"] == {"id": "cert:robot1", "cert_common_names": ["robot1"]}
    assert subjects["local"]["interfaces"] == ["lo"]


def test_zenoh_enforces_the_rules(tmp_path: Path) -> None:
    """A router with the coordinator's rules: its own nodes (on loopback) may
    publish hologram states, never a robot's pose."""
    copy_lab(tmp_path)
    port = free_port()
    text = (
        (tmp_path / "coordinator.yaml")
        .read_text()
        .replace("7447", str(port))
        .replace(", tls/192.0.2.1:" + str(port), "")
    )
    dev = parse_device(text.replace("security:\n  certs: certs\n", ""), "coordinator.yaml", str(tmp_path))
    p = lab_policy()
    p.devices["coordinator"] = device_rules(dev)
    acl = "access_control:" + json.dumps(access_control(p, "coordinator"))
    router = ZenohSettings(mode="router", listen=(f"tcp/127.0.0.1:{port}",), multicast_scouting=False, cfg=(acl,))
    client = ZenohSettings(mode="client", connect=(f"tcp/127.0.0.1:{port}",), multicast_scouting=False)
    with open_bus("lab", router), open_bus("lab", client) as sub, open_bus("lab", client) as pub:
        got: list[str] = []
        sub.subscribe("sarw/lab/**", lambda k, f: got.append(k))
        h = Header(frame_id="map")
        state_key = keys.key("lab", "holograms.state")
        pose_key = keys.key("lab", "robot.pose", robot_id="r2")
        for _ in range(20):
            pub.publish(pose_key, RobotPose(h, "r2", Pose()))
            pub.publish(state_key, HologramStates(h, []))
            if wait_for(lambda: state_key in got, timeout=0.2, drain=sub):
                break
        wait_for(lambda: False, timeout=0.5, drain=sub)
        assert state_key in got and pose_key not in got
