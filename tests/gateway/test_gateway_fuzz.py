"""A short fuzz of the gateway's message parsing (``tools/fuzz.py`` runs the
same target long): every input is taken or refused as one of the project's
errors, counted; nothing escapes. Seeded, so a failure repeats."""

from __future__ import annotations

import contextlib
import logging
import random

from sarw_edge.errors import GatewayError
from sarw_testkit.gateway_fuzz import corpus, fuzz_gateway, world


def test_fuzzed_inputs_are_taken_or_refused_never_raised() -> None:
    logging.getLogger("sarw_edge").setLevel(logging.ERROR)  # rejections are logged once per cause; quiet here
    try:
        rng = random.Random(11)
        for data in corpus() + [rng.randbytes(rng.randrange(1, 64)) for _ in range(1500)]:
            with contextlib.suppress(GatewayError):  # refused and counted: what the gateway should do
                fuzz_gateway(data)
    finally:
        logging.getLogger("sarw_edge").setLevel(logging.NOTSET)
    gw = world().gw
    assert gw.hub.counters["errors"] > 100  # most inputs were refused, and counted
    assert gw.rejections.total > 10  # some got as far as the node and were refused there
