"""What a tool on a device's own loopback may ask and see in the secure
profile (the rules, and zenoh enforcing them on one router here; across
hosts in test_across_hosts.py), and the zenoh CLI config of ``certs``, which
holds no path and joins over TLS from a copy of the directory."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import pytest

from sarw_edge.bus.zenoh_bus import ZenohSettings, open_bus
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import DeviceReport, Header
from sarw_edge.runtime.device import load_device
from sarw_edge.runtime.inspect import DeviceView, inspect, reports, router_view, status
from sarw_edge.security.certs import CertDir, Identity, issue
from sarw_edge.security.issue import make_certs
from sarw_edge.security.policy import Policy, access_control
from sarw_edge.security.profile import ADMIN_ROUTER, VIEW_KEY, device_cfg, tls_section, view_cfg
from sarw_edge.security.profile import device_view as policy_view
from sarw_testkit.procs import copy_lab, free_port


@pytest.fixture(scope="module")
def policy(tmp_path_factory: pytest.TempPathFactory) -> Policy:
    """The shipped lab set's policy, as ``sarw-edge certs`` writes it."""
    made = copy_lab(tmp_path_factory.mktemp("lab"))
    report = make_certs(sorted(made.glob("*.yaml")))
    assert report.policy is not None
    return Policy.from_json(report.policy.read_text())


def _local(acl: dict[str, Any], message: str, flow: str) -> set[str]:
    """The keys the loopback subject's own rules (not the declarations) allow ``message`` on, in ``flow``."""
    rules = {r["id"]: r for r in acl["rules"]}
    (pol,) = [p for p in acl["policies"] if p["id"] == "local"]
    mine = [rules[rid] for rid in pol["rules"] if rid != "declarations"]
    return {k for r in mine if message in r["messages"] and flow in r["flows"] for k in r["key_exprs"]}


def test_a_loopback_tool_may_ask_its_own_device_only(policy: Policy) -> None:
    acl = access_control(policy, "robot1")
    asks = _local(acl, "query", "ingress")
    assert {"sarw/lab/device/robot1/report", "sarw/lab/presence/robot1/*", ADMIN_ROUTER} <= asks
    assert not any(keys.intersects(k, "sarw/lab/device/coordinator/report") for k in asks if k != ADMIN_ROUTER)
    assert ADMIN_ROUTER in _local(acl, "reply", "egress")
    # the admin space and the device's own asks belong to the loopback subject alone: no rule
    # of another device's link (the ones that cross hosts) names them
    local_rules = {rid for p in acl["policies"] if p["id"] == "local" for rid in p["rules"]} - {"declarations"}
    by_id = {r["id"]: r for r in acl["rules"]}
    for pol in acl["policies"]:
        if pol["id"] != "local":
            assert not set(pol["rules"]) & local_rules
            assert not any(k.startswith("@") for rid in pol["rules"] for k in by_id[rid]["key_exprs"])


def test_the_view_says_what_each_devices_rules_let_it_see(policy: Policy) -> None:
    robot = DeviceView.from_dict(policy_view(policy, "robot1"))
    coord = DeviceView.from_dict(policy_view(policy, "coordinator"))
    gw = DeviceView.from_dict(policy_view(policy, "hololens-gw"))
    assert robot is not None and coord is not None and gw is not None
    assert robot.devices == ("coordinator", "hololens-gw", "robot1")
    # the robot sees its own nodes' health, every device's nodes, not the others' health
    assert robot.health_visible("robot1", "agent") and not robot.health_visible("coordinator", "coordinator")
    assert robot.nodes_visible("coordinator") and robot.report_visible("robot1")
    assert not robot.report_visible("coordinator")
    # the relay sees what every device publishes; the gateway watches no other device's nodes
    assert coord.health_visible("robot1", "agent") and coord.health_visible("hololens-gw", "gateway")
    assert not coord.report_visible("robot1")
    assert gw.nodes_visible("hololens-gw") and not gw.nodes_visible("robot1")


def _report(device: str) -> DeviceReport:
    return DeviceReport(Header(source=f"{device}/up"), device, 60.0, [])


def test_status_on_a_devices_loopback_by_its_rules(policy: Policy, capsys: pytest.CaptureFixture[str]) -> None:
    """A router with robot1's rules and view (as ``up`` makes it) answers its
    own report and, as if forged, the coordinator's; it holds the coordinator
    node's liveliness token. ``status`` on its loopback gets the robot's
    report only, and says the coordinator node's health is unknown to it."""
    port = free_port()
    acl = access_control(policy, "robot1")
    cfg = device_cfg_for(policy, "robot1", acl)
    router = ZenohSettings(mode="router", listen=(f"tcp/127.0.0.1:{port}",), multicast_scouting=False, cfg=cfg)
    client = ZenohSettings(mode="client", connect=(f"tcp/127.0.0.1:{port}",), multicast_scouting=False)
    with open_bus("lab", router) as rt:
        rt.inbox.inline = True  # answers on zenoh's thread: nobody drains this bus
        for dev in ("robot1", "coordinator"):
            key = keys.key("lab", "device.report", device_id=dev)
            rt.declare_queryable(key, lambda _k, _p, key=key, dev=dev: [(key, _report(dev))])  # type: ignore[misc]
        rt.declare_token(keys.key("lab", "live", device_id="coordinator", node_id="coordinator", incarnation="i1"))
        with open_bus("lab", client) as bus:
            view = router_view(bus)
            assert view == DeviceView.from_dict(policy_view(policy, "robot1"))
            got = reports(bus, "lab", 1.0, ["coordinator", "robot1"], view)
            assert [r.device_id for r in got] == ["robot1"]
            # the forged answer is there, the rules keep the question away
            raw = bus.session.get(keys.key("lab", "device.report", device_id="coordinator"), timeout=1.0)
            assert [r for r in raw if r.ok is not None] == []
        assert status("lab", client, as_json=True, wait=1.0) == 0
        doc = json.loads(capsys.readouterr().out)
        (node,) = doc["nodes"]
        assert (node["device"], node["health"]) == ("coordinator", None)
        assert [s["device_id"] for s in doc["supervised"]] == ["robot1"]
        assert doc["seen_from"]["device"] == "robot1"
        assert doc["not_visible"]["health"] == ["coordinator/coordinator"]
        assert doc["not_visible"]["supervised"] == ["coordinator", "hololens-gw"]
        assert status(None, client, wait=1.0) == 0  # no -w: the device's own workspace
        text = capsys.readouterr().out
        assert text.startswith("workspace lab:") and "not visible from this device's rules" in text
        # inspect says what of its key expression the device's router does not receive
        assert inspect("sarw/lab/health/**", client, duration=0.2) == 0
        assert "of sarw/lab/health/**, only sarw/lab/health/robot1/" in capsys.readouterr().err
        assert inspect("sarw/lab/health/coordinator/*", client, duration=0.2) == 0
        assert "nothing of sarw/lab/health/coordinator/* reaches device robot1" in capsys.readouterr().err
        assert inspect("sarw/lab/holograms/state", client, duration=0.2) == 0
        assert capsys.readouterr().err == ""


def device_cfg_for(policy: Policy, local: str, acl: dict[str, Any]) -> tuple[str, ...]:
    """The access rules and view settings ``device_cfg`` gives a device (without its TLS)."""
    return (f"access_control:{json.dumps(acl)}", *view_cfg(policy, local, acl))


def test_the_files_of_certs_hold_no_path_and_the_cli_config_joins_from_a_copy(tmp_path: Path) -> None:
    made = copy_lab(tmp_path / "admin")
    make_certs(sorted(made.glob("*.yaml")))
    certs = CertDir(made / "certs")
    for f in certs.path.iterdir():
        if f.suffix in (".json", ".json5"):
            text = f.read_text()
            assert str(tmp_path) not in text and '"/' not in text, f.name
    cli = certs.path / "inspect.json5"
    assert os.stat(cli).st_mode & 0o777 == 0o600
    tls = json.loads(cli.read_text())["transport"]["link"]["tls"]
    assert "connect_private_key_base64" in tls and not any(k.endswith(("_certificate", "_key")) for k in tls)
    # a device router reached at 127.0.0.1, certified by the same CA, holding its material inline
    ca_key, ca_cert = certs.load_ca()
    key, cert = issue(ca_key, ca_cert, Identity("coordinator", "coordinator", "lab", ("127.0.0.1",)))
    certs.write("router", key, cert)
    port = free_port()
    router_tls = "transport/link/tls:" + json.dumps(tls_section(certs, "router", embed=True))
    router = ZenohSettings(
        mode="router", listen=(f"tls/127.0.0.1:{port}",), multicast_scouting=False, cfg=(router_tls,)
    )
    elsewhere = tmp_path / "laptop"
    shutil.copytree(certs.path, elsewhere / "certs")
    shutil.rmtree(tmp_path / "admin")  # nothing of the machine that ran certs is left
    with open_bus("lab", router) as rt:
        cfg = str(elsewhere / "certs" / "inspect.json5")
        client = ZenohSettings(config_file=cfg, connect=(f"tls/127.0.0.1:{port}",))
        with open_bus("lab", client) as bus:
            assert rt.session.info.zid() in list(bus.session.info.routers_zid())


def test_a_secure_device_says_its_view_in_its_routers_metadata(tmp_path: Path) -> None:
    copy_lab(tmp_path)
    make_certs(sorted(tmp_path.glob("*.yaml")))
    cfg = dict(c.split(":", 1) for c in device_cfg(load_device(tmp_path / "robot.yaml")))
    assert json.loads(cfg["adminspace"]) == {"enabled": True, "permissions": {"read": True, "write": False}}
    view = json.loads(cfg["metadata"])[VIEW_KEY]
    assert (view["device"], view["role"], view["relay"]) == ("robot1", "robot", False)
