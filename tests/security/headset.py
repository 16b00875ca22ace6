"""A headset's app as a test probe: connect to a gateway over wss, verifying
its certificate against the workspace CA, and call the workspace's claim and
release services for a human the token speaks for and for another one.

    python -m tests.security.headset wss://192.0.2.3:9090/?token=T ca.pem

Prints one JSON object with each call's answer.
"""

from __future__ import annotations

import asyncio
import json
import ssl
import sys
from typing import Any

from websockets.asyncio.client import connect


async def main(url: str, ca: str, hologram: str = "apple") -> dict[str, Any]:
    ctx = ssl.create_default_context(cafile=ca)  # the gateway's name (its lab address) is in its certificate
    out: dict[str, Any] = {}
    async with connect(url, ssl=ctx, open_timeout=20) as ws:
        for n, (service, agent) in enumerate([("claim", "h1"), ("release", "h1"), ("claim", "h2"), ("release", "h2")]):
            call = {"op": "call_service", "id": str(n), "service": f"/sarw/{service}"}
            call["args"] = {"hologram_id": hologram, "agent_id": agent}
            await ws.send(json.dumps(call))
            while True:
                msg = json.loads(await asyncio.wait_for(ws.recv(), 20))
                if msg.get("op") == "service_response" and msg.get("id") == str(n):
                    out[f"{service}_{agent}"] = msg
                    break
    return out


if __name__ == "__main__":
    print(json.dumps(asyncio.run(main(sys.argv[1], sys.argv[2]))), flush=True)
