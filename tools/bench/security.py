"""The cost of the secure profile, and how a partitioned robot recovers.

    .venv/bin/python tools/bench/security.py [--seconds 6] [--only bus|e2e|partition]

Needs root (network namespaces, as the tests across hosts): three hosts
(coordinator 192.0.2.1, robot 192.0.2.2, gateway 192.0.2.3) on a switch,
each with its own router; the same run measures the insecure profile (plain
TCP between the routers, no access rules) and the secure one (TLS with
mutual authentication by the workspace CA, the default-deny rules computed
from the device files). Prints one JSON object per line:

* ``bus_latency_p99_us``: a RobotPose from a session on the robot's host to
  one on the coordinator's host and back (a HologramStates, the coordinator's
  answer to it), half the round trip; each session joins its own device's
  router over loopback, the routers are linked across the switch. Baseline:
  the insecure profile; ``ratio`` = plain / secure (above 1 would be faster).
* ``e2e_move_p99_ms``: a hologram held by the robot (a session on the robot's
  host) moved at 100 Hz, through the coordinator node on its host, to a
  headset client of the gateway node on the gateway's host, which sees the
  new pose. Times are CLOCK_MONOTONIC, shared by every namespace.
* ``partition_lease_end_ms`` / ``partition_reclaim_ms``: the secure lab game
  (sarw_testkit/lab.py); while the robot holds a hologram its host is cut
  off for 10 s: from the cut to the coordinator's release of its lease, and
  from the heal to its next grant.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from sarw_edge.bus.zenoh_bus import ZenohSettings, open_bus
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    AgentKind,
    Header,
    HologramMove,
    HologramStates,
    OwnershipClaim,
    OwnershipGrant,
    Pose,
    RobotPose,
)
from sarw_edge.security.certs import CertDir
from sarw_edge.security.policy import access_control
from sarw_edge.security.profile import load_policy, tls_section
from sarw_testkit.lab import ADDRESSES, lab, wait, write_files
from sarw_testkit.netns import Hosts, available
from sarw_testkit.procs import process_log, spawn, stop_process

REPO = Path(__file__).resolve().parents[2]

WS = "lab"
DEVICE = {"coord": "coordinator", "robot": "robot1", "gw": "hololens-gw"}
PING = keys.key(WS, "robot.pose", robot_id="r1")
PONG = keys.key(WS, "holograms.state")
#: (router port on loopback, port between hosts) per profile
PORTS = {"secure": (7447, 7447), "plain": (7448, 7448)}


def line(name: str, value: float, unit: str, **extra: Any) -> None:
    print(json.dumps({"name": name, "value": round(value, 3), "unit": unit, **extra}), flush=True)


def me(*args: str) -> list[str]:
    return [sys.executable, str(Path(__file__).resolve()), *args]


# --------------------------------------------------------------------------- roles run inside a host


def router_settings(host: str, profile: str, certs: str) -> ZenohSettings:
    local, remote = PORTS[profile]
    proto = "tls" if profile == "secure" else "tcp"
    listen = [f"tcp/127.0.0.1:{local}"]
    connect: list[str] = []
    if host == "coord":
        listen.append(f"{proto}/{ADDRESSES['coord']}:{remote}")
    else:
        connect.append(f"{proto}/{ADDRESSES['coord']}:{remote}")
    cfg: tuple[str, ...] = ()
    if profile == "secure":
        cd = CertDir(certs)
        acl = access_control(load_policy(cd), DEVICE[host])
        cfg = (
            "transport/link/tls:" + json.dumps(tls_section(cd, DEVICE[host])),
            "access_control:" + json.dumps(acl),
        )
    return ZenohSettings(mode="router", listen=tuple(listen), connect=tuple(connect), multicast_scouting=False, cfg=cfg)


def local(profile: str) -> ZenohSettings:
    port = PORTS[profile][0]
    return ZenohSettings(mode="client", connect=(f"tcp/127.0.0.1:{port}",), multicast_scouting=False)


def role_router(host: str, profile: str, certs: str) -> None:
    with open_bus(WS, router_settings(host, profile, certs)):
        print("ready", flush=True)
        signal.sigwait({signal.SIGTERM, signal.SIGINT})


def role_responder(profile: str) -> None:
    """On the coordinator's host: answer each ping with a HologramStates."""
    with open_bus(WS, local(profile)) as bus:
        pub = bus.session.declare_publisher(PONG)
        from sarw_edge.protocol.codec import encode

        def on_ping(key: str, f: RobotPose) -> None:
            pub.put(encode(HologramStates(Header(source="coordinator/bench", seq=f.header.seq), [])))

        bus.subscribe(PING, on_ping, RobotPose)
        print("ready", flush=True)
        while True:
            bus.inbox.drain(timeout=0.5)


def role_pinger(profile: str, n: int) -> None:
    """On the robot's host: ping-pong ``n`` times, print half round trips (us)."""
    with open_bus(WS, local(profile)) as bus:
        got: list[int] = []
        bus.subscribe(PONG, lambda k, f: got.append(f.header.seq), HologramStates)
        deadline = time.monotonic() + 30
        while not got and time.monotonic() < deadline:
            bus.publish(PING, RobotPose(Header(seq=0), "r1", Pose()))
            bus.inbox.drain(timeout=0.2)
        if not got:
            raise SystemExit("no pong")
        time.sleep(0.3)
        bus.inbox.drain(timeout=0.05)
        out = []
        for i in range(1, n + 1):
            got.clear()
            t0 = time.perf_counter_ns()
            bus.publish(PING, RobotPose(Header(seq=i), "r1", Pose()))
            while i not in got:
                bus.inbox.drain(timeout=1.0)
                if time.perf_counter_ns() - t0 > 5e9:
                    raise SystemExit("pong lost")
            out.append((time.perf_counter_ns() - t0) / 2000.0)
        print(json.dumps(out[n // 10 :]), flush=True)


def role_mover(profile: str, seconds: float) -> None:
    """On the robot's host: hold h1 as r1, move it at 100 Hz, print send times."""
    with open_bus(WS, local(profile)) as bus:
        token = keys.key(WS, "live", device_id="robot1", node_id="bench", incarnation="b1")
        bus.declare_token(token)
        time.sleep(0.5)
        claim = OwnershipClaim(Header(), "h1", "r1", AgentKind.ROBOT, token)
        ckey = keys.key(WS, "coord.claim", hologram_id="h1", agent_id="r1")
        for _ in range(200):
            if any(isinstance(f, OwnershipGrant) for _, f in bus.query(ckey, claim, timeout=1.0)):
                break
            time.sleep(0.1)
        else:
            raise SystemExit("claim not granted")
        print("granted", flush=True)
        time.sleep(3.0)  # the headset subscribes meanwhile
        key = keys.key(WS, "hologram.move", hologram_id="h1", agent_id="r1")
        sent = {}
        t0 = time.monotonic()
        for i in range(int(seconds * 100)):
            x = round(1.0 + i * 1e-3, 6)
            sent[x] = time.monotonic()
            bus.publish(key, HologramMove(Header(), "h1", "r1", Pose((x, 0.5, 0.8))))
            time.sleep(max(0.0, t0 + (i + 1) / 100 - time.monotonic()))
        print(json.dumps(sent), flush=True)
        time.sleep(1.0)


def role_headset(port: int, seconds: float) -> None:
    """On the gateway's host: a rosbridge client; print when each pose came."""
    from websockets.asyncio.client import connect

    async def go() -> dict[str, float]:
        seen: dict[str, float] = {}
        async with connect(f"ws://127.0.0.1:{port}/", open_timeout=30) as c:
            await c.send(json.dumps({"op": "subscribe", "topic": "/h1/hologram/h1"}))
            print("ready", flush=True)
            end = time.monotonic() + seconds
            with contextlib.suppress(TimeoutError):
                while time.monotonic() < end:
                    m = await asyncio.wait_for(c.recv(), max(0.1, end - time.monotonic()))
                    x = round(json.loads(m)["msg"]["pose"]["position"]["x"], 6)
                    seen.setdefault(str(x), time.monotonic())
        return seen

    print(json.dumps(asyncio.run(go())), flush=True)


# --------------------------------------------------------------------------- the run


def last_json(proc: subprocess.Popen[bytes]) -> Any:
    for ln in reversed(process_log(proc).splitlines()):
        with contextlib.suppress(ValueError):
            return json.loads(ln)
    raise SystemExit(f"no result: {process_log(proc)[-2000:]}")


def wait_line(proc: subprocess.Popen[bytes], text: str, timeout: float = 60.0) -> None:
    if not wait(lambda: text in process_log(proc) or proc.poll() is not None, timeout):
        raise SystemExit(f"timed out waiting for {text!r}: {process_log(proc)[-2000:]}")
    if text not in process_log(proc):
        raise SystemExit(process_log(proc)[-3000:])


def node(hosts: Hosts, host: str, profile: str, kind: str, node_id: str, params: dict[str, Any]) -> list[str]:
    return hosts.cmd(
        host,
        [
            sys.executable,
            "-m",
            "sarw_edge",
            "node",
            kind,
            "--id",
            node_id,
            "--workspace",
            WS,
            "--device",
            DEVICE[host],
            "--params",
            json.dumps(params),
            "-m",
            "peer",
            "--connect",
            f"tcp/127.0.0.1:{PORTS[profile][0]}",
            "--listen",
            "tcp/127.0.0.1:0",
            "--no-multicast-scouting",
        ],
    )


def run_profile(hosts: Hosts, certs: str, profile: str, what: set[str], seconds: float) -> dict[str, Any]:
    procs: list[subprocess.Popen[bytes]] = []

    def start(argv: list[str], name: str, ready: str | None = "ready") -> subprocess.Popen[bytes]:
        p = spawn(argv, name)
        procs.append(p)
        if ready:
            wait_line(p, ready)
        return p

    out: dict[str, Any] = {}
    try:
        for host in ("coord", "robot", "gw"):
            start(hosts.cmd(host, me("--role", "router", "--host", host, "--profile", profile, "--certs", certs)), "r")
        time.sleep(2.0)
        if "bus" in what:
            start(hosts.cmd("coord", me("--role", "responder", "--profile", profile)), "responder")
            pinger = start(hosts.cmd("robot", me("--role", "pinger", "--profile", profile, "--n", "3000")), "p", None)
            pinger.wait(300)
            out["bus"] = last_json(pinger)
        if "e2e" in what:
            holo = {"holograms": [{"id": "h1", "model": "tomato"}], "keepalive_hz": 1}
            start(node(hosts, "coord", profile, "coordinator", "coordinator", holo), "coord", "running")
            port = 9090 if profile == "secure" else 9091
            gw = {"host": "127.0.0.1", "port": port, "headsets": [{"human_id": "h1"}]}
            start(node(hosts, "gw", profile, "gateway", "gateway", gw), "gw", "running")
            time.sleep(2.0)
            mover = start(
                hosts.cmd("robot", me("--role", "mover", "--profile", profile, "--seconds", str(seconds))),
                "m",
                "granted",
            )
            headset = start(
                hosts.cmd("gw", me("--role", "headset", "--port", str(port), "--seconds", str(seconds + 4))), "h"
            )
            mover.wait(120)
            headset.wait(120)
            sent, seen = last_json(mover), last_json(headset)
            lat = [(seen[str(x)] - t) * 1e3 for x, t in ((float(k), v) for k, v in sent.items()) if str(x) in seen]
            out["e2e"] = lat[len(lat) // 10 :]
    finally:
        for p in procs:
            stop_process(p, timeout=5)
    return out


def bench_partition() -> None:
    with tempfile.TemporaryDirectory() as tmp, lab(Path(tmp)) as lb:
        w = lb.watch("coord", ["sarw/lab/game/events", "sarw/lab/coord/ownership/*"])
        frames = lambda: [o for o in w.frames() if "/coord/ownership/" in o["key"]]  # noqa: E731

        def robot_holds() -> bool:
            last: dict[str, dict[str, Any]] = {}
            for o in frames():
                last[o["frame"]["hologram_id"]] = o["frame"]
            return any(f["header"]["schema"] == "ownership_grant" and f["agent_id"] == "r1" for f in last.values())

        if not wait(robot_holds, 180):
            raise SystemExit("the robot never held a hologram")
        cut = time.time()
        lb.hosts.partition("robot")
        released = lambda: [  # noqa: E731
            o["t"] for o in frames() if o["frame"]["header"]["schema"] == "ownership_release" and o["t"] > cut
        ]
        wait(lambda: bool(released()), 10)
        time.sleep(max(0.0, cut + 10.0 - time.time()))
        lb.hosts.heal("robot")
        healed = time.time()
        grants = lambda: [  # noqa: E731
            o["t"]
            for o in frames()
            if o["t"] > healed
            and o["frame"]["header"]["schema"] == "ownership_grant"
            and o["frame"]["agent_id"] == "r1"
        ]
        wait(lambda: bool(grants()), 60)
        if released():
            line("partition_lease_end_ms", (min(released()) - cut) * 1e3, "ms", link_lease_ms=1000)
        if grants():
            line("partition_reclaim_ms", (min(grants()) - healed) * 1e3, "ms", partition_s=10)


def summary(name: str, secure: list[float], plain: list[float], unit: str) -> None:
    s99, p99 = float(np.percentile(secure, 99)), float(np.percentile(plain, 99))
    line(
        name,
        s99,
        unit,
        baseline=round(p99, 3),
        ratio=round(p99 / s99, 3),
        p50=round(float(np.median(secure)), 3),
        baseline_p50=round(float(np.median(plain)), 3),
        n=len(secure),
        profile="TLS + mTLS + access rules; baseline plain TCP, no rules",
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--role", default="main")
    ap.add_argument("--host", default="")
    ap.add_argument("--profile", default="secure", choices=sorted(PORTS))
    ap.add_argument("--certs", default="")
    ap.add_argument("--n", type=int, default=3000)
    ap.add_argument("--port", type=int, default=0)
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--only", choices=["bus", "e2e", "partition"])
    args = ap.parse_args()
    roles = {
        "router": lambda: role_router(args.host, args.profile, args.certs),
        "responder": lambda: role_responder(args.profile),
        "pinger": lambda: role_pinger(args.profile, args.n),
        "mover": lambda: role_mover(args.profile, args.seconds),
        "headset": lambda: role_headset(args.port, args.seconds),
    }
    if args.role in roles:
        roles[args.role]()
        return
    why = available()
    if why is not None:
        raise SystemExit(f"error: {why}")
    what = {args.only} if args.only else {"bus", "e2e", "partition"}
    if what & {"bus", "e2e"}:
        with tempfile.TemporaryDirectory() as tmp:
            files = write_files(Path(tmp))
            done = subprocess.run(
                [sys.executable, "-m", "sarw_edge", "certs", *map(str, files.values())], capture_output=True, text=True
            )
            if done.returncode != 0:
                raise SystemExit(done.stderr)
            with Hosts({h: ADDRESSES[h] for h in ("coord", "robot", "gw")}) as hosts:
                # alternate the profiles so a drift of the machine's load hits both
                res: dict[str, dict[str, list[float]]] = {"secure": {}, "plain": {}}
                for profile in ("plain", "secure", "plain", "secure"):
                    got = run_profile(hosts, str(Path(tmp) / "certs"), profile, what & {"bus", "e2e"}, args.seconds / 2)
                    for k, v in got.items():
                        res[profile].setdefault(k, []).extend(v)
        if "bus" in what:
            summary("bus_latency_p99_us", res["secure"]["bus"], res["plain"]["bus"], "us")
        if "e2e" in what:
            summary("e2e_move_p99_ms", res["secure"]["e2e"], res["plain"]["e2e"], "ms")
    if "partition" in what:
        bench_partition()


if __name__ == "__main__":
    main()
