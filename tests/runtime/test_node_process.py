"""A node under the process driver: real process, real Zenoh, bad input counted."""

from __future__ import annotations

import signal

from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame, Header, NodeHealth, RosMessage
from sarw_testkit.procs import (
    free_port,
    open_test_bus,
    process_log,
    sarw_edge,
    spawn_node,
    stop_process,
    wait_for,
    zenoh_router,
)

WS = "np"


def test_bad_frames_are_counted_in_health_and_node_keeps_running() -> None:
    port = free_port()
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:
        proc = spawn_node("echo", "e1", port, {"rate_hz": 20}, workspace=WS, device="d1", health_hz=5)
        try:
            health: list[NodeHealth] = []
            counters: list[Frame] = []
            bus.subscribe(keys.pattern(WS, "health"), lambda k, f: health.append(f), NodeHealth)
            bus.subscribe(keys.key(WS, "ros", topic="echo/e1"), lambda k, f: counters.append(f), RosMessage)
            assert wait_for(lambda: len(counters) >= 3, 30, drain=bus), process_log(proc)
            bad_key = keys.key(WS, "ros", topic="echo/intruder")
            for _ in range(3):
                bus.publish_bytes(bad_key, b"\x93\x01\x02\x03")  # msgpack, but not a frame
            bus.publish_bytes(bad_key, b"\xc1\xc1")  # not msgpack
            good = RosMessage(Header(1.0, "map", "d1/x", 1), "echo/intruder", "std_msgs/msg/Int64", '{"data": 1}')
            bus.publish(bad_key, good)

            def counted() -> bool:
                h = health[-1] if health else None
                return h is not None and sum(h.rejected.values()) >= 4 and h.counters.get("received", 0) >= 1

            assert wait_for(counted, 30, drain=bus), process_log(proc)
            h = health[-1]
            assert h.kind == "echo" and h.device_id == "d1" and h.node_id == "e1" and h.state == "running"
            assert len(h.rejected) >= 2  # counted per cause
            n = len(counters)
            assert wait_for(lambda: len(counters) >= n + 3, 30, drain=bus)  # still running
            assert proc.poll() is None
            assert "rejected input" in process_log(proc)  # logged, once per cause per interval
        finally:
            code = stop_process(proc, signal.SIGTERM)
        assert code == 0, process_log(proc)


def test_finished_node_exits_zero() -> None:
    port = free_port()
    with zenoh_router(port, WS):
        proc = spawn_node("echo", "once", port, {"rate_hz": 50, "finish_after": 5}, workspace=WS)
        try:
            proc.wait(30)
        finally:
            stop_process(proc, signal.SIGKILL)
        assert proc.returncode == 0, process_log(proc)
        assert "finished" in process_log(proc)


def test_user_mistakes_exit_2_without_traceback() -> None:
    for args, needle in [
        (["node", "no-such-kind", "--id", "x"], "unknown node kind"),
        (["node", "echo", "--id", "x", "--params", '{"rate": 1}'], "unknown field 'rate'"),
        (["node", "echo", "--id", "x", "--params", "{bad json"], "not JSON"),
        (["node", "echo", "--id", "bad id"], "id 'bad id'"),
    ]:
        r = sarw_edge(*args, "--connect", f"tcp/127.0.0.1:{free_port()}", timeout=60)
        assert r.returncode == 2, (args, r.stderr)
        assert "error:" in r.stderr and needle in r.stderr, r.stderr
        assert "Traceback" not in r.stderr
