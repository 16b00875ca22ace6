"""The sans-I/O rosbridge core: ops in, frames and events out, no sockets."""

from __future__ import annotations

import json
from typing import Any

import cbor2
import pytest

from sarw_edge.gateway.hub import ClientError, ClientPublished, ClientSubscribed, Hub, ServiceRequested, TopicRule
from sarw_edge.gateway.payload import Reassembler, WireError, decode_binary, decode_text, dumps, fragments
from sarw_edge.gateway.session import ClientSession


def send(c: ClientSession, now: float = 0.0, **msg: Any) -> None:
    c.receive_text(json.dumps(msg), now)


def got(c: ClientSession) -> list[dict[str, Any]]:
    out = []
    for item in c.data_to_send():
        out.append(json.loads(item) if isinstance(item, str) else cbor2.loads(item))
    return out


def test_own_publication_is_echoed_and_publish_has_only_op_topic_msg() -> None:
    hub = Hub()
    a, b = hub.open_client(), hub.open_client()
    send(a, op="subscribe", topic="/chatter", type="std_msgs/String", id="s1")
    send(b, op="subscribe", topic="/chatter")
    send(a, op="advertise", topic="/chatter", type="std_msgs/String")
    send(a, op="publish", topic="/chatter", msg={"data": "héllo"}, id="p1")
    for c in (a, b):
        (m,) = got(c)
        assert m == {"op": "publish", "topic": "/chatter", "msg": {"data": "héllo"}}
    ev = [e for e in hub.take_events() if isinstance(e, ClientPublished)]
    assert ev[0].type == "std_msgs/String" and ev[0].topic == "/chatter"


def test_json_out_is_ascii_only() -> None:
    hub = Hub()
    a = hub.open_client()
    send(a, op="subscribe", topic="/t")
    send(a, op="publish", topic="/t", msg={"data": "ü ☃"})
    (raw,) = a.data_to_send()
    assert isinstance(raw, str) and raw.isascii() and "\\u00fc" in raw


def test_double_subscribe_gives_one_copy_and_unsubscribe_by_id_keeps_the_other() -> None:
    hub = Hub()
    a, p = hub.open_client(), hub.open_client()
    send(a, op="subscribe", topic="/t", id="x")
    send(a, op="subscribe", topic="/t", id="y")
    send(p, op="publish", topic="/t", msg={"data": "1"})
    assert len(got(a)) == 1
    send(a, op="unsubscribe", topic="/t", id="x")
    send(p, op="publish", topic="/t", msg={"data": "2"})
    assert [m["msg"]["data"] for m in got(a)] == ["2"]
    send(a, op="unsubscribe", topic="/t", id="nope")  # unknown id: nothing happens
    send(p, op="publish", topic="/t", msg={"data": "3"})
    assert len(got(a)) == 1
    send(a, op="subscribe", topic="/t", id="z")
    send(a, op="unsubscribe", topic="/t")  # without id: all of them
    send(p, op="publish", topic="/t", msg={"data": "4"})
    assert got(a) == []


def test_throttle_drops_without_queue_and_keeps_newest_with_one() -> None:
    hub = Hub()
    a, b, p = hub.open_client(), hub.open_client(), hub.open_client()
    send(a, op="subscribe", topic="/t", throttle_rate=100)
    send(b, op="subscribe", topic="/t", throttle_rate=100, queue_length=2)
    for i in range(10):
        send(p, 0.01 * i, op="publish", topic="/t", msg={"data": str(i)})
    assert [m["msg"]["data"] for m in got(a)] == ["0"]
    assert [m["msg"]["data"] for m in got(b)] == ["0"]
    hub.tick(0.1)
    hub.tick(0.15)
    hub.tick(0.2)
    hub.tick(0.3)
    assert [m["msg"]["data"] for m in got(b)] == ["8", "9"]
    assert got(a) == []
    assert hub.next_deadline() is None


def test_service_between_clients_with_reference_ids() -> None:
    hub = Hub()
    prov, caller = hub.open_client(), hub.open_client()
    send(prov, op="advertise_service", service="/add", type="rospy_tutorials/AddTwoInts")
    send(caller, op="call_service", service="/add", args={"a": 1, "b": 2}, id="call_service:/add:1")
    (req,) = got(prov)
    assert req["op"] == "call_service" and req["id"].startswith("service_request:/add:")
    assert req["args"] == {"a": 1, "b": 2}
    send(prov, op="service_response", service="/add", id=req["id"], values={"sum": 3}, result=True)
    (resp,) = got(caller)
    assert resp == {
        "op": "service_response",
        "service": "/add",
        "values": {"sum": 3},
        "result": True,
        "id": "call_service:/add:1",
    }


def test_failed_call_answers_result_false_with_the_error_text() -> None:
    hub = Hub()
    c = hub.open_client()
    send(c, op="call_service", service="/none", id=7)
    (resp,) = got(c)
    assert resp["result"] is False and "does not exist" in resp["values"] and resp["id"] == 7
    prov = hub.open_client()
    send(prov, op="advertise_service", service="/s", type="std_srvs/Trigger")
    send(c, 1.0, op="call_service", service="/s", id="a", timeout=0.5)
    hub.tick(2.0)
    (resp,) = got(c)
    assert resp["result"] is False and "Timeout" in resp["values"]
    send(c, op="call_service", service="/s", id="b")
    prov.close(3.0)
    (resp,) = got(c)
    assert resp["result"] is False and resp["id"] == "b"


def test_workspace_service_is_asked_as_an_event() -> None:
    hub = Hub(workspace_service=lambda s: s == "/sarw/list_holograms")
    c = hub.open_client()
    send(c, op="call_service", service="/sarw/list_holograms", id="l")
    (ev,) = [e for e in hub.take_events() if isinstance(e, ServiceRequested)]
    assert hub.reply_service(ev.call_id, True, {"holograms": []})
    assert got(c)[0]["values"] == {"holograms": []}


def test_errors_are_status_only_for_a_client_that_asked() -> None:
    hub = Hub()
    quiet, loud = hub.open_client(), hub.open_client()
    for c in (quiet, loud):
        c.receive_text("{not json", 0.0)
        send(c, op="frobnicate", id="f")
    assert got(quiet) == []
    errs = [e for e in hub.take_events() if isinstance(e, ClientError)]
    assert len(errs) == 4
    send(loud, op="set_level", level="error")
    send(loud, op="frobnicate", id="f")
    loud.receive_text('{"op": "publish"}', 0.0)
    st = got(loud)
    assert [s["op"] for s in st] == ["status", "status"]
    assert st[0]["level"] == "error" and "frobnicate" in st[0]["msg"] and st[0]["id"] == "f"
    assert "topic" in st[1]["msg"]
    # the connection is kept: it still works
    send(loud, op="subscribe", topic="/t")
    send(quiet, op="publish", topic="/t", msg={})
    assert got(loud)[0]["op"] == "publish"


def test_binary_json_two_objects_null_id_any_order() -> None:
    hub = Hub()
    c = hub.open_client()
    frame = b'{"topic":"/t","id":null,"op":"subscribe"}{"msg":{"data":"x"},"topic":"/t","op":"publish","id":null}'
    c.receive_binary(frame, 0.0)
    assert got(c) == [{"op": "publish", "topic": "/t", "msg": {"data": "x"}}]


def test_fragments_in_and_out() -> None:
    hub = Hub()
    c, p = hub.open_client(), hub.open_client()
    send(c, op="subscribe", topic="/big", fragment_size=1000)
    whole = json.dumps({"op": "publish", "topic": "/big", "msg": {"data": "y" * 5000}})
    parts = [whole[i : i + 700] for i in range(0, len(whole), 700)]
    for i, part in reversed(list(enumerate(parts))):  # any order
        send(p, op="fragment", id="m1", data=part, num=i, total=len(parts))
    frags = got(c)
    assert all(f["op"] == "fragment" for f in frags) and len(frags) == 6
    text = "".join(f["data"] for f in sorted(frags, key=lambda f: f["num"]))
    assert json.loads(text) == {"op": "publish", "topic": "/big", "msg": {"data": "y" * 5000}}


def test_fragment_reassembly_is_bounded() -> None:
    r = Reassembler(max_bytes=10)
    assert r.add("a", "12345", 0, 3) is None
    with pytest.raises(WireError, match="max_message_bytes"):
        r.add("a", "1234567", 1, 3)
    with pytest.raises(WireError, match="num"):
        r.add("b", "x", 3, 3)


def test_bounded_outbox_drops_the_oldest_and_counts() -> None:
    hub = Hub(queue_limit=5)
    slow, p = hub.open_client(), hub.open_client()
    send(slow, op="subscribe", topic="/t")
    for i in range(12):
        send(p, op="publish", topic="/t", msg={"data": str(i)})
    assert slow.dropped == 7
    assert [m["msg"]["data"] for m in got(slow)] == ["7", "8", "9", "10", "11"]


def test_cbor_subscription_gets_binary_frames() -> None:
    hub = Hub()
    c = hub.open_client()
    send(c, op="subscribe", topic="/t", compression="cbor")
    send(c, op="publish", topic="/t", msg={"data": "z"})
    (raw,) = c.data_to_send()
    assert isinstance(raw, bytes)
    assert cbor2.loads(raw) == {"op": "publish", "topic": "/t", "msg": {"data": "z"}}


def test_rules_keep_mapped_hologram_moves_local_and_latch_works() -> None:
    hub = Hub(rule=lambda t: TopicRule(relay_local=False) if t.startswith("/h") else TopicRule())
    a = hub.open_client()
    send(a, op="subscribe", topic="/h/1")
    send(a, op="publish", topic="/h/1", msg={})
    assert got(a) == []
    assert any(isinstance(e, ClientPublished) for e in hub.take_events())
    send(a, op="advertise", topic="/map", type="nav_msgs/OccupancyGrid", latch=True)
    send(a, op="publish", topic="/map", msg={"data": [1]})
    late = hub.open_client()
    send(late, op="subscribe", topic="/map")
    assert got(late)[0]["msg"] == {"data": [1]}
    assert any(isinstance(e, ClientSubscribed) and e.topic == "/map" for e in hub.take_events())


def test_wire_helpers() -> None:
    assert decode_text(' {"op":"a"} {"op":"b"} ') == [{"op": "a"}, {"op": "b"}]
    assert decode_binary(cbor2.dumps({"op": "x"})) == [{"op": "x"}]
    with pytest.raises(WireError, match="expected a JSON object"):
        decode_text("[1]")
    with pytest.raises(WireError):
        dumps({"x": float("nan")})
    assert len(fragments("abcdefg", 3, "f")) == 3


def test_ros_sharp_messages_as_it_serialises_them() -> None:
    # ROS#'s RosBridgeClient (Newtonsoft): every field present, op and id last,
    # nulls, fragment_size int.MaxValue, queue_length 1, ASCII in binary frames
    hub = Hub()
    app = hub.open_client()
    frames = [
        '{"topic":"/unity/pose","type":"geometry_msgs/PoseStamped","throttle_rate":0,"queue_length":1,'
        '"fragment_size":2147483647,"compression":"none","op":"subscribe","id":"/unity/pose:1"}',
        '{"topic":"/unity/pose","type":"geometry_msgs/PoseStamped","latch":false,"queue_size":1,'
        '"op":"advertise","id":"/unity/pose"}',
        '{"topic":"/unity/pose","msg":{"header":{"seq":0,"stamp":{"secs":1,"nsecs":2},"frame_id":"Unity"},'
        '"pose":{"position":{"x":1.0,"y":2.0,"z":3.0},"orientation":{"x":0.0,"y":0.0,"z":0.0,"w":1.0}}},'
        '"op":"publish","id":null}',
        '{"service":"/nope","args":{},"fragment_size":2147483647,"compression":null,"op":"call_service","id":"/nope:2"}',
        '{"topic":"/unity/pose","op":"unsubscribe","id":"/unity/pose:1"}',
    ]
    for f in frames:
        app.receive_binary(f.encode("ascii"), 0.0)
    out = got(app)
    assert [m["op"] for m in out] == ["publish", "service_response"]
    assert out[0]["msg"]["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": 3.0}
    assert out[1]["result"] is False and out[1]["id"] == "/nope:2"
    assert not hub.has_subscribers("/unity/pose")
    assert not [e for e in hub.take_events() if isinstance(e, ClientError)]


def test_per_client_bounds_on_subscriptions_and_pending_calls() -> None:
    hub = Hub(max_per_client=3, workspace_service=lambda s: s == "/slow")
    c = hub.open_client()
    send(c, op="set_level", level="error")
    for i in range(4):
        send(c, op="subscribe", topic=f"/t{i}")
    assert len(c.subs) == 3 and "at most 3" in got(c)[0]["msg"]
    for i in range(4):
        send(c, op="call_service", service="/slow", id=i)
    assert c.pending_calls == 3
    (err,) = got(c)
    assert err["op"] == "status" and err["id"] == 3
    ev = [e for e in hub.take_events() if isinstance(e, ServiceRequested)]
    hub.reply_service(ev[0].call_id, True, {})
    assert c.pending_calls == 2
    send(c, op="call_service", service="/slow", id=9)
    assert c.pending_calls == 3


def test_queue_length_keeps_the_newest_per_subscription_as_ros_sharp_asks() -> None:
    hub = Hub()
    unity, py, p = hub.open_client(), hub.open_client(), hub.open_client()
    send(unity, op="subscribe", topic="/cloud", queue_length=1, fragment_size=50)
    send(unity, op="subscribe", topic="/pose", queue_length=2)
    send(py, op="subscribe", topic="/cloud")  # roslibpy's default: queue_length 0
    for i in range(5):  # the clients are slow: nothing is taken meanwhile
        send(p, op="publish", topic="/cloud", msg={"data": f"{i}" * 60})
        send(p, op="publish", topic="/pose", msg={"i": i})
    out = unity.data_to_send()
    frags = [json.loads(x) for x in out if isinstance(x, str) and '"fragment"' in x]
    text = "".join(f["data"] for f in frags)
    assert json.loads(text)["msg"]["data"] == "4" * 60  # only the newest cloud, every fragment of it
    poses = [json.loads(x)["msg"]["i"] for x in out if isinstance(x, str) and '"/pose"' in x]
    assert poses == [3, 4]
    assert unity.dropped == 4 + 3
    assert [m["msg"]["data"][0] for m in got(py)] == ["0", "1", "2", "3", "4"]
    # once taken, the queue is free again
    send(p, op="publish", topic="/pose", msg={"i": 9})
    assert [json.loads(x)["msg"]["i"] for x in unity.data_to_send()] == [9]


def test_outboxes_are_bounded_in_bytes_and_a_client_behind_is_dropped_with_its_reason() -> None:
    hub = Hub(client_queue_bytes=10_000, total_queue_bytes=25_000)
    slow, fast, p = hub.open_client(), hub.open_client(), hub.open_client()
    for c in (slow, fast):
        send(c, op="subscribe", topic="/t")
    blob = "b" * 3000
    for i in range(3):
        send(p, op="publish", topic="/t", msg={"data": blob, "i": i})
        assert len(got(fast)) == 1  # fast reads each one
    q = slow.queued_bytes
    assert hub.queued_bytes == q > 9000
    (one,) = slow.data_to_send(max_bytes=1)  # a batch of at least one message
    assert slow.has_data() and hub.queued_bytes == slow.queued_bytes == q - len(one)
    send(p, op="publish", topic="/t", msg={"data": blob, "i": 3})
    send(p, op="publish", topic="/t", msg={"data": blob, "i": 4})  # past 10,000 bytes: behind
    got(fast)
    assert slow.behind.startswith("fell behind:") and slow.queued_bytes == 0 and hub.queued_bytes == 0
    (dropped,) = hub.take_dropped(1.0)
    assert dropped[0] == slow.id and "over the limit of 10000" in dropped[1]
    assert slow.closed and slow.id not in hub.clients and hub.counters["fell_behind"] == 1
    assert hub.take_dropped(1.0) == []


def test_past_the_total_bound_the_client_with_the_most_queued_is_dropped() -> None:
    hub = Hub(client_queue_bytes=20_000, total_queue_bytes=30_000)
    a, b, c, p = (hub.open_client() for _ in range(4))
    send(a, op="subscribe", topic="/big")
    for x in (b, c):
        send(x, op="subscribe", topic="/small")
    for _ in range(3):
        send(p, op="publish", topic="/big", msg={"data": "b" * 5000})
        send(p, op="publish", topic="/small", msg={"data": "s" * 2000})
    assert hub.queued_bytes < 30_000 and not any(x.behind for x in (a, b, c))
    send(p, op="publish", topic="/big", msg={"data": "b" * 5000})  # all together now past 30,000
    assert a.behind and not b.behind and not c.behind
    assert [cid for cid, _ in hub.take_dropped(0.0)] == [a.id]
    assert hub.queued_bytes == b.queued_bytes + c.queued_bytes


def test_nesting_is_bounded_and_numbers_in_options_must_fit() -> None:
    from sarw_edge.gateway.payload import check_depth, decode_object

    check_depth({"a": [[[]]]}, 4)
    with pytest.raises(WireError, match="nested at most 4 levels") as info:
        check_depth({"a": [[[[]]]]}, 4)
    assert info.value.cause == "gateway:too_deep"
    assert decode_text('{"op":"x","a":' + "[" * 63 + "]" * 63 + "}") != []  # 64 levels: taken
    for deep in ("[" * 64 + "]" * 64, "[" * 5000 + "]" * 5000):
        with pytest.raises(WireError, match="nested at most 64"):
            decode_text('{"op":"x","a":' + deep + "}")
    with pytest.raises(WireError, match="numbers"):
        decode_text('{"op":"x","a":' + "1" * 5000 + "}")
    with pytest.raises(WireError, match="JSON object"):
        decode_object("[1]")
    hub = Hub()
    c = hub.open_client()
    send(c, op="set_level", level="error")
    for bad in (
        '{"op":"subscribe","topic":"/t","throttle_rate":1e400}',
        '{"op":"subscribe","topic":"/t","queue_length":NaN}',
        '{"op":"subscribe","topic":"/t","fragment_size":' + "9" * 40 + "}",
        '{"op":"call_service","service":"/s","timeout":Infinity}',
        '{"op":"publish","topic":"/t","id":' + "9" * 30 + "}",
        '{"op":"fragment","id":"f","data":"x","num":0,"total":' + "9" * 30 + "}",
    ):
        c.receive_text(bad, 0.0)
        (st,) = got(c)
        assert st["op"] == "status" and "expected" in st["msg"] and len(st["msg"]) < 200, st
    assert "/t" not in c.subs and hub.counters["errors"] == 6
