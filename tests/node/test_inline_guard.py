"""The node kit's guard on the inline receive path: a sample that finds its
node idle is handled on zenoh's own thread (the process driver's default),
and its handler's failures are counted and survived exactly as on the
queued path, zenoh's thread goes on, and a fatal error still stops the node."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import pytest

from sarw_edge.bus.zenoh_bus import ZenohBus, ZenohSettings, open_bus
from sarw_edge.errors import FatalError
from sarw_edge.node.base import NodeContext
from sarw_edge.node.clock import WallClock
from sarw_edge.node.process import run_node
from sarw_edge.protocol.frames import GameEvent, Header
from sarw_testkit.procs import free_port, wait_for
from tests.node.test_node_guard import Flaky, FlakyParams

WS = "ig"


class InlineFlaky(Flaky):
    """Flaky, also noting the thread each event ran on; ``post-bug`` posts a
    raising thunk straight to the inbox (it runs right after, on the same
    thread)."""

    KIND = "inline-flaky"

    def start(self) -> None:
        super().start()
        self.tick_hz = 0.0  # idle between samples: they are handled inline
        self.threads: set[str] = set()

    def on_event(self, key: str, ev: GameEvent) -> None:
        self.threads.add(threading.current_thread().name)
        if ev.kind == "post-bug":
            self.bus.inbox.post(lambda: 1 / 0)
            return
        super().on_event(key, ev)


@pytest.fixture(scope="module")
def pair() -> Iterator[tuple[ZenohBus, ZenohBus]]:
    """Two peer sessions on 127.0.0.1: the node's and the sender's."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    with (
        open_bus(WS, ZenohSettings(mode="peer", listen=(ep,), multicast_scouting=False)) as node_bus,
        open_bus(
            WS, ZenohSettings(mode="peer", connect=(ep,), listen=("tcp/127.0.0.1:0",), multicast_scouting=False)
        ) as sender,
    ):
        yield node_bus, sender


class Running:
    """An :class:`InlineFlaky` under :func:`run_node` on its own thread."""

    def __init__(self, bus: ZenohBus, inline: bool) -> None:
        ctx = NodeContext(WS, "dev", "f", InlineFlaky.KIND, bus, WallClock(), health_hz=0.5)
        self.node = InlineFlaky(ctx, FlakyParams(fatal_on="boom", watch_tokens=False))
        self.stop = threading.Event()
        self.raised: list[BaseException] = []
        self.thread = threading.Thread(target=self._run, args=(inline,), name="node-thread", daemon=True)
        self.thread.start()
        assert wait_for(lambda: self.node.state == "running", 20)

    def _run(self, inline: bool) -> None:
        try:
            run_node(self.node, self.stop, inline=inline)
        except BaseException as err:
            self.raised.append(err)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(10)


def _send(sender: ZenohBus, key: str, *kinds: str) -> None:
    for kind in kinds:
        sender.publish(key, GameEvent(Header(), kind))


@pytest.mark.parametrize("inline", [True, False], ids=["inline", "queued"])
def test_a_raising_handler_is_counted_and_the_node_goes_on(pair: tuple[ZenohBus, ZenohBus], inline: bool) -> None:
    node_bus, sender = pair
    run = Running(node_bus, inline)
    node = run.node
    key = node.key("game.events")
    try:
        # the subscription must have reached the sender before the test counts
        assert wait_for(lambda: (_send(sender, key, "warm"), "warm" in node.seen)[1], 20)
        inline_before = node_bus.inbox.inline_runs
        _send(sender, key, "bug", "bad", "post-bug", "bug", "bad", "ok")
        assert wait_for(lambda: "ok" in node.seen, 20), node.errors.counts
        assert node.errors.counts == {"on_event:KeyError": 2, "inbox:ZeroDivisionError": 1}
        assert node.rejections.counts == {"invalid:kind": 2}
        assert run.thread.is_alive() and not run.raised
        # zenoh's thread survived the failures: later samples still arrive
        _send(sender, key, "after")
        assert wait_for(lambda: "after" in node.seen, 20)
        ran_inline = node_bus.inbox.inline_runs - inline_before
        on_other_threads = node.threads - {"node-thread"}
        if inline:  # an idle node: the samples ran on zenoh's thread, not the node's
            assert ran_inline >= 1 and on_other_threads
        else:
            assert ran_inline == 0 and not on_other_threads
    finally:
        run.close()


@pytest.mark.parametrize("inline", [True, False], ids=["inline", "queued"])
def test_a_fatal_error_stops_the_node_and_nothing_runs_after_it(pair: tuple[ZenohBus, ZenohBus], inline: bool) -> None:
    node_bus, sender = pair
    run = Running(node_bus, inline)
    node = run.node
    key = node.key("game.events")
    try:
        assert wait_for(lambda: (_send(sender, key, "warm"), "warm" in node.seen)[1], 20)
        _send(sender, key, "boom", "late", "late")
        run.thread.join(20)
        assert not run.thread.is_alive()
        assert len(run.raised) == 1 and isinstance(run.raised[0], FatalError)
        assert "late" not in node.seen
        assert node.state != "running"
    finally:
        run.close()


def test_guard_thunk_lets_only_a_fatal_error_escape(pair: tuple[ZenohBus, ZenohBus]) -> None:
    node_bus, _ = pair
    ctx = NodeContext(WS, "dev", "g", InlineFlaky.KIND, node_bus, WallClock())
    node = InlineFlaky(ctx, FlakyParams())
    seen: list[Any] = []
    node.guard_thunk(seen.append, (1,))
    node.guard_thunk(lambda: [][0], ())
    assert seen == [1] and node.errors.counts == {"inbox:IndexError": 1}
    with pytest.raises(FatalError):
        node.guard_thunk(_fatal, ())


def _fatal() -> None:
    raise FatalError("state gone")
