"""ZenohBus between real sessions on 127.0.0.1: pub/sub, queries, liveliness, close."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from sarw_edge.bus.base import Deferred
from sarw_edge.bus.zenoh_bus import ZenohBus, ZenohSettings, open_bus, settings_from_flags
from sarw_edge.errors import BusError, ConfigError, DecodeError, ProtocolError, ValidationError
from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import encode
from sarw_edge.protocol.frames import Frame, Header, HeadPose, NodeHealth, Pose, RosMessage
from sarw_testkit.procs import free_port, open_test_bus, wait_for, zenoh_router

WS = "bt"


def ros(topic: str, n: int = 1) -> RosMessage:
    return RosMessage(Header(1.0, "map", "dev/t", n), topic, "std_msgs/msg/Int64", f'{{"data": {n}}}')


@pytest.fixture(scope="module")
def net() -> Iterator[tuple[ZenohBus, ZenohBus]]:
    port = free_port()
    with zenoh_router(port, WS), open_test_bus(port, WS) as a, open_test_bus(port, WS, mode="peer") as b:
        yield a, b


class Server:
    """Drain a bus's inbox on a thread (the node thread of a queryable)."""

    def __init__(self, bus: ZenohBus) -> None:
        self.bus = bus
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)

    def run(self) -> None:
        while not self.stop.is_set():
            self.bus.inbox.drain(timeout=0.02)

    def __enter__(self) -> Server:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join()


def test_publish_subscribe_typed(net: tuple[ZenohBus, ZenohBus]) -> None:
    a, b = net
    got: list[tuple[str, Frame]] = []
    sub = b.subscribe(f"sarw/{WS}/ros/pubsub/**", lambda k, f: got.append((k, f)), RosMessage)
    try:
        key = keys.key(WS, "ros", topic="pubsub/x")
        frames = [ros("pubsub/x", i) for i in range(1, 6)]
        # publish until the route exists, then the real five
        assert wait_for(lambda: (a.publish(key, ros("pubsub/x", 0)), bool(got))[1], 20, drain=b)
        for f in frames:
            a.publish(key, f)
        real = lambda: [f for _, f in got if f.header.seq > 0]  # noqa: E731  (seq 0: warm-up frames)
        assert wait_for(lambda: len(real()) >= 5, 20, drain=b)
        assert real() == frames and {k for k, _ in got} == {key}
    finally:
        sub.undeclare()


def test_bad_frames_are_rejected_not_delivered(net: tuple[ZenohBus, ZenohBus]) -> None:
    a, b = net
    got: list[Frame] = []
    rejected: list[tuple[str, ProtocolError]] = []
    b.reject = lambda k, e: rejected.append((k, e))
    sub = b.subscribe(f"sarw/{WS}/ros/bad/**", lambda k, f: got.append(f), RosMessage)
    try:
        key = keys.key(WS, "ros", topic="bad/x")
        assert wait_for(lambda: (a.publish_bytes(key, b"\xc1"), bool(rejected))[1], 20, drain=b)
        wait_for(lambda: False, 0.2, drain=b)  # let the warm-up frames in flight land
        rejected.clear()
        a.publish_bytes(key, b"not msgpack \xc1")
        a.publish(keys.key(WS, "ros", topic="bad/y"), ros("bad/other"))  # topic disagrees with the key
        hp = HeadPose(Header(1.0, "map", "dev/t", 1), "h1", Pose((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.0)))
        a.publish(key, hp)  # not the expected type
        a.publish(key, ros("bad/x"))
        assert wait_for(lambda: len(rejected) >= 3 and len(got) >= 1, 20, drain=b)
        assert isinstance(rejected[0][1], DecodeError)
        assert rejected[1][1].cause == "key_id"
        assert rejected[2][1].field == "header.schema" or "head_pose" in str(rejected[2][1])
        assert got == [ros("bad/x")]
    finally:
        sub.undeclare()
        b.reject = lambda k, e: None


def test_query_and_request_collect_every_reply(net: tuple[ZenohBus, ZenohBus]) -> None:
    a, b = net
    base = f"sarw/{WS}/ros/q"
    seen: list[Frame | None] = []

    def answer(name: str):  # type: ignore[no-untyped-def]
        def handler(key: str, payload: Frame | None) -> list[tuple[str, Frame]]:
            seen.append(payload)
            return [(keys.key(WS, "ros", topic=f"q/{name}"), ros(f"q/{name}"))]

        return handler

    q1 = a.declare_queryable(f"{base}/one", answer("one"))
    q2 = a.declare_queryable(f"{base}/two", answer("two"))
    try:
        with Server(a):
            assert wait_for(lambda: len(b.query(f"{base}/*", timeout=1.0)) == 2, 20)
            assert sorted(k for k, _ in b.query(f"{base}/*")) == [f"{base}/one", f"{base}/two"]
            # a payload is decoded and checked against the (concrete) key of the query
            replies = b.query(f"{base}/one", ros("q/one", 9), timeout=2.0)
            assert [k for k, _ in replies] == [f"{base}/one"] and ros("q/one", 9) in seen
            out: list[list[tuple[str, Frame]]] = []
            b.request(f"{base}/*", None, out.append, timeout=2.0)
            assert wait_for(lambda: bool(out), 20, drain=b)
            assert sorted(f.topic for _, f in out[0]) == ["q/one", "q/two"]  # type: ignore[attr-defined]
        # nobody answers: on_reply still runs, with no replies, after the timeout
        empty: list[list[tuple[str, Frame]]] = []
        b.request(f"sarw/{WS}/ros/nobody", None, empty.append, timeout=0.3)
        assert wait_for(lambda: bool(empty), 20, drain=b)
        assert empty == [[]]
    finally:
        q1.undeclare()
        q2.undeclare()


def test_liveliness_tokens_come_and_go(net: tuple[ZenohBus, ZenohBus]) -> None:
    a, b = net
    k1 = keys.key(WS, "live", device_id="d", node_id="n1", incarnation="i1")
    k2 = keys.key(WS, "live", device_id="d", node_id="n2", incarnation="i2")
    t1 = a.declare_token(k1)
    events: list[tuple[str, bool]] = []
    assert wait_for(lambda: k1 in b.live_tokens(keys.pattern(WS, "live")), 20)
    w = b.watch_liveliness(keys.pattern(WS, "live"), lambda k, alive: events.append((k, alive)), history=True)
    try:
        assert wait_for(lambda: (k1, True) in events, 20, drain=b)  # history
        t2 = a.declare_token(k2)
        assert wait_for(lambda: (k2, True) in events, 20, drain=b)
        t2.undeclare()
        t1.undeclare()
        assert wait_for(lambda: (k1, False) in events and (k2, False) in events, 20, drain=b)
    finally:
        w.undeclare()
        t1.undeclare()


def test_undeclared_subscriber_delivers_nothing_more(net: tuple[ZenohBus, ZenohBus]) -> None:
    a, b = net
    got: list[Frame] = []
    key = keys.key(WS, "ros", topic="undecl")
    sub = b.subscribe(key, lambda k, f: got.append(f))
    assert wait_for(lambda: (a.publish(key, ros("undecl")), bool(got))[1], 20, drain=b)
    a.publish(key, ros("undecl"))
    sub.undeclare()  # frames already posted to the inbox are dropped too
    b.inbox.drain(timeout=0.2)
    n = len(got)
    a.publish(key, ros("undecl"))
    b.inbox.drain(timeout=0.2)
    assert len(got) == n
    sub.undeclare()  # idempotent


def test_health_frame_round_trip(net: tuple[ZenohBus, ZenohBus]) -> None:
    a, b = net
    key = keys.key(WS, "health", device_id="d", node_id="n")
    h = NodeHealth(Header(2.0, "map", "d/n", 3), "d", "n", "echo", "abc", 1.5, "running", {"decode": 2}, {"x": 1.0})
    got: list[Frame] = []
    sub = b.subscribe(keys.pattern(WS, "health"), lambda k, f: got.append(f), NodeHealth)
    try:
        assert wait_for(lambda: (a.publish(key, h), bool(got))[1], 20, drain=b)
        assert got[0] == h
    finally:
        sub.undeclare()


def test_closed_bus_refuses_and_close_is_idempotent() -> None:
    port = free_port()
    with zenoh_router(port, WS):
        bus = open_test_bus(port, WS)
        bus.subscribe(f"sarw/{WS}/**", lambda k, f: None)
        bus.watch_liveliness(f"sarw/{WS}/live/**", lambda k, a: None)
        bus.declare_token(keys.key(WS, "live", device_id="d", node_id="n", incarnation="i"))
        bus.close()
        bus.close()
        with pytest.raises(BusError):
            bus.publish(keys.key(WS, "ros", topic="x"), ros("x"))
        with pytest.raises(BusError):
            bus.publish_bytes(keys.key(WS, "ros", topic="x"), encode(ros("x")))


def test_two_peers_without_router() -> None:
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    with (
        open_bus(WS, ZenohSettings(mode="peer", listen=(ep,))) as a,
        open_bus(WS, ZenohSettings(mode="peer", connect=(ep,), listen=("tcp/127.0.0.1:0",))) as b,
    ):
        got: list[Frame] = []
        key = keys.key(WS, "ros", topic="p2p")
        b.subscribe(key, lambda k, f: got.append(f))
        assert wait_for(lambda: (a.publish(key, ros("p2p")), bool(got))[1], 20, drain=b)


def test_settings_layering_and_errors(tmp_path: object) -> None:
    s = ZenohSettings(mode="router", listen=("tcp/127.0.0.1:7447",), cfg=("a:1",))
    o = settings_from_flags(mode="peer", connect=["tcp/127.0.0.1:1"], cfg=["b:2"], no_multicast_scouting=True)
    m = s.override(o)
    assert m.mode == "peer" and m.listen == ("tcp/127.0.0.1:7447",) and m.connect == ("tcp/127.0.0.1:1",)
    assert m.cfg == ("a:1", "b:2") and m.multicast_scouting is False
    assert settings_from_flags().mode is None
    with pytest.raises(ConfigError, match="mode"):
        ZenohSettings(mode="broker")
    with pytest.raises(ConfigError, match="KEY:VALUE"):
        ZenohSettings(cfg=("novalue",))
    with pytest.raises(ConfigError, match="cfg"):
        ZenohSettings(cfg=("transport/link/tx/lease:not json5 {",)).to_config()
    with pytest.raises(ConfigError, match="not found"):
        ZenohSettings(config_file="/nonexistent/zenoh.json5").to_config()
    conf = ZenohSettings(cfg=('mode:"client"',)).to_config()
    assert "client" in str(conf.get_json("mode"))


def test_queryable_handler_error_is_counted_not_fatal(net: tuple[ZenohBus, ZenohBus]) -> None:
    a, b = net
    rejected: list[object] = []
    a.reject = lambda k, e: rejected.append(e)

    def handler(key: str, payload: Frame | None) -> list[tuple[str, Frame]]:
        raise ValidationError("hologram_id", "a known hologram", "nope")

    q = a.declare_queryable(f"sarw/{WS}/ros/err", handler)
    try:
        with Server(a):
            # asked again until the query reaches the queryable (its route takes a
            # moment to exist, and an answer refused looks the same: no replies)
            answers: list[list[tuple[str, Frame]]] = []

            def asked_and_refused() -> bool:
                answers.append(b.query(f"sarw/{WS}/ros/err", timeout=1.0))
                return bool(rejected)

            assert wait_for(asked_and_refused, 10)
        assert all(got == [] for got in answers)  # a refused query gets no reply, every time
    finally:
        q.undeclare()
        a.reject = lambda k, e: None


def test_config_file_then_flags(tmp_path: Path) -> None:
    port = free_port()
    conf = tmp_path / "zenoh.json5"
    conf.write_text(
        '{ mode: "peer", listen: { endpoints: ["tcp/127.0.0.1:PORT"] }, scouting: { multicast: { enabled: false } } }'.replace(
            "PORT", str(port)
        )
    )
    with (
        open_bus(WS, ZenohSettings(config_file=str(conf))) as a,
        open_bus(WS, ZenohSettings(mode="client", connect=(f"tcp/127.0.0.1:{port}",))) as b,
    ):
        got: list[Frame] = []
        key = keys.key(WS, "ros", topic="conf")
        b.subscribe(key, lambda k, f: got.append(f))
        assert wait_for(lambda: (a.publish(key, ros("conf")), bool(got))[1], 20, drain=b)


def test_a_deferred_answer_reaches_the_querier(net: tuple[ZenohBus, ZenohBus]) -> None:
    """A handler that returns a Deferred answers later, from the node thread;
    the querier's request completes with those replies, not an empty timeout."""
    a, b = net
    key = keys.key(WS, "ros", topic="deferred/x")
    held: list[Deferred] = []

    def handler(k: str, payload: Frame | None) -> Deferred:
        d = Deferred()
        held.append(d)
        return d

    q = a.declare_queryable(key, handler)
    try:
        with Server(a):
            # routes take a moment: ask until the queryable has seen one
            for _ in range(100):
                b.request(key, None, lambda replies: None, timeout=1.0)
                if wait_for(lambda: bool(held), 0.2):
                    break
            for d in held:
                d.finish([])
            late: list[list[tuple[str, Frame]]] = []
            held.clear()
            b.request(key, None, late.append, timeout=5.0)
            assert wait_for(lambda: bool(held), 20)
            assert late == []  # nothing until the handler finishes
            held[0].finish([(key, ros("deferred/x", 7))])
            assert wait_for(lambda: bool(late), 20, drain=b)
            assert [f.msg_json for _, f in late[0]] == ['{"data": 7}']  # type: ignore[attr-defined]
    finally:
        q.undeclare()


def test_latest_subscription_gives_the_newest_frame_to_a_busy_node(net: tuple[ZenohBus, ZenohBus]) -> None:
    a, b = net
    got: list[int] = []
    key = keys.key(WS, "ros", topic="latest/x")
    sub = b.subscribe(f"sarw/{WS}/ros/latest/**", lambda k, f: got.append(f.header.seq), RosMessage, latest=True)
    try:
        # the route first: publish until one arrives
        assert wait_for(lambda: a.publish(key, ros("latest/x", 0)) is None and bool(got), 20, drain=b)
        b.inbox.drain()
        got.clear()
        for n in range(1, 201):  # the node is busy: nobody drains meanwhile
            a.publish(key, ros("latest/x", n))
        assert wait_for(lambda: (bool(b.inbox.drain(timeout=0.05)) and 200 in got) or 200 in got, 20)
        assert got[-1] == 200 and len(got) < 200 and got == sorted(got)
    finally:
        sub.undeclare()
