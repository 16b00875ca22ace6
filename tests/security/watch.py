"""A probe for tests across hosts: subscribe to key expressions and print one
JSON line per frame (arrival time, key, frame as canonical JSON), or per
rejected sample; ``--raw`` prints undecoded samples (key and size).

    python -m tests.security.watch --connect tcp/127.0.0.1:7447 'sarw/lab/game/events' ...

Flags after the key expressions are the session flags of ``sarw-edge``
(``--connect``, ``--tls DIR``, ``--identity NAME``, ``--cfg``). Runs until
SIGTERM or ``--for`` seconds.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from typing import Any

from sarw_edge.bus.zenoh_bus import open_bus
from sarw_edge.cli import add_zenoh_flags, zenoh_settings
from sarw_edge.protocol.codec import to_json
from sarw_edge.runtime.inspect import client_settings


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("keyexprs", nargs="+")
    p.add_argument("--workspace", default="lab")
    p.add_argument("--for", dest="duration", type=float, default=3600.0)
    p.add_argument("--raw", action="store_true")
    add_zenoh_flags(p)
    ns = p.parse_args(argv)
    stop = False

    def on_signal(_s: int, _f: Any) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    def emit(obj: dict[str, Any]) -> None:
        print(json.dumps({"t": time.time(), **obj}), flush=True)

    with open_bus(ns.workspace, client_settings(zenoh_settings(ns))) as bus:
        bus.reject = lambda key, err: emit({"key": key, "rejected": err.cause})
        for ke in ns.keyexprs:
            if ns.raw:
                bus.subscribe_raw(ke, lambda k, data, enc: emit({"key": k, "bytes": len(data)}))
            else:
                bus.subscribe(ke, lambda k, f: emit({"key": k, "frame": json.loads(to_json(f))}))
        emit({"ready": True})
        deadline = time.monotonic() + ns.duration
        while not stop and time.monotonic() < deadline:
            bus.inbox.drain(timeout=0.1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
