"""The process driver's loop: one node, a wall clock, any bus with an inbox.

:func:`run_node` is transport-agnostic; :mod:`sarw_edge.runtime` opens the
Zenoh bus and calls it in each node process.
"""

from __future__ import annotations

import gc
import math
import threading
import time
from typing import Any

from sarw_edge.node.base import Node


def run_node(
    node: Node[Any], stop: threading.Event, max_wait: float = 0.05, inline: bool = True, freeze_gc: bool = False
) -> None:
    """Open ``node``, then serve its inbox and ticks until ``stop`` is set;
    always close it. Ticks keep their phase: a slow tick is not followed by a
    burst of catch-up ticks. Ticks, health and the inbox run under the node's
    guard (:meth:`Node.guarded`): only a :class:`~sarw_edge.errors.FatalError`
    ends the loop. With ``inline``, a sample that finds the node idle is
    handled on the transport's thread at once (see
    :class:`~sarw_edge.bus.base.Inbox`); ticks, health frames, ``open`` and
    ``close`` hold the inbox's run lock, so no handler runs beside them.

    With ``freeze_gc`` (a process of its own: a node process), once the node
    is open what it built to start (modules, models, tables) is frozen out
    of the garbage collector's view (``gc.freeze``), so a full
    collection scans only what the node made since: in a gateway under the
    benchmark's load one took 41 ms before (every handler waiting on it),
    and young-generation collections come every few milliseconds."""
    clock = node.clock
    inbox = node.bus.inbox
    with inbox.hold():
        node.open()
        if freeze_gc:
            gc.collect()
            gc.freeze()
    inbox.inline = inline
    try:
        now = clock.now()
        next_tick = now
        next_health = now
        health_period = 1.0 / node.ctx.health_hz
        while not stop.is_set():
            now = clock.now()
            if node.tick_hz > 0 and now >= next_tick:
                with inbox.hold():
                    node.tick_at = math.inf
                    node.step(clock.now())  # the time it runs (a handler may have held it)
                period = 1.0 / node.tick_hz
                next_tick += period
                if next_tick < now:
                    next_tick = now + period
            elif now >= node.tick_at:  # an extra tick the node asked for
                with inbox.hold():
                    node.tick_at = math.inf
                    node.step(clock.now())
            if now >= next_health:
                with inbox.hold():
                    node.report_health()
                next_health = now + health_period
            deadline = min(next_tick if node.tick_hz > 0 else now + max_wait, next_health, now + max_wait, node.tick_at)
            wait = max(0.0, deadline - clock.now())
            node.serve_inbox(timeout=wait if wait > 0 else 0.0)
    finally:
        inbox.inline = False
        with inbox.hold():
            node.close()
        # let undeclarations leave before the session closes
        time.sleep(0.01)
