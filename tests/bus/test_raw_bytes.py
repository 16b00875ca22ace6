"""Raw bytes through the Bus interface, the same on both buses: what
``publish_bytes`` sends, ``subscribe_raw`` hands over undecoded with its
encoding, and typed subscribers decode (or reject) the same samples."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from sarw_edge.bus.base import Bus
from sarw_edge.bus.memory import MemoryNetwork
from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import encode, encoding_for
from sarw_edge.protocol.frames import Header, RosMessage
from sarw_testkit.procs import free_port, open_test_bus, wait_for, zenoh_router

WS = "raw"


@pytest.fixture(params=["memory", "zenoh"])
def pair(request: pytest.FixtureRequest) -> Iterator[tuple[Bus, Bus]]:
    if request.param == "memory":
        net = MemoryNetwork()
        yield net.endpoint(WS, "a"), net.endpoint(WS, "b")
        return
    port = free_port()
    with zenoh_router(port, WS), open_test_bus(port, WS) as a, open_test_bus(port, WS) as b:
        yield a, b


def test_raw_bytes_both_ways_with_their_encoding(pair: tuple[Bus, Bus]) -> None:
    a, b = pair
    raw: list[tuple[str, bytes, str | None]] = []
    typed: list[RosMessage] = []
    rejected: list[str] = []
    b.reject = lambda key, err: rejected.append(err.cause)
    b.subscribe_raw(keys.pattern(WS, "ros"), lambda k, d, e: raw.append((k, d, e)))
    b.subscribe(keys.pattern(WS, "ros"), lambda k, f: typed.append(f), RosMessage)
    frame = RosMessage(Header(source="dev/a"), "chatter", "std_msgs/String", '{"data":"hi"}')
    key = keys.key(WS, "ros", topic="chatter")
    data = encode(frame)

    def sent() -> bool:
        a.publish_bytes(key, data, encoding_for(frame))
        return bool(raw)

    assert wait_for(sent, 20, drain=b)  # the first samples may go before the route exists
    k, d, enc = raw[0]
    assert (k, d) == (key, data) and enc is not None and enc.endswith(f"sarw.{frame.SCHEMA}.v1")
    assert wait_for(lambda: bool(typed), 10, drain=b) and typed[0] == frame
    n = len(raw)
    a.publish_bytes(key, b"\xc1 not a frame")

    # copies of the first frame sent while the route formed may still arrive before it
    def bad() -> list[tuple[str, bytes, str | None]]:
        return [r for r in raw[n:] if r[1] == b"\xc1 not a frame"]

    assert wait_for(lambda: bool(bad()) and bool(rejected), 10, drain=b)
    # no encoding given: none of ours (zenoh reports its default, the memory bus None)
    assert "sarw." not in (bad()[0][2] or "")


def test_a_queued_raw_subscription_delivers_in_order_and_ends_with_its_undeclaration(pair: tuple[Bus, Bus]) -> None:
    """``queue``: Zenoh's thread pushes into a FIFO, a thread of the bus delivers from it."""
    import threading

    a, b = pair
    raw: list[bytes] = []
    sub = b.subscribe_raw(keys.pattern(WS, "ros"), lambda k, d, e: raw.append(d), queue=64)
    key = keys.key(WS, "ros", topic="chatter")
    assert wait_for(lambda: a.publish_bytes(key, b"route") or b"route" in raw, 20, drain=b)
    sent = [i.to_bytes(2, "little") * 100 for i in range(200)]  # more than the FIFO holds at once
    for data in sent:
        a.publish_bytes(key, data)
    assert wait_for(lambda: raw[-1:] == sent[-1:], 20, drain=b)
    assert [d for d in raw if d != b"route"] == sent
    sub.undeclare()
    assert wait_for(lambda: not any(t.name.startswith("fifo ") for t in threading.enumerate()), 5)
    a.publish_bytes(key, b"after")
    b.inbox.drain(timeout=0.2)
    assert b"after" not in raw
