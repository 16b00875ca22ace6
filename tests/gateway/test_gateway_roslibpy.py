"""A real rosbridge client (roslibpy, its asyncio transport) and plain
websockets clients against the gateway on real sockets."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Iterator
from typing import Any

import pytest
import roslibpy
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosedError, InvalidStatus

from sarw_edge.kinds.gateway import Gateway
from sarw_testkit.rawws import RawClient
from tests.gateway.conftest import Inbox, running_gateway, wait_until

TRANSPORT = "asyncio"


@pytest.fixture(scope="module")
def gw() -> Iterator[Gateway]:
    with running_gateway({"max_message_bytes": 2_000_000, "queue_limit": 10_000}) as node:
        yield node


def ros_client(port: int, url: str | None = None, headers: dict[str, str] | None = None) -> roslibpy.Ros:
    ros = (
        roslibpy.Ros(url, transport=TRANSPORT, headers=headers)
        if url
        else roslibpy.Ros("127.0.0.1", port, transport=TRANSPORT, headers=headers)
    )
    ros.run(timeout=10)
    return ros


def test_pubsub_same_and_separate_connections(gw: Gateway) -> None:
    a, b = ros_client(gw.port), ros_client(gw.port)
    try:
        got_a, got_b = Inbox(), Inbox()
        ta = roslibpy.Topic(a, "/chatter", "std_msgs/String")
        tb = roslibpy.Topic(b, "/chatter", "std_msgs/msg/String")  # ROS 2 type name
        ta.subscribe(got_a)
        tb.subscribe(got_b)
        assert wait_until(lambda: gw.hub.has_subscribers("/chatter") and len(gw.hub.subscribers["/chatter"]) == 2)
        for i in range(5):
            ta.publish(roslibpy.Message({"data": f"m{i} ü"}))
        assert wait_until(lambda: len(got_a) == 5 and len(got_b) == 5)
        assert [m["data"] for m in got_b.items] == [f"m{i} ü" for i in range(5)]
        assert got_a.items == got_b.items  # the publisher hears its own messages
        tb.unsubscribe()
        assert wait_until(lambda: len(gw.hub.subscribers.get("/chatter", {})) == 1)
        ta.publish(roslibpy.Message({"data": "after"}))
        assert wait_until(lambda: len(got_a) == 6)
        assert len(got_b) == 5
    finally:
        a.close()
        b.close()


def test_service_advertised_by_one_client_called_by_another(gw: Gateway) -> None:
    prov, caller = ros_client(gw.port), ros_client(gw.port)
    try:

        def add(req: Any, resp: Any) -> bool:
            resp["sum"] = req["a"] + req["b"]
            return True

        svc = roslibpy.Service(prov, "/add_two_ints", "rospy_tutorials/AddTwoInts")
        svc.advertise(add)
        assert wait_until(lambda: "/add_two_ints" in gw.hub.services)
        result = roslibpy.Service(caller, "/add_two_ints", "rospy_tutorials/AddTwoInts").call(
            roslibpy.ServiceRequest({"a": 2, "b": 40}), timeout=10
        )
        assert result["sum"] == 42
        with pytest.raises(roslibpy.core.ServiceException, match="does not exist"):
            roslibpy.Service(caller, "/nobody", "std_srvs/Trigger").call(roslibpy.ServiceRequest(), timeout=10)
    finally:
        prov.close()
        caller.close()


def test_throttle_keeps_the_rate(gw: Gateway) -> None:
    ros = ros_client(gw.port)
    try:
        fast, slow = Inbox(), Inbox()
        roslibpy.Topic(ros, "/fast", "std_msgs/String").subscribe(fast)
        roslibpy.Topic(ros, "/fast2", "std_msgs/String", throttle_rate=300).subscribe(slow)
        assert wait_until(lambda: gw.hub.has_subscribers("/fast") and gw.hub.has_subscribers("/fast2"))
        pub, pub2 = roslibpy.Topic(ros, "/fast", "std_msgs/String"), roslibpy.Topic(ros, "/fast2", "std_msgs/String")
        for i in range(20):
            pub.publish(roslibpy.Message({"data": str(i)}))
            pub2.publish(roslibpy.Message({"data": str(i)}))
        assert wait_until(lambda: len(fast) == 20)
        # 20 messages sent within far less than 300 ms * 19: most were dropped
        assert 1 <= len(slow) < 20 and slow.items[0]["data"] == "0"
    finally:
        ros.close()


async def _raw(port: int, frames: list[str | bytes], expect: int, path: str = "/") -> list[Any]:
    async with connect(f"ws://127.0.0.1:{port}{path}", compression=None, max_size=None) as ws:
        for f in frames:
            await ws.send(f)
        out = []
        for _ in range(expect):
            out.append(await asyncio.wait_for(ws.recv(), 10))
        return out


def test_json_in_binary_frames_as_ros_sharp_sends_it(gw: Gateway) -> None:
    sub = json.dumps({"topic": "/ros_sharp", "type": "std_msgs/String", "op": "subscribe", "id": "/ros_sharp:1"})
    pub = json.dumps({"topic": "/ros_sharp", "msg": {"data": "ñ" + "z" * 3000}, "op": "publish", "id": None})

    async def go() -> Any:
        async with connect(f"ws://127.0.0.1:{gw.port}", compression=None) as ws:
            await ws.send(sub.encode("ascii"))  # a binary frame
            data = pub.encode("ascii")  # ROS# writes ASCII, in 1024-byte chunks of one message
            await ws.send([data[i : i + 1024] for i in range(0, len(data), 1024)])
            return await asyncio.wait_for(ws.recv(), 10)

    reply = asyncio.run(go())
    assert isinstance(reply, str) and reply.isascii()
    assert json.loads(reply) == {"op": "publish", "topic": "/ros_sharp", "msg": {"data": "ñ" + "z" * 3000}}


def test_a_large_message_in_fragments_both_ways(gw: Gateway) -> None:
    ros = ros_client(gw.port)
    try:
        got = Inbox()
        roslibpy.Topic(ros, "/big", "std_msgs/String").subscribe(got)
        assert wait_until(lambda: gw.hub.has_subscribers("/big"))
        big = "x" * 300_000
        whole = json.dumps({"op": "publish", "topic": "/big", "msg": {"data": big}})
        n = 7
        size = len(whole) // n + 1
        frags = [
            json.dumps({"op": "fragment", "id": "big1", "data": whole[i * size : (i + 1) * size], "num": i, "total": n})
            for i in range(n)
        ]
        sub = json.dumps({"op": "subscribe", "topic": "/big", "fragment_size": 100_000})
        out = asyncio.run(_raw(gw.port, [sub, *frags], 4))
        # the raw client asked for fragments of 100 kB: the message came back in pieces
        parts = [json.loads(x) for x in out]
        assert all(p["op"] == "fragment" for p in parts) and parts[0]["total"] == 4
        text = "".join(p["data"] for p in sorted(parts, key=lambda p: p["num"]))
        assert json.loads(text)["msg"]["data"] == big
        # and roslibpy (no fragment_size) got it whole
        assert wait_until(lambda: len(got) == 1)
        assert got.items[0]["data"] == big
    finally:
        ros.close()


def test_cbor_subscription_and_status_for_a_client_that_asked(gw: Gateway) -> None:
    import cbor2

    frames: list[str | bytes] = [
        json.dumps({"op": "set_level", "level": "warning"}),
        json.dumps({"op": "subscribe", "topic": "/c", "compression": "cbor"}),
        json.dumps({"op": "publish", "topic": "/c", "msg": {"data": "bin"}}),
        "{bad json",
        json.dumps({"op": "subscribe", "topic": "/c", "compression": "png", "id": "p"}),
    ]
    out = asyncio.run(_raw(gw.port, frames, 3))
    assert cbor2.loads(out[0]) == {"op": "publish", "topic": "/c", "msg": {"data": "bin"}}
    st = [json.loads(x) for x in out[1:]]
    assert [s["level"] for s in st] == ["error", "warning"] and st[1]["id"] == "p"


def test_oversized_frame_closes_with_a_clear_reason() -> None:
    with running_gateway({"max_message_bytes": 1000}) as node:

        async def go() -> str:
            async with connect(f"ws://127.0.0.1:{node.port}", compression=None) as ws:
                await ws.send(json.dumps({"op": "publish", "topic": "/x", "msg": {"data": "y" * 5000}}))
                try:
                    await asyncio.wait_for(ws.recv(), 10)
                except ConnectionClosedError as err:
                    return f"{err.rcvd.code if err.rcvd else ''} {err.rcvd.reason if err.rcvd else ''}"
            return ""

        reason = asyncio.run(go())
        assert reason.startswith("1009") and "exceeds limit of 1000 bytes" in reason


def test_dozens_of_clients_at_once(gw: Gateway) -> None:
    async def go() -> list[int]:
        conns = [await connect(f"ws://127.0.0.1:{gw.port}", compression=None) for _ in range(40)]
        try:
            for ws in conns:
                await ws.send(json.dumps({"op": "subscribe", "topic": "/crowd"}))
            await asyncio.sleep(0.3)
            await conns[0].send(json.dumps({"op": "publish", "topic": "/crowd", "msg": {"data": "hi all"}}))
            got = await asyncio.gather(*(asyncio.wait_for(ws.recv(), 10) for ws in conns))
            return [1 for g in got if json.loads(g)["msg"]["data"] == "hi all"]
        finally:
            for ws in conns:
                await ws.close()

    assert sum(asyncio.run(go())) == 40


def test_token_auth_query_and_bearer_accepted_others_refused() -> None:
    with running_gateway({"tokens": ["s3cret"]}) as node:
        for url, headers in (
            (f"ws://127.0.0.1:{node.port}/?token=s3cret", None),
            (None, {"Authorization": "Bearer s3cret"}),
        ):
            ros = ros_client(node.port, url, headers)
            try:
                got = Inbox()
                t = roslibpy.Topic(ros, "/auth", "std_msgs/String")
                t.subscribe(got)
                assert wait_until(lambda: node.hub.has_subscribers("/auth"))
                t.publish(roslibpy.Message({"data": "ok"}))
                assert wait_until(lambda got=got: len(got) == 1)  # type: ignore[misc]
            finally:
                ros.close()
            assert wait_until(lambda: not node.hub.has_subscribers("/auth"))

        for path in ("/", "/?token=wrong"):
            with pytest.raises(InvalidStatus) as info:
                asyncio.run(_raw(node.port, [], 0, path))
            assert info.value.response.status_code == 401
        assert node.server is not None and node.server.refused == 2


def test_tls(tmp_path: Any) -> None:
    import datetime
    import ssl

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "localhost")])
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=1))
        .add_extension(x509.SubjectAlternativeName([x509.DNSName("localhost")]), critical=False)
        .sign(key, hashes.SHA256())
    )
    cert_path, key_path = tmp_path / "cert.pem", tmp_path / "key.pem"
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    key_path.write_bytes(
        key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    )
    with running_gateway({"tls_cert": str(cert_path), "tls_key": str(key_path)}) as node:
        ctx = ssl.create_default_context(cafile=str(cert_path))

        async def go() -> Any:
            async with connect(f"wss://localhost:{node.port}", ssl=ctx, compression=None) as ws:
                await ws.send(json.dumps({"op": "subscribe", "topic": "/tls"}))
                await ws.send(json.dumps({"op": "publish", "topic": "/tls", "msg": {"data": "secure"}}))
                return json.loads(await asyncio.wait_for(ws.recv(), 10))

        assert asyncio.run(go())["msg"]["data"] == "secure"


def test_pings_close_a_half_open_connection() -> None:
    with running_gateway({"ping_interval_s": 0.2, "ping_timeout_s": 0.3}) as node:
        s = RawClient(node.port, rcvbuf=65536)
        try:
            assert b"101" in s.status
            assert wait_until(lambda: len(node.hub.clients) == 1)
            # this peer never answers a ping (a Wi-Fi drop): the server notices
            assert wait_until(lambda: len(node.hub.clients) == 0, timeout=15)
        finally:
            s.close()


def test_rosapi_topics_and_services_for_roslibpy(gw: Gateway) -> None:
    ros = ros_client(gw.port)
    try:
        roslibpy.Topic(ros, "/rosapi_probe", "std_msgs/String").subscribe(lambda m: None)
        assert wait_until(lambda: gw.hub.has_subscribers("/rosapi_probe"))
        topics = ros.get_topics()
        assert "/rosapi_probe" in topics and "/alice/head" not in topics  # this gateway has no headsets
        assert "/sarw/claim" in ros.get_services()
        assert ros.get_topic_type("/rosapi_probe") == "std_msgs/String"
    finally:
        ros.close()


def test_a_slow_client_is_bounded_and_does_not_hold_up_the_others() -> None:
    with running_gateway({"queue_limit": 8}) as node:
        s = RawClient(node.port)
        try:
            s.send({"op": "subscribe", "topic": "/flood"})  # then never read again
            assert wait_until(lambda: node.hub.has_subscribers("/flood"))

            async def flood() -> int:
                async with connect(f"ws://127.0.0.1:{node.port}", compression=None, max_size=None) as ws:
                    await ws.send(json.dumps({"op": "subscribe", "topic": "/flood"}))
                    await asyncio.sleep(0.2)
                    blob = "q" * 200_000
                    for i in range(150):  # 30 MB: far more than the slow client's socket holds
                        await ws.send(json.dumps({"op": "publish", "topic": "/flood", "msg": {"data": blob, "i": i}}))
                    while True:  # its own queue may drop the oldest too, never the newest
                        m = json.loads(await asyncio.wait_for(ws.recv(), 20))
                        if m["msg"]["i"] == 149:
                            return int(m["msg"]["i"])

            assert asyncio.run(flood()) == 149  # the last message reached the fast client
            assert node.hub.dropped() > 0  # the slow one lost the oldest instead of growing memory
            slow = next(c for c in node.hub.clients.values() if c.dropped)
            assert len(slow.outbox) <= 8
        finally:
            s.close()


def test_a_headset_token_speaks_for_its_human_only() -> None:
    from sarw_edge.bus.memory import MemoryNetwork
    from sarw_edge.protocol import keys

    net = MemoryNetwork()
    probe = net.endpoint("test", "probe")
    heads: list[Any] = []
    probe.subscribe(keys.pattern("test", "human.head"), lambda k, f: heads.append(f.human_id))
    params = {"headsets": [{"human_id": "alice", "token": "ta"}, {"human_id": "bob", "token": "tb"}]}
    with running_gateway(params, network=net) as node:
        pose = {"pose": {"position": {"x": 1.0}, "orientation": {"w": 1.0}}}
        frames: list[str | bytes] = [
            json.dumps({"op": "set_level", "level": "error"}),
            json.dumps({"op": "publish", "topic": "/bob/head", "msg": pose, "id": "b"}),
            json.dumps({"op": "publish", "topic": "/alice/head", "msg": pose}),
        ]
        (st,) = asyncio.run(_raw(node.port, frames, 1, "/?token=ta"))
        assert json.loads(st)["id"] == "b" and "bob's" in json.loads(st)["msg"]
        assert wait_until(lambda: probe.inbox.drain() >= 0 and heads == ["alice"])
        with pytest.raises(InvalidStatus):
            asyncio.run(_raw(node.port, [], 0, "/"))
