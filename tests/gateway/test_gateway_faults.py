"""Abusive clients against gateway processes (``sarw-edge node gateway`` on a
zenoh router, two of them for what crosses between gateways): a pose with a
400-digit integer, JSON nested 100,000 deep, a client that stops reading
while 1 MB messages come at 40 Hz, one whose send buffer never drains, and
a 9.9 MB message from one gateway's client to another's. What is asserted
comes from the gateway itself: its health frames (rejections per cause,
queued bytes, connections dropped) and its log."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest
import roslibpy
from websockets.sync.client import ClientConnection, connect

from sarw_edge.bus.zenoh_bus import ZenohBus
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import HeadPose, NodeHealth
from sarw_testkit.procs import (
    free_port,
    kill_all,
    listening,
    open_test_bus,
    process_log,
    spawn_node,
    stop_process,
    wait_for,
    zenoh_router,
)
from sarw_testkit.rawws import RawClient
from tests.gateway.conftest import ros_client

WS = "faults"
MB = 1_000_000
CLIENT_QUEUE = 12 * 1024 * 1024


@dataclass
class World:
    bus: ZenohBus
    ws_a: int
    ws_b: int
    procs: list[Any]
    health: dict[str, list[NodeHealth]] = field(default_factory=dict)
    heads: list[HeadPose] = field(default_factory=list)

    def latest(self, node: str) -> NodeHealth | None:
        got = self.health.get(node)
        return got[-1] if got else None

    def wait(self, cond: Any, timeout: float = 20.0) -> bool:
        return wait_for(cond, timeout, drain=self.bus)


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    port = free_port()
    ws_a, ws_b = free_port(), free_port()
    params = {
        "headsets": [{"human_id": "alice"}],
        "client_queue_bytes": CLIENT_QUEUE,
        "total_queue_bytes": 64 * 1024 * 1024,
        "write_timeout_s": 1.5,
    }
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:
        procs = []
        try:
            procs.append(spawn_node("gateway", "gwa", port, {**params, "port": ws_a}, WS, health_hz=10))
            procs.append(spawn_node("gateway", "gwb", port, {**params, "port": ws_b}, WS, device="dev2"))
            w = World(bus, ws_a, ws_b, procs)
            bus.subscribe(keys.pattern(WS, "health"), lambda k, f: w.health.setdefault(f.node_id, []).append(f))
            bus.subscribe(keys.pattern(WS, "human.head"), lambda k, f: w.heads.append(f))
            for p, ws in zip(procs, (ws_a, ws_b), strict=True):
                assert w.wait(lambda ws=ws: listening(ws), 30), process_log(p)
            yield w
        finally:
            for p in procs:
                stop_process(p)
            kill_all()


ros = ros_client


def rejected(w: World, node: str, cause: str) -> int:
    h = w.latest(node)
    return h.rejected.get(cause, 0) if h is not None else 0


def test_a_pose_with_a_400_digit_integer_is_a_counted_rejection_and_the_connection_stays(world: World) -> None:
    w = world
    r = ros(w.ws_a)
    try:
        head = roslibpy.Topic(r, "/alice/head", "geometry_msgs/PoseStamped")
        for _ in range(3):
            head.publish(roslibpy.Message({"pose": {"position": {"x": 10**400}, "orientation": {"w": 1.0}}}))
        # refused where it comes in: it does not fit the type's float64
        assert w.wait(lambda: rejected(w, "gwa", "gateway:field_type") >= 3), w.latest("gwa")
        # the same connection goes on: a good pose arrives on zenoh
        head.publish(roslibpy.Message({"pose": {"position": {"x": 1.25}, "orientation": {"w": 1.0}}}))
        assert w.wait(lambda: any(h.pose.position[0] == 1.25 for h in w.heads))
        assert r.is_connected and w.procs[0].poll() is None
        assert all(h.pose.position[0] == 1.25 for h in w.heads)  # nothing else became a head pose
    finally:
        r.close()


def test_json_nested_100k_deep_is_refused_at_the_stated_depth(world: World) -> None:
    w = world
    deep = '{"op":"publish","topic":"/chatter","msg":{"data":' + "[" * 100_000 + "]" * 100_000 + "}}"
    just = (
        '{"op":"publish","topic":"/chatter","msg":{"data":' + "[" * 62 + "]" * 62 + "}}"
    )  # 64 levels (op, msg, 62 lists): taken
    with connect(f"ws://127.0.0.1:{w.ws_a}", max_size=None) as c:
        c.send(json.dumps({"op": "set_level", "level": "error"}))
        c.send(json.dumps({"op": "subscribe", "topic": "/chatter"}))
        c.send(deep)
        status = json.loads(c.recv(timeout=10))
        assert status["op"] == "status" and "nested at most 64 levels" in status["msg"]
        c.send(just)  # the connection is still up, and a message at the limit goes through
        echo = json.loads(c.recv(timeout=10))
        assert echo["op"] == "publish" and echo["topic"] == "/chatter"
    assert w.wait(lambda: rejected(w, "gwa", "gateway:too_deep") >= 1)
    assert "Traceback" not in process_log(w.procs[0])


class Reader:
    """A client subscribed to a topic that reads everything, on a thread."""

    def __init__(self, ws: ClientConnection, topic: str) -> None:
        self.got = 0
        self.ws = ws
        self.ws.send(json.dumps({"op": "subscribe", "topic": topic}))
        self.stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop:
            try:
                self.ws.recv(timeout=0.2)
                self.got += 1
            except TimeoutError:
                continue
            except Exception:
                return

    def close(self) -> None:
        self.stop = True
        self.thread.join(5)


def test_clients_that_stop_reading_are_dropped_and_the_queued_bytes_stay_bounded(world: World) -> None:
    w = world
    big = RawClient(w.ws_a)  # 1 MB at 40 Hz, never read: falls behind
    big.send({"op": "subscribe", "topic": "/big"})
    stuck = RawClient(w.ws_a)  # 40 kB at 20 Hz, never read: not behind yet, but nothing drains
    stuck.send({"op": "subscribe", "topic": "/medium"})
    with (
        connect(f"ws://127.0.0.1:{w.ws_a}", max_size=None) as rws,
        connect(f"ws://127.0.0.1:{w.ws_a}", max_size=None) as pub,
    ):
        reader = Reader(rws, "/big")
        try:
            _flood(w, pub, reader)
        finally:
            reader.close()
            big.close()
            stuck.close()


def _flood(w: World, pub: ClientConnection, reader: Reader) -> None:
    """1 MB on /big at 40 Hz and 40 kB on /medium at 20 Hz, until both slow clients are gone."""
    blob, mid = "x" * MB, "m" * 40_000
    before = w.latest("gwa")
    behind0 = before.counters.get("behind_closed", 0.0) if before else 0.0
    timeouts0 = before.counters.get("write_timeouts", 0.0) if before else 0.0
    time.sleep(0.3)
    peak = 0.0
    t0 = time.monotonic()
    i = 0
    while time.monotonic() - t0 < 25.0:  # a loaded machine takes longer to fill a client's bytes
        pub.send(json.dumps({"op": "publish", "topic": "/big", "msg": {"data": blob, "i": i}}))
        if i % 2 == 0:
            pub.send(json.dumps({"op": "publish", "topic": "/medium", "msg": {"data": mid}}))
        i += 1
        w.bus.inbox.drain(timeout=0.025)  # about 40 Hz
        h = w.latest("gwa")
        if h is not None:
            peak = max(peak, h.counters["queued_bytes"])
            done = h.counters.get("behind_closed", 0) > behind0 and h.counters.get("write_timeouts", 0) > timeouts0
            if done:
                break
    h = w.latest("gwa")
    assert h is not None
    # the one that fell behind was closed, with the reason in the log
    assert h.counters["behind_closed"] > behind0, h.counters
    assert "fell behind" in process_log(w.procs[0])
    # the one whose buffer never drained was dropped by the write-progress timeout
    assert h.counters["write_timeouts"] > timeouts0, h.counters
    assert "nothing written for" in process_log(w.procs[0])
    # the gateway's own count of queued bytes never went past the bounds (+ one message)
    assert 0 < peak <= CLIENT_QUEUE + 2 * MB, peak
    assert reader.got >= 5  # the reading client kept getting them
    assert w.wait(lambda: (lat := w.latest("gwa")) is not None and lat.counters["queued_bytes"] < 2 * MB)


def test_a_99_mb_message_crosses_from_one_gateway_to_another(world: World) -> None:
    w = world
    got: list[int] = []
    with (
        connect(f"ws://127.0.0.1:{w.ws_b}", max_size=None) as sub,
        connect(f"ws://127.0.0.1:{w.ws_a}", max_size=None) as pub,
    ):
        sub.send(json.dumps({"op": "subscribe", "topic": "/huge"}))
        text = "h" * 9_900_000
        deadline = time.monotonic() + 30
        while not got and time.monotonic() < deadline:  # until gateway b's subscription is known to the router
            pub.send(json.dumps({"op": "publish", "topic": "/huge", "msg": {"data": text}}))
            try:
                m = json.loads(sub.recv(timeout=2))
                got.append(len(m["msg"]["data"]))
            except TimeoutError:
                continue
    assert got == [9_900_000]
    assert rejected(w, "gwb", "limit:msg_json") == 0
