"""The secure lab profile on three hosts (network namespaces), for the tests
across hosts: ``deploy/lab``'s coordinator, robot and gateway device files
(their zenoh, role and security sections as shipped) with a compact game's
nodes, certificates made by ``sarw-edge certs``, one ``sarw-edge up`` per
host, and watchers (``tests/security/watch.py``) that record what reaches a
host."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sarw_edge.apps.study.layout import device_file
from sarw_edge.runtime.device import node_endpoint
from sarw_edge.workspace.files import load_scenario
from sarw_testkit.netns import Hosts
from sarw_testkit.procs import REPO, process_log, spawn, stop_process

SCENARIO = "compact-1h1r"
ADDRESSES = {"coord": "192.0.2.1", "robot": "192.0.2.2", "gw": "192.0.2.3", "intruder": "192.0.2.9"}
FILES = {"coord": "coordinator", "robot": "robot", "gw": "gateway"}
#: which host runs which node kinds of the game
PLACES = {
    "coord": {"coordinator", "game-referee"},
    "robot": {"alignment", "vpt-worker", "sim-robot", "robot-agent"},
    "gw": {"sim-headset", "sim-human", "gateway"},
}
#: each device's loopback endpoint (its file's, as shipped), in its own namespace
ENDPOINTS = {
    host: node_endpoint(
        tuple(yaml.safe_load((REPO / "deploy" / "lab" / f"{name}.yaml").read_text())["zenoh"]["listen"])
    )
    for host, name in FILES.items()
}
ENDPOINT = ENDPOINTS["coord"]
COORD_TLS = "tls/192.0.2.1:7447"
#: what the game watcher, started before the robot's and the gateway's devices, records
GAME_KEYS = ("sarw/lab/game/events", "sarw/lab/coord/ownership/*")
#: the referee's wait once the holograms are in place: every device's nodes are
#: running by then, even on a loaded machine, so the robot plays from the start
START_DELAY_S = 12.0


def game_nodes(tmp: Path) -> dict[str, list[dict[str, Any]]]:
    """The live game's nodes (as ``sarw-edge sim device`` writes them), split by host."""
    sc = load_scenario(SCENARIO)
    nodes = device_file(sc, SCENARIO, workspace="lab", alignment=False, time_limit_s=300.0)["nodes"]
    out: dict[str, list[dict[str, Any]]] = {h: [] for h in PLACES}
    for n in nodes:
        n.pop("stop_device_on_exit", None)  # the devices stay up for the attacks after the game
        if n["kind"] == "coordinator":
            n["params"]["db"] = str(tmp / "coordinator.sqlite")
        if n["kind"] == "vpt-worker":
            n["replicas"] = 1
        if n["kind"] == "game-referee":
            n["params"]["start_delay_s"] = START_DELAY_S
        host = next(h for h, kinds in PLACES.items() if n["kind"] in kinds)
        out[host].append(n)
    out["gw"].append(
        {
            "id": "gateway",
            "kind": "gateway",
            "params": {
                "host": ADDRESSES["gw"],
                "port": 9090,
                "headsets": [{"human_id": "h1"}, {"human_id": "h2"}],
                "tokens_file": str(tmp / "certs" / "tokens-hololens-gw.json"),
                "tls_cert": str(tmp / "certs" / "hololens-gw.pem"),
                "tls_key": str(tmp / "certs" / "hololens-gw.key"),
            },
        }
    )
    return out


def write_files(tmp: Path) -> dict[str, Path]:
    """The deploy/lab files with the game's nodes, in ``tmp`` (certificates in tmp/certs)."""
    nodes = game_nodes(tmp)
    paths = {}
    for host, name in FILES.items():
        data = yaml.safe_load((REPO / "deploy" / "lab" / f"{name}.yaml").read_text())
        data.pop("settings", None)  # the lab's robot, camera and game: the compact game's nodes set their own
        data["nodes"] = nodes[host]
        path = tmp / f"{name}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        paths[host] = path
    return paths


def sarw(*args: str) -> list[str]:
    return [sys.executable, "-m", "sarw_edge", *args]


@dataclass
class Watch:
    """A watcher process on a host; ``lines()`` what it printed so far."""

    proc: subprocess.Popen[bytes]

    def lines(self) -> list[dict[str, Any]]:
        out = []
        for line in process_log(self.proc).splitlines():
            with contextlib.suppress(ValueError):
                obj = json.loads(line)
                if isinstance(obj, dict):
                    out.append(obj)
        return out

    def frames(self, pred: Callable[[dict[str, Any]], bool] = lambda o: True) -> list[dict[str, Any]]:
        return [o for o in self.lines() if "frame" in o and pred(o)]

    def ready(self) -> bool:
        return any(o.get("ready") for o in self.lines())


@dataclass
class Lab:
    hosts: Hosts
    tmp: Path
    files: dict[str, Path]
    certs: Path
    devices: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    procs: list[subprocess.Popen[bytes]] = field(default_factory=list)
    #: on the coordinator's host from before the game can start: its events and ownership
    game: Watch | None = None

    def spawn(self, host: str, argv: Sequence[str], name: str) -> subprocess.Popen[bytes]:
        proc = spawn(self.hosts.cmd(host, argv), name)
        self.procs.append(proc)
        return proc

    def run(self, host: str, argv: Sequence[str], timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        return subprocess.run(
            self.hosts.cmd(host, argv), cwd=self.tmp, env=env, capture_output=True, text=True, timeout=timeout
        )

    def watch(self, host: str, keyexprs: Sequence[str], *flags: str) -> Watch:
        argv = [sys.executable, "-m", "tests.security.watch", *keyexprs, *flags]
        if "--connect" not in flags:
            argv += ["--connect", ENDPOINTS[host]]
        w = Watch(self.spawn(host, argv, f"watch-{host}"))
        assert wait(w.ready, 30), process_log(w.proc)
        return w

    def log(self, host: str) -> str:
        return process_log(self.devices[host])

    def logs(self, tail: int = 4000) -> str:
        """The end of every device's log, each under its host's name: what a failed assertion shows."""
        return "".join(f"\n== {host}\n{self.log(host)[-tail:]}" for host in self.devices)

    def stop(self, proc: subprocess.Popen[bytes]) -> None:
        stop_process(proc)
        if proc in self.procs:
            self.procs.remove(proc)


def wait(cond: Callable[[], bool], timeout: float, interval: float = 0.2) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(interval)
    return cond()


@contextlib.contextmanager
def lab(tmp: Path) -> Iterator[Lab]:
    files = write_files(tmp)
    done = subprocess.run(sarw("certs", *map(str, files.values())), cwd=tmp, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    with Hosts(ADDRESSES) as hosts:
        the_lab = Lab(hosts, tmp, files, tmp / "certs")
        try:
            for host in ("coord", "robot", "gw"):
                proc = spawn(hosts.cmd(host, sarw("up", str(files[host]), "--grace", "2")), f"up-{host}")
                the_lab.devices[host] = proc
                up = wait(lambda proc=proc: "up: zenoh" in process_log(proc) or proc.poll() is not None, 60)  # type: ignore[misc]
                assert up and proc.poll() is None, f"{host}: {process_log(proc)[-3000:]}"
                if host == "coord":  # before the referee's start delay is over: no event missed
                    the_lab.game = the_lab.watch("coord", GAME_KEYS)
            yield the_lab
        finally:
            for proc in [*the_lab.procs, *the_lab.devices.values()]:
                with contextlib.suppress(Exception):
                    if proc.poll() is None:
                        proc.send_signal(signal.SIGTERM)
            for proc in [*the_lab.procs, *the_lab.devices.values()]:
                stop_process(proc, timeout=8)
