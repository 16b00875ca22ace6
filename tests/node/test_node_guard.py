"""The node kit's one guard: input errors are rejections, bugs
are counted and survived, a corrupt state stops the node with a clear message."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import pytest

from sarw_edge.errors import FatalError, ValidationError
from sarw_edge.node import Lockstep, Node
from sarw_edge.protocol.frames import GameEvent, Header


@dataclass(frozen=True)
class FlakyParams:
    tick_fails: bool = False
    fatal_on: str = ""
    watch_tokens: bool = True


class Flaky(Node[FlakyParams]):
    """Fails in every way a node can: on input, in a tick, in a liveliness
    event, in a thunk posted straight to its inbox."""

    KIND = "flaky"
    Params = FlakyParams

    def start(self) -> None:
        self.tick_hz = 10.0
        self.ticks = 0
        self.seen: list[str] = []
        self.subscribe(self.pattern("game.events"), GameEvent, self.on_event)
        if self.params.watch_tokens:
            self.watch(self.pattern("live"), self.on_token)

    def on_event(self, key: str, ev: GameEvent) -> None:
        if ev.kind == self.params.fatal_on:
            raise FatalError("the table disagrees with itself")
        if ev.kind == "bad":
            raise ValidationError("kind", "a known event", ev.kind)
        if ev.kind == "bug":
            raise KeyError(ev.kind)
        self.seen.append(ev.kind)

    def on_token(self, key: str, alive: bool) -> None:
        raise ZeroDivisionError("liveliness")

    def tick(self, now: float) -> None:
        self.ticks += 1
        if self.params.tick_fails:
            raise RuntimeError("tick bug")


def _event(kind: str) -> GameEvent:
    return GameEvent(Header(), kind)


def test_rejections_and_bugs_are_counted_and_the_node_goes_on(caplog: pytest.LogCaptureFixture) -> None:
    ls = Lockstep("g", strict=False)
    node = ls.add(Flaky, "f", {"tick_fails": True})
    probe = ls.network.endpoint("g", "probe")
    key = node.key("game.events")
    with caplog.at_level(logging.WARNING):
        for kind in ("bad", "bad", "bug", "bug", "ok"):
            probe.publish(key, _event(kind))
        token = probe.declare_token(node.key("live", device_id="d", node_id="x", incarnation="1"))
        node.bus.inbox.post(lambda: 1 / 0)
        ls.run_until(1.0)
    token.undeclare()
    assert node.seen == ["ok"]
    assert node.rejections.counts == {"invalid:kind": 2}
    assert node.errors.counts["on_event:KeyError"] == 2
    assert node.errors.counts["on_token:ZeroDivisionError"] >= 1
    assert node.errors.counts["inbox:ZeroDivisionError"] == 1
    assert node.errors.counts["tick:RuntimeError"] == node.ticks >= 10  # every tick failed, every tick ran
    assert "tick:RuntimeError" in node.errors.last or "on_" in node.errors.last
    # a bug is logged with its traceback once per cause, not once per failure
    tracebacks = [r for r in caplog.records if "Traceback" in r.getMessage() and "tick bug" in r.getMessage()]
    assert len(tracebacks) == 1
    ls.close()


def test_health_reports_the_errors() -> None:
    ls = Lockstep("g", strict=False)
    node = ls.add(Flaky, "f", {"tick_fails": True})
    probe = ls.network.endpoint("g", "probe")
    got = []
    probe.subscribe(node.pattern("health"), lambda k, f: got.append(f))
    ls.run_until(2.5)
    assert got and got[-1].errors.get("tick:RuntimeError", 0) >= 10
    assert got[-1].last_error.startswith("tick:RuntimeError: tick bug")
    ls.close()


def test_a_corrupt_state_stops_the_node() -> None:
    ls = Lockstep("g", strict=False)
    node = ls.add(Flaky, "f", {"fatal_on": "boom"})
    probe = ls.network.endpoint("g", "probe")
    probe.publish(node.key("game.events"), _event("boom"))
    with pytest.raises(FatalError, match="disagrees"):
        ls.run_until(0.5)


def test_strict_lockstep_re_raises_a_bug_once_counted() -> None:
    ls = Lockstep("g")
    node = ls.add(Flaky, "f", {"watch_tokens": False})
    probe = ls.network.endpoint("g", "probe")
    probe.publish(node.key("game.events"), _event("bad"))  # a rejection is never raised
    ls.settle()
    probe.publish(node.key("game.events"), _event("bug"))
    with pytest.raises(KeyError):
        ls.settle()
    assert node.errors.counts == {"on_event:KeyError": 1}
