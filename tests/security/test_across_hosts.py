"""The secure lab profile across three hosts (network namespaces joined by a
switch, addresses in 192.0.2.0/24 that are never routed): a game plays
through TLS and the default-deny access rules, and the attacks of the
security issue fail. Needs root; skipped elsewhere. The rest of the suite
runs on one machine with the insecure profile.

The tests share one lab and run in order: the game (with a 10 s partition
of the robot's host in the middle), then the attacks against the same
running devices (a robot's hologram that the gateway's certificate cannot
remove among them)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from sarw_edge.workspace.files import load_scenario
from sarw_testkit import netns
from sarw_testkit.lab import ADDRESSES, COORD_TLS, ENDPOINT, ENDPOINTS, SCENARIO, START_DELAY_S, Lab, lab, sarw, wait
from sarw_testkit.procs import REPO, process_log
from tests.security.forge import HUGE

why_not = netns.available()
pytestmark = pytest.mark.skipif(why_not is not None, reason=f"no network namespaces here: {why_not}")


@pytest.fixture(scope="module")
def the_lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Lab]:
    with lab(tmp_path_factory.mktemp("lab")) as lb:
        yield lb


def forge(*args: str) -> list[str]:
    return [sys.executable, "-m", "tests.security.forge", *args]


def ownership(w: Any) -> list[dict[str, Any]]:
    return [o["frame"] for o in w.frames(lambda o: "/coord/ownership/" in o["key"])]


def test_the_secure_profile_plays_a_game_through_a_partition(the_lab: Lab) -> None:
    """The game plays across hosts; while the robot holds a hologram its host
    is cut off for 10 s: the coordinator ends its lease and frees the
    hologram, the robot claims again once the link is back, and the game
    completes with every hologram collected."""
    lb = the_lab
    w = lb.game
    assert w is not None

    def events(kind: str) -> list[dict[str, Any]]:
        return [o["frame"] for o in w.frames(lambda o: o["key"].endswith("/game/events")) if o["frame"]["kind"] == kind]

    assert wait(lambda: bool(events("start")), 90 + START_DELAY_S), lb.logs()

    def robot_holds() -> bool:
        last: dict[str, dict[str, Any]] = {}
        for f in ownership(w):
            last[f["hologram_id"]] = f
        return any(f["header"]["schema"] == "ownership_grant" and f["agent_id"] == "r1" for f in last.values())

    assert wait(robot_holds, 90), lb.logs()
    cut = time.time()
    lb.hosts.partition("robot")
    try:
        lease_ended = lambda: any(  # noqa: E731
            f["header"]["schema"] == "ownership_release" and f["agent_id"] == "r1" for f in ownership(w)
        )
        assert wait(lease_ended, 9.0)
        ended_at = max(
            o["t"]
            for o in w.frames(lambda o: o["frame"]["header"]["schema"] == "ownership_release")
            if o["frame"]["agent_id"] == "r1"
        )
        time.sleep(max(0.0, cut + 10.0 - time.time()))
    finally:
        lb.hosts.heal("robot")
    healed = time.time()

    def reclaimed() -> bool:
        return any(
            o["t"] > healed and o["frame"]["header"]["schema"] == "ownership_grant" and o["frame"]["agent_id"] == "r1"
            for o in w.frames(lambda o: "/coord/ownership/" in o["key"])
        )

    assert wait(reclaimed, 60), lb.logs()
    assert wait(lambda: bool(events("end")), 180), (
        lb.logs() + "\n== ownership seen\n" + "\n".join(json.dumps(f) for f in ownership(w)[-20:])
    )
    (end,) = events("end")
    assert end["detail"] == "complete", end
    # nothing lost: every hologram of the scenario collected, each once
    collected = [e["hologram_id"] for e in events("collected")]
    assert sorted(collected) == sorted(h.id for h in load_scenario(SCENARIO).holograms)
    print(json.dumps({"lease_end_s": round(ended_at - cut, 2)}))


def listeners(lb: Lab, host: str) -> set[str]:
    out = lb.run(host, ["ss", "-ltnH"]).stdout
    return {line.split()[3] for line in out.splitlines() if line.strip()}


def test_only_routers_listen_beyond_loopback(the_lab: Lab) -> None:
    """Node processes listen on loopback only; beyond it, only the
    coordinator's TLS endpoint and the gateway's rosbridge server."""
    beyond = {h: {a for a in listeners(the_lab, h) if not a.startswith("127.")} for h in ("coord", "robot", "gw")}
    assert beyond == {"coord": {"192.0.2.1:7447"}, "robot": set(), "gw": {"192.0.2.3:9090"}}


#: each host's device
DEVICES = {"coord": "coordinator", "robot": "robot1", "gw": "hololens-gw"}


def test_status_on_each_devices_loopback_shows_what_its_rules_let_it_see(the_lab: Lab) -> None:
    """``sarw-edge status --json -w lab`` on each device's own loopback, all at
    once: its supervisor's report, health for every node whose health its
    rules let its router receive, and for the others none (null, named under
    ``not_visible``), never a false one. The coordinator, the relay, sees every
    node's health; the robot every device's nodes but only its own health; the
    gateway only its own nodes."""
    lb = the_lab
    env = {**os.environ, "PYTHONPATH": str(REPO)}

    def start(host: str, *args: str) -> subprocess.Popen[str]:
        argv = lb.hosts.cmd(host, sarw(*args, "--connect", ENDPOINTS[host]))
        return subprocess.Popen(argv, cwd=lb.tmp, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    files = {h: {n["id"] for n in yaml.safe_load(lb.files[h].read_text())["nodes"]} for h in DEVICES}
    started = lambda: all(  # noqa: E731
        f" {DEVICES[h]}/{n} incarnation " in lb.log(h) for h, ids in files.items() for n in ids
    )
    assert wait(started, 60), lb.logs()  # (run alone, the lab has only just started)
    procs = {h: start(h, "status", "--json", "-w", "lab") for h in DEVICES}
    out = {h: p.communicate(timeout=60) for h, p in procs.items()}
    docs = {h: json.loads(o) for h, (o, _e) in out.items()}
    # nodes their supervisors no longer run (the referee once the game is over): one seen live for a moment
    # after it finished reports no health worth asserting
    finished = {
        (d["device_id"], n["node_id"])
        for doc in docs.values()
        for d in doc["supervised"]
        for n in d["nodes"]
        if n["state"] != "running"
    }
    for host, dev in DEVICES.items():
        doc = docs[host]
        assert [s["device_id"] for s in doc["supervised"]] == [dev], out[host]
        assert doc["seen_from"]["device"] == dev
        assert {n["node_id"] for n in doc["supervised"][0]["nodes"]} == files[host]
        # its running nodes are live, each with its health; the referee finishes with the game, and
        # a node that has just finished may still be seen live for a moment (its token outlives it)
        running = {n["node_id"] for n in doc["supervised"][0]["nodes"] if n["state"] == "running"}
        live = {n["node"]: n for n in doc["nodes"] if n["device"] == dev}
        assert running and running <= set(live) <= files[host], (running, live)
        assert all(live[n]["health"] is True for n in running), live
        assert not [n for n in doc["nodes"] if n["health"] is False and (n["device"], n["node"]) not in finished], doc[
            "nodes"
        ]
        unseen = sorted(f"{n['device']}/{n['node']}" for n in doc["nodes"] if n["health"] is None)
        assert unseen == doc["not_visible"]["health"]
        assert doc["not_visible"]["supervised"] == sorted(set(DEVICES.values()) - {dev})
    # each host asked at its own moment: a finished node may be live in one answer and gone from another
    every = {(n["device"], n["node"]) for n in docs["coord"]["nodes"]} - finished
    assert {d for d, _n in every} == set(DEVICES.values())
    assert docs["coord"]["not_visible"]["health"] == []
    assert {(n["device"], n["node"]) for n in docs["robot"]["nodes"]} - finished == every
    unseen_by_robot = [u for u in docs["robot"]["not_visible"]["health"] if tuple(u.split("/", 1)) not in finished]
    assert unseen_by_robot == sorted(f"{d}/{n}" for d, n in every if d != "robot1")
    assert docs["gw"]["not_visible"]["nodes"] == ["coordinator", "robot1"]


def intruder_file(lb: Lab) -> Path:
    """A robot device on its own host, certified by another CA."""
    data = yaml.safe_load(lb.files["robot"].read_text())
    data["device"] = "intruder"
    data["security"]["certs"] = "other"
    data["nodes"] = [n for n in data["nodes"] if n["kind"] == "sim-robot"]
    path = lb.tmp / "intruder.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    done = lb.run("intruder", sarw("certs", str(path)))
    assert done.returncode == 0, done.stderr
    return path


def test_no_certificate_or_another_cas_never_joins(the_lab: Lab) -> None:
    lb = the_lab
    # a plain client: nothing listens without TLS
    plain = lb.run("intruder", forge("r1_cmd", "--connect", "tcp/192.0.2.1:7447"))
    assert json.loads(plain.stdout.splitlines()[-1])["open"] is False
    # TLS that trusts the workspace CA but has no certificate of its own
    ca = f'transport/link/tls/root_ca_certificate:"{lb.certs / "ca.pem"}"'
    bare = lb.run("intruder", forge("r1_cmd", "--connect", COORD_TLS, "--cfg", ca))
    assert json.loads(bare.stdout.splitlines()[-1])["open"] is False, bare.stdout + bare.stderr
    # a whole device certified by another CA, with a TLS client too
    path = intruder_file(lb)
    coord = lb.watch("coord", ["sarw/lab/robot/*/pose", "sarw/lab/health/**"])
    dev = lb.spawn("intruder", sarw("up", str(path)), "up-intruder")
    other = lb.run(
        "intruder", forge("r1_cmd", "--connect", COORD_TLS, "--tls", str(lb.tmp / "other"), "--identity", "intruder")
    )
    assert json.loads(other.stdout.splitlines()[-1])["open"] is False
    assert wait(lambda: "sim-robot intruder/" in process_log(dev), 60), process_log(dev)[-2000:]
    time.sleep(5.0)
    status = lb.run("coord", sarw("status", "-w", "lab", "--json", "--connect", ENDPOINT))
    devices = {n["device"] for n in json.loads(status.stdout)["nodes"]}
    assert devices == {"coordinator", "robot1", "hololens-gw"}
    assert not coord.frames(lambda o: o["frame"]["header"]["source"].startswith("intruder/"))
    assert coord.frames(lambda o: o["frame"]["header"]["source"].startswith("robot1/"))  # the watcher works
    lb.stop(dev)


def test_a_robot_certified_as_r1_acting_as_r2_reaches_nobody(the_lab: Lab) -> None:
    """With robot1's own certificate, straight to the coordinator over TLS and
    through its own router: forged commands and poses of r2, hologram state and
    ownership (which only the coordinator publishes), a move as h1. Nothing
    arrives on the coordinator's or the gateway's host; the robot's own keys do."""
    lb = the_lab
    watched = [
        "sarw/lab/robot/r2/**",
        "sarw/lab/holograms/state",
        "sarw/lab/coord/ownership/*",
        "sarw/lab/hologram/*/move/*",
        "sarw/lab/health/robot1/agent-r1",
    ]
    seen = {h: lb.watch(h, watched) for h in ("coord", "gw")}
    attacks = ("r2_cmd", "r2_pose", "state", "grant", "move_as_h1", "claim_as_h1", "release_as_h1", "control")
    direct = ["--connect", COORD_TLS, "--tls", str(lb.certs), "--identity", "robot1"]
    for flags in (direct, ["--connect", ENDPOINTS["robot"]]):
        done = lb.run("robot", forge(*attacks, "--count", "5", *flags))
        assert done.stdout, done.stderr
        out = json.loads(done.stdout.splitlines()[-1])
        assert out["linked"] is True, done.stdout + done.stderr
        assert set(out["answers"].values()) == {0}, out  # no coordinator answered the claim or the release
    for host, w in seen.items():
        forged = w.frames(
            lambda o: o["frame"]["header"]["source"] == "coordinator/coordinator" and "/health/" not in o["key"]
        )
        forged = [
            o
            for o in forged
            if "r2" in o["key"]
            or o["frame"].get("states", [{}])[0].get("version", 0) >= HUGE
            or o["frame"].get("agent_id") in ("r2", "h1")
        ]
        assert forged == [], (host, forged[:3])
        assert not w.frames(lambda o: "/robot/r2/" in o["key"])
    # the watchers work: the coordinator's own states reached both hosts, and
    # robot1's own key (its agent's health, which only the coordinator's host
    # subscribes to) came through both ways the forgeries took
    for w in seen.values():
        assert w.frames(lambda o: o["key"].endswith("/holograms/state"))
    assert len(seen["coord"].frames(lambda o: "/health/" in o["key"] and o["frame"]["kind"] == "forge")) >= 2 * 5


def test_the_gateways_certificate_cannot_remove_what_a_robot_holds(the_lab: Lab) -> None:
    """robot1 (through its own router) holds a hologram as r1 again, one its
    robot agent carried in the game (so the agent leaves the hold alone);
    with the gateway's certificate, straight to the coordinator over TLS, a
    removal as r1 is not let in, and one on the key of the gateway's h1
    naming r1 is refused by the coordinator's bus: neither is answered, and
    the hologram stays r1's."""
    lb = the_lab
    assert lb.game is not None
    carried = sorted(
        {
            f["hologram_id"]
            for f in ownership(lb.game)
            if f["header"]["schema"] == "ownership_grant" and f["agent_id"] == "r1"
        },
        key=lambda h: h == "apple",  # the headset's test below claims the apple
    )
    assert carried, "r1 held nothing in the game"
    hid = carried[0]
    holder = lb.spawn(
        "robot",
        forge("claim_as_r1", "--hologram", hid, "--count", "1", "--hold", "--connect", ENDPOINTS["robot"]),
        "forge-holder",
    )
    try:
        # started at once, it sends when the table shows the hologram r1's
        direct = ["--connect", COORD_TLS, "--tls", str(lb.certs), "--identity", "hololens-gw", "--wait", "30"]
        attacks = ("remove_as_r1", "remove_h1_naming_r1")
        done = lb.run(
            "gw", forge(*attacks, "--hologram", hid, "--count", "1", "--after-holder", "r1", "--snapshot", *direct)
        )
        assert done.stdout, done.stderr
        assert wait(lambda: '"answers"' in process_log(holder), 30), process_log(holder)
        held = json.loads(next(ln for ln in process_log(holder).splitlines() if '"answers"' in ln))
        assert held["replies"] == ["ownership_grant"], held
        out = json.loads(done.stdout.splitlines()[-1])
        assert out["linked"] is True and out["holder_before"] == "r1", done.stdout + done.stderr
        assert out["answers"] == {f"sarw/lab/coord/remove/{hid}/r1": 0, f"sarw/lab/coord/remove/{hid}/h1": 0}, out
        assert out["holders"].get(hid) == "r1", (out, [f for f in ownership(lb.game) if f["hologram_id"] == hid][-3:])
        # the one naming r1 reached the coordinator, whose bus refused it
        refused = f"rejected input on sarw/lab/coord/remove/{hid}/h1 [key_id]"
        assert wait(lambda: refused in lb.log("coord"), 5), lb.log("coord")[-3000:]
    finally:
        lb.stop(holder)


def test_a_forged_state_with_a_huge_version_is_refused_by_mirrors(the_lab: Lab) -> None:
    """A process on the gateway's host joins as a peer (reaching the nodes
    there directly, past the router's rules) and sends hologram states at
    version 10^15 with the live coordinator's own epoch: the
    gateway refuses and counts them, and its table stays the coordinator's."""
    lb = the_lab
    w = lb.watch("gw", ["sarw/lab/health/hololens-gw/gateway"])

    def rejected() -> dict[str, int]:
        last = w.frames()
        return dict(last[-1]["frame"]["rejected"]) if last else {}

    assert wait(lambda: bool(w.frames()), 10)
    before = rejected().get("version_jump", 0)
    peer = ["--mode", "peer", "--connect", ENDPOINTS["gw"], "--listen", "tcp/127.0.0.1:0"]
    done = lb.run("gw", forge("state_live", "--hologram", "apple", *peer))
    out = json.loads(done.stdout.splitlines()[-1])
    assert out["linked"] is True and out["epoch"] >= 0, done.stdout + done.stderr
    assert wait(lambda: rejected().get("version_jump", 0) > before, 15), rejected()


def test_a_gateway_connection_cannot_claim_for_another_human(the_lab: Lab) -> None:
    """From another host, over wss verified against the workspace CA, with
    h2's own token: a claim (and a release) for h1 is refused; one for h2 is
    granted, then released."""
    lb = the_lab
    tokens = json.loads((lb.certs / "tokens-hololens-gw.json").read_text())
    done = lb.run(
        "robot",
        [
            sys.executable,
            "-m",
            "tests.security.headset",
            f"wss://{ADDRESSES['gw']}:9090/?token={tokens['h2']}",
            str(lb.certs / "ca.pem"),
        ],
        timeout=90,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    got = json.loads(done.stdout.splitlines()[-1])
    assert got["claim_h1"]["result"] is False and "speaks for (h2)" in got["claim_h1"]["values"]["reason"]
    assert got["release_h1"]["result"] is False
    assert got["claim_h2"]["values"]["granted"] is True and got["release_h2"]["values"]["ok"] is True
