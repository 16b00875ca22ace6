"""Failed authentication is throttled per source address and logged once per
window; a token never appears in a log line; a headset verifies the gateway's
``wss`` certificate against the workspace CA."""

from __future__ import annotations

import asyncio
import logging
import ssl
from pathlib import Path

import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import InvalidStatus

from sarw_edge.gateway.throttle import AuthThrottle, redact
from sarw_edge.security.issue import make_certs
from sarw_testkit.procs import copy_lab
from tests.gateway.conftest import running_gateway

SECRET = "s3cret-do-not-log"


def test_the_throttle_blocks_an_address_that_keeps_failing() -> None:
    t = AuthThrottle(max_failures=3, window_s=10.0, block_s=5.0, max_block_s=20.0)
    lines = [t.failed("10.0.0.9", 0.1 * i) for i in range(3)]
    assert lines[0] == "1 failed authentication(s) from 10.0.0.9"
    assert lines[1] is None and "refusing it unchecked for 5 s" in str(lines[2])
    assert t.blocked("10.0.0.9", 1.0) and not t.blocked("10.0.0.8", 1.0)
    assert not t.blocked("10.0.0.9", 5.3)
    for i in range(3):  # blocked again soon after: twice as long
        line = t.failed("10.0.0.9", 6.0 + 0.1 * i)
    assert "for 10 s" in str(line) and t.blocked("10.0.0.9", 15.0)
    t.succeeded("10.0.0.9")
    assert not t.blocked("10.0.0.9", 15.0)
    assert redact("GET /?token=abc&x=1 Authorization: Bearer xyz") == (
        "GET /?token=<redacted>&x=1 Authorization: Bearer <redacted>"
    )


async def _try(port: int, token: str) -> int:
    try:
        async with connect(f"ws://127.0.0.1:{port}/?token={token}", open_timeout=5):
            return 101
    except InvalidStatus as err:
        return int(err.response.status_code)


def test_guessing_tokens_is_throttled_and_no_token_is_logged(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    with running_gateway({"tokens": [SECRET]}) as node:

        async def guess() -> list[int]:
            return [await _try(node.port, f"guess{i}") for i in range(30)]

        codes = asyncio.run(guess())
        assert codes[:5] == [401] * 5 and set(codes[5:]) == {429}
        assert asyncio.run(_try(node.port, SECRET)) == 429  # even the right token waits out the block
        assert node.server is not None
        assert node.server.refused == 5 and node.server.throttle.throttled == 26
    refusals = [r for r in caplog.records if "failed authentication" in r.getMessage()]
    assert 1 <= len(refusals) <= 3  # not one line per attempt
    # every line the gateway's process logs (this test's own client aside), at debug level
    server = [r.getMessage() for r in caplog.records if not r.name.startswith("websockets.client")]
    assert any("token=<redacted>" in line for line in server)  # the request lines are there, redacted
    text = "\n".join(server)
    assert "guess" not in text and SECRET not in text


def test_a_headset_verifies_the_gateways_wss_certificate_with_the_workspace_ca(tmp_path: Path) -> None:
    copy_lab(tmp_path)
    make_certs(sorted(tmp_path.glob("*.yaml")))
    certs = tmp_path / "certs"
    params = {"tokens": [SECRET], "tls_cert": str(certs / "hololens-gw.pem"), "tls_key": str(certs / "hololens-gw.key")}
    with running_gateway(params) as node:
        trusting = ssl.create_default_context(cafile=str(certs / "ca.pem"))
        trusting.check_hostname = False  # the lab address is in the certificate; here it is 127.0.0.1

        async def go(ctx: ssl.SSLContext) -> bool:
            async with connect(f"wss://127.0.0.1:{node.port}/?token={SECRET}", ssl=ctx, open_timeout=5):
                return True

        assert asyncio.run(go(trusting))
        with pytest.raises(ssl.SSLCertVerificationError):
            asyncio.run(go(ssl.create_default_context()))  # the system's CAs do not know the workspace CA
