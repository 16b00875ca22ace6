"""The inbox: handlers one at a time and in order, inline on the delivering
thread when the node is idle, queued for the node's thread otherwise."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import pytest

from sarw_edge.bus.base import Inbox


def test_without_inline_every_delivery_waits_for_the_drain() -> None:
    ib = Inbox()
    got: list[int] = []
    ib.deliver(got.append, 1)
    assert got == [] and not ib.empty()
    assert ib.drain() == 1 and got == [1]


def test_inline_runs_at_once_and_what_the_handler_posts_right_after() -> None:
    ib = Inbox()
    ib.inline = True
    got: list[str] = []

    def handler(x: str) -> None:
        got.append(x)
        ib.post(got.append, x + "-after")  # as the coordinator's end-of-burst flush

    ib.deliver(handler, "a")
    assert got == ["a", "a-after"] and ib.empty()
    assert ib.inline_runs == 2


def test_a_held_inbox_queues_and_keeps_the_order() -> None:
    ib = Inbox()
    ib.inline = True
    got: list[int] = []
    with ib.hold():  # a tick runs: nothing may run beside it
        t = threading.Thread(target=lambda: [ib.deliver(got.append, i) for i in range(3)])
        t.start()
        t.join(5)
        assert got == []
    ib.deliver(got.append, 3)  # queued ones first, then this
    assert got == [0, 1, 2, 3]


def test_concurrent_deliveries_run_one_at_a_time_in_each_senders_order() -> None:
    ib = Inbox()
    ib.inline = True
    inside = [0]
    overlap = [False]
    got: dict[str, list[int]] = {"a": [], "b": []}

    def handler(who: str, i: int) -> None:
        inside[0] += 1
        if inside[0] > 1:
            overlap[0] = True
        time.sleep(0.0001)
        got[who].append(i)
        inside[0] -= 1

    stop = threading.Event()

    def node_thread() -> None:
        while not stop.is_set():
            ib.drain(timeout=0.01)

    senders = [threading.Thread(target=lambda w=w: [ib.deliver(handler, w, i) for i in range(300)]) for w in "ab"]
    node = threading.Thread(target=node_thread)
    node.start()
    for s in senders:
        s.start()
    for s in senders:
        s.join(30)
    deadline = time.monotonic() + 10
    while (len(got["a"]) < 300 or len(got["b"]) < 300) and time.monotonic() < deadline:
        time.sleep(0.01)
    stop.set()
    node.join(5)
    assert not overlap[0]
    assert got["a"] == list(range(300)) and got["b"] == list(range(300))


def test_an_unexpected_error_inline_is_raised_on_the_nodes_thread() -> None:
    ib = Inbox()
    ib.inline = True

    def boom() -> None:
        raise RuntimeError("journal gone")

    ib.deliver(boom)  # the transport's thread goes on
    with pytest.raises(RuntimeError, match="journal gone"):
        ib.drain()
    got: list[int] = []
    ib.deliver(got.append, 1)  # and the inbox still works
    assert got == [1]


def test_drain_wakes_for_a_post_from_another_thread() -> None:
    ib = Inbox()
    got: list[int] = []
    threading.Timer(0.05, lambda: ib.post(got.append, 7)).start()
    t0 = time.monotonic()
    n = 0
    while n == 0 and time.monotonic() - t0 < 5:
        n = ib.drain(timeout=2.0)
    assert got == [7] and time.monotonic() - t0 < 1.5


def test_after_an_escaped_error_nothing_runs_inline_and_the_drain_raises_it_first() -> None:
    ib = Inbox()
    ib.inline = True
    counted: list[str] = []

    def guard(fn: Callable[..., None], args: tuple[Any, ...]) -> None:  # as a node's: counts a bug, not a fatal one
        try:
            fn(*args)
        except RuntimeError as err:
            counted.append(str(err))

    ib.guard = guard
    got: list[int] = []

    def bug() -> None:
        raise RuntimeError("counted")

    def fatal() -> None:
        raise MemoryError("state gone")

    ib.deliver(bug)  # counted by the guard, inline: nothing is handed over
    assert counted == ["counted"] and ib.empty()
    ib.deliver(fatal)
    ib.deliver(got.append, 1)  # the node is stopping: queued, not run
    assert got == [] and not ib.empty()
    with pytest.raises(MemoryError, match="state gone"):
        ib.drain()
    assert got == []
    assert ib.drain() == 1 and got == [1]  # a driver that goes on gets the rest in order
