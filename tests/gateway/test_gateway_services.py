"""rosbridge services between two gateways, under the lockstep driver (two
gateway nodes on one in-memory bus, hubs inline): a client of one gateway
advertises a service, a client of the other calls it."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest

from sarw_edge.gateway.hub import Hub, RemoteServiceAnswered, ServiceAdvertised, ServiceUnadvertised
from sarw_edge.gateway.server import InlineRunner
from sarw_edge.gateway.session import ClientSession
from sarw_edge.kinds.gateway import Gateway
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Header, RosServiceCall, RosServiceResponse

WS = "sim"
SVC = "/add_two_ints"


@pytest.fixture
def two() -> Iterator[tuple[Lockstep, Gateway, Gateway]]:
    ls = Lockstep(WS, health=False)
    gwa = ls.add(Gateway, "gwa", {"headsets": [{"human_id": "alice"}]})
    gwb = ls.add(Gateway, "gwb", {"headsets": [{"human_id": "bob"}]})
    assert isinstance(gwa, Gateway) and isinstance(gwb, Gateway)
    try:
        yield ls, gwa, gwb
    finally:
        ls.close()


def runner(gw: Gateway) -> InlineRunner:
    assert isinstance(gw.runner, InlineRunner)
    return gw.runner


def settle(ls: Lockstep, dt: float = 0.05) -> None:
    ls.run_until(ls.clock.now() + dt)


def send(ls: Lockstep, gw: Gateway, c: ClientSession, **msg: Any) -> None:
    runner(gw).feed(c, json.dumps(msg))
    settle(ls)


def received(c: ClientSession, op: str | None = None) -> list[dict[str, Any]]:
    out = [json.loads(x) for x in c.data_to_send() if isinstance(x, str)]
    return [m for m in out if op is None or m.get("op") == op]


def advertise(ls: Lockstep, gw: Gateway) -> ClientSession:
    provider = runner(gw).connect()
    send(ls, gw, provider, op="advertise_service", service=SVC, type="rospy_tutorials/AddTwoInts")
    return provider


def test_a_service_advertised_on_one_gateway_is_called_from_the_other(two: Any) -> None:
    ls, gwa, gwb = two
    provider = advertise(ls, gwa)
    caller = runner(gwb).connect()
    send(ls, gwb, caller, op="call_service", id="call:1", service=SVC, args={"a": 1, "b": 2})
    [req] = received(provider, "call_service")
    assert req["id"].startswith(f"service_request:{SVC}:")
    assert req["service"] == SVC and req["args"] == {"a": 1, "b": 2}
    assert received(caller) == []  # held until the provider answers
    send(ls, gwa, provider, op="service_response", id=req["id"], service=SVC, values={"sum": 3}, result=True)
    [resp] = received(caller, "service_response")
    assert resp == {"op": "service_response", "id": "call:1", "service": SVC, "values": {"sum": 3}, "result": True}
    assert gwb.counters["ros_srv_out"] == 1 and gwa.counters["ros_srv_in"] == 1
    # a result false with its error string is relayed as it came
    send(ls, gwb, caller, op="call_service", id="call:2", service=SVC, args=[4, 5])
    [req] = received(provider, "call_service")
    assert req["args"] == [4, 5]
    send(ls, gwa, provider, op="service_response", id=req["id"], service=SVC, values="overflow", result=False)
    [resp] = received(caller, "service_response")
    assert resp["id"] == "call:2" and resp["result"] is False and resp["values"] == "overflow"


def test_a_local_provider_is_called_without_the_bus(two: Any) -> None:
    ls, gwa, _gwb = two
    provider = advertise(ls, gwa)
    caller = runner(gwa).connect()
    send(ls, gwa, caller, op="call_service", id=7, service=SVC, args={"a": 1, "b": 1})
    [req] = received(provider, "call_service")
    send(ls, gwa, provider, op="service_response", id=req["id"], service=SVC, values={"sum": 2}, result=True)
    assert received(caller, "service_response")[0]["values"] == {"sum": 2}
    assert "ros_srv_out" not in gwa.counters


def test_unadvertised_then_called_fails_with_an_error_string(two: Any) -> None:
    ls, gwa, gwb = two
    provider = advertise(ls, gwa)
    send(ls, gwa, provider, op="unadvertise_service", service=SVC)
    assert SVC not in gwa.services.offered
    caller = runner(gwb).connect()
    send(ls, gwb, caller, op="call_service", id="c", service=SVC, args={})
    [resp] = received(caller, "service_response")
    assert resp["result"] is False and isinstance(resp["values"], str) and SVC in resp["values"]
    assert received(provider, "call_service") == []


def test_provider_disconnecting_mid_call_fails_the_call(two: Any) -> None:
    ls, gwa, gwb = two
    provider = advertise(ls, gwa)
    caller = runner(gwb).connect()
    send(ls, gwb, caller, op="call_service", id="c", service=SVC, args={"a": 1, "b": 2})
    assert len(received(provider, "call_service")) == 1
    runner(gwa).disconnect(provider)
    settle(ls)
    [resp] = received(caller, "service_response")
    assert resp["id"] == "c" and resp["result"] is False and "disconnected" in resp["values"]
    assert gwa.services.incoming == {} and gwa.services.offered == {}
    send(ls, gwb, caller, op="call_service", id="d", service=SVC, args={})  # and it is gone
    assert received(caller, "service_response")[0]["result"] is False


def test_a_provider_that_never_answers_times_out_on_both_sides(two: Any) -> None:
    ls, gwa, gwb = two
    provider = advertise(ls, gwa)
    caller = runner(gwb).connect()
    send(ls, gwb, caller, op="call_service", id="c", service=SVC, args={}, timeout=0.5)
    assert len(received(provider, "call_service")) == 1
    settle(ls, 1.0)
    [resp] = received(caller, "service_response")
    assert resp["result"] is False and resp["values"] == "Timeout exceeded"
    assert gwa.services.incoming == {}  # the held query was answered, not left open
    # without a timeout of its own the call waits service_timeout_s (5 s)
    send(ls, gwb, caller, op="call_service", id="e", service=SVC, args={})
    settle(ls, 2.0)
    assert received(caller, "service_response") == []
    settle(ls, 4.0)
    assert received(caller, "service_response")[0]["result"] is False


def test_the_queryable_answers_a_raw_query_and_refuses_bad_args(two: Any) -> None:
    ls, gwa, gwb = two
    provider = advertise(ls, gwa)
    key = keys.key(WS, "ros.service", topic=SVC.strip("/"))
    got: list[Any] = []
    gwb.request(key, RosServiceCall(Header(), SVC, "[1, 2", "test"), got.append)
    settle(ls)
    [[(_k, bad)]] = got
    assert isinstance(bad, RosServiceResponse) and bad.result is False and "args_json" in json.loads(bad.values_json)
    assert received(provider, "call_service") == []


def test_workspace_and_rosapi_services_are_not_relayed(two: Any) -> None:
    ls, _gwa, gwb = two
    caller = runner(gwb).connect()
    send(ls, gwb, caller, op="call_service", id="t", service="/rosapi/get_time", args={})
    assert received(caller, "service_response")[0]["result"] is True
    assert "ros_srv_out" not in gwb.counters


def test_calls_from_other_gateways_are_bounded() -> None:
    ls = Lockstep(WS, health=False)
    try:
        gwa = ls.add(Gateway, "gwa", {"max_remote_calls": 2})
        gwb = ls.add(Gateway, "gwb", {})
        assert isinstance(gwa, Gateway) and isinstance(gwb, Gateway)
        provider = advertise(ls, gwa)
        caller = runner(gwb).connect()
        for i in range(3):
            runner(gwb).feed(caller, json.dumps({"op": "call_service", "id": i, "service": SVC, "args": {}}))
        settle(ls)
        [refused] = received(caller, "service_response")
        assert refused["result"] is False and "pending" in refused["values"]
        assert len(received(provider, "call_service")) == 2
        assert gwa.counters["ros_srv_refused"] == 1
    finally:
        ls.close()


def test_hub_reports_a_service_gone_only_when_its_last_provider_here_went() -> None:
    hub = Hub(relay_services=True)
    c1, c2 = hub.open_client(), hub.open_client()
    adv = json.dumps({"op": "advertise_service", "service": SVC, "type": "t/T"})
    hub.receive(c1, adv, 0.0)
    hub.receive(c2, adv, 0.0)  # c2 takes it over
    assert [type(e) for e in hub.take_events()] == [ServiceAdvertised, ServiceAdvertised]
    hub.close_client(c1, 0.0)
    assert not [e for e in hub.take_events() if isinstance(e, ServiceUnadvertised)]
    hub.call_from_remote(9, SVC, {"a": 1}, 0.5, 0.0)
    [req] = [json.loads(x) for x in c2.data_to_send() if isinstance(x, str)]
    assert req["op"] == "call_service" and req["args"] == {"a": 1}
    hub.tick(1.0)  # the remote call's own deadline
    assert hub.take_events() == [RemoteServiceAnswered(9, SVC, False, "Timeout exceeded")]
    hub.receive(c2, json.dumps({"op": "unadvertise_service", "service": SVC}), 1.0)
    assert hub.take_events() == [ServiceUnadvertised(SVC)]
    hub.call_from_remote(10, SVC, {}, 0.0, 1.0)
    assert hub.take_events() == [RemoteServiceAnswered(10, SVC, False, f"Service {SVC} does not exist")]
