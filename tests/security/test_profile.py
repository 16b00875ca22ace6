"""Sessions listen on loopback unless told otherwise; ``up`` warns about a
plain listener beyond loopback."""

from __future__ import annotations

import json
import logging

import pytest

from sarw_edge.bus.zenoh_bus import ZenohSettings
from sarw_edge.runtime.device import beyond_loopback, node_endpoint, parse_device
from sarw_edge.runtime.supervisor import Supervisor


@pytest.mark.parametrize(("mode", "want"), [("peer", "tcp/127.0.0.1:0"), ("router", "tcp/127.0.0.1:7447")])
def test_a_session_without_listen_endpoints_listens_on_loopback(mode: str, want: str) -> None:
    # zenoh's own default is every interface (tcp/[::]:0 for a peer)
    conf = ZenohSettings(mode=mode).to_config()
    assert json.loads(conf.get_json("listen/endpoints")) == [want]


def test_endpoints_beyond_loopback() -> None:
    assert not beyond_loopback("tcp/127.0.0.1:7447") and not beyond_loopback("tcp/localhost:1")
    assert beyond_loopback("tcp/0.0.0.0:7447") and beyond_loopback("tls/192.0.2.1:7447")
    assert node_endpoint(("tls/192.0.2.1:7447", "tcp/0.0.0.0:7448")) == "tcp/127.0.0.1:7448"


def test_up_warns_about_a_plain_listener_beyond_loopback(caplog: pytest.LogCaptureFixture) -> None:
    text = "workspace: w\ndevice: d\nzenoh:\n  listen: [tcp/127.0.0.1:7447, tcp/0.0.0.0:7448]\nnodes: []\n"
    sup = Supervisor(parse_device(text))
    with caplog.at_level(logging.WARNING, "sarw_edge.up"):
        sup._warn_exposed()
    (rec,) = caplog.records
    assert "tcp/0.0.0.0:7448 beyond loopback without TLS" in rec.getMessage()
    caplog.clear()
    quiet = Supervisor(parse_device(text.replace(", tcp/0.0.0.0:7448", "")))
    with caplog.at_level(logging.WARNING, "sarw_edge.up"):
        quiet._warn_exposed()
    assert caplog.records == []
