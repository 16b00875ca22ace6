"""A Foxglove WebSocket client for tests and benchmarks (the ``websockets``
package speaking the sdk's subprotocol), and the live game they watch."""

from __future__ import annotations

import json
import struct
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from websockets.sync.client import connect

from sarw_edge.apps.study.layout import CAMERA_MOUNT, device_file
from sarw_edge.workspace.files import load_scenario
from sarw_testkit.procs import endpoint

SUBPROTOCOL = "foxglove.sdk.v1"


@dataclass
class ViewClient:
    """A Foxglove WebSocket client: subscribes to ``topics`` as they are
    advertised and keeps (arrival time, topic, message) of each."""

    url: str
    topics: tuple[str, ...]
    got: list[tuple[float, str, dict[str, Any]]] = field(default_factory=list)
    advertised: dict[int, dict[str, Any]] = field(default_factory=dict)
    stop: threading.Event = field(default_factory=threading.Event)
    error: BaseException | None = None

    def run(self) -> None:
        try:
            deadline = time.monotonic() + 60
            while True:  # the server may not listen yet
                try:
                    conn = connect(self.url, subprotocols=[SUBPROTOCOL], open_timeout=20)  # type: ignore[list-item]
                    break
                except OSError:
                    if time.monotonic() > deadline or self.stop.wait(0.2):
                        raise
            with conn as ws:
                assert ws.subprotocol == SUBPROTOCOL
                subs: dict[int, str] = {}
                while not self.stop.is_set():
                    try:
                        msg = ws.recv(timeout=0.2)
                    except TimeoutError:
                        continue
                    if isinstance(msg, str):
                        doc = json.loads(msg)
                        if doc.get("op") == "advertise":
                            new = []
                            for ch in doc["channels"]:
                                self.advertised[ch["id"]] = ch
                                if ch["topic"] in self.topics:
                                    sid = len(subs) + 1
                                    subs[sid] = ch["topic"]
                                    new.append({"id": sid, "channelId": ch["id"]})
                            if new:
                                ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                    elif msg[:1] == b"\x01":  # message data: opcode, subscription id, log time, payload
                        sid, _t = struct.unpack("<IQ", msg[1:13])
                        self.got.append((time.monotonic(), subs[sid], json.loads(msg[13:])))
        except BaseException as err:
            self.error = err

    def owners(self) -> set[str]:
        return {
            dict((kv["key"], kv["value"]) for kv in e["metadata"])["owner"]
            for _t, topic, m in self.got
            if topic == "/scene/holograms"
            for e in m["entities"]
        } - {""}


def live_game_device(port: int, workspace: str, view_port: int = 0, scenario: str = "compact-1h1r") -> dict[str, Any]:
    """A device file (a mapping) that plays one game live with the
    augmentation nodes on (clouds and images, as ``deploy/sim.yaml``) and,
    with ``view_port``, a ``view`` node."""
    dev = device_file(load_scenario(scenario), scenario, listen=endpoint(port), workspace=workspace)
    mount = list(CAMERA_MOUNT)
    dev["nodes"] += [
        {
            "id": "augment-cloud",
            "kind": "augment-cloud",
            "params": {"robot_id": "r1", "sample_count": 512, "camera_mount": mount},
        },
        {
            "id": "augment-image",
            "kind": "augment-image",
            "params": {"robot_id": "r1", "sample_count": 1024, "camera_mount": mount},
        },
    ]
    if view_port:
        dev["nodes"].append({"id": "view", "kind": "view", "params": {"port": view_port}})
    return dev


def record_command(workspace: str, port: int, out: Any, *extra: str) -> list[str]:
    """``sarw-edge record`` of ``workspace`` into ``out``, a client of the router on ``port``."""
    cmd = [sys.executable, "-m", "sarw_edge", "record", "-w", workspace, "-o", str(out), "-e", endpoint(port)]
    return [*cmd, "--no-progress", *extra]


def replay_command(path: Any, workspace: str, port: int, *extra: str) -> list[str]:
    """``sarw-edge replay`` of ``path`` into ``workspace``, a client of the router on ``port``."""
    cmd = [sys.executable, "-m", "sarw_edge", "replay", str(path), "-w", workspace, "-e", endpoint(port)]
    return [*cmd, "--no-progress", *extra]
