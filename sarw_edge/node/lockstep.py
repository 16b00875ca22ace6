"""The in-process lockstep driver: every node in one process, on an in-memory
bus, under a simulated clock that advances only when every node has handled
the current instant. Deterministic for a seed.

Each instant: the clock is set to the earliest due tick (or query timeout);
the timeouts due fire; the nodes due tick in the order they were added; then every inbox is drained, round-robin in that
order, until all are empty (messages sent during an instant are delivered in
the same instant, as on a zero-latency network).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, TypeVar

from sarw_edge.bus.memory import MemoryBus, MemoryNetwork
from sarw_edge.errors import SarwError
from sarw_edge.node.base import Node, NodeContext
from sarw_edge.node.clock import SimClock
from sarw_edge.node.params import parse_params

N = TypeVar("N", bound=Node[Any])

_EPS = 1e-9


@dataclass
class _Slot:
    node: Node[Any]
    bus: MemoryBus
    next_tick: float
    next_health: float


class Lockstep:
    """Drive nodes in lockstep. ``seed`` seeds every node (node ``i`` gets
    ``seed * 1000 + i``)."""

    def __init__(
        self,
        workspace: str = "sim",
        seed: int = 0,
        start: float = 0.0,
        health: bool = True,
        strict: bool = True,
        meter: bool = False,
    ) -> None:
        self.workspace = workspace
        #: a node's bug (not a rejection) is re-raised once counted, so a test
        #: or a study sees it; ``strict=False`` lets the nodes go on, as a process does
        self.strict = strict
        self.seed = seed
        self.clock = SimClock(start)
        self.network = MemoryNetwork(now=self.clock.now)
        self.slots: list[_Slot] = []
        self.health = health
        self.log = logging.getLogger("sarw_edge.lockstep")
        self._counter = 0
        #: with ``meter``: CPU seconds (this thread's) spent per endpoint name
        #: (a node's id): its ticks, health frames and the handlers its inbox ran
        self.cpu: dict[str, float] | None = {} if meter else None

    def add(
        self,
        cls: type[N],
        node_id: str,
        params: Any = None,
        device_id: str = "sim",
        incarnation: str | None = None,
    ) -> N:
        """Create, open and schedule a node. ``params`` is the node's Params
        instance or a mapping parsed strictly into it."""
        if params is None or isinstance(params, dict):
            params = parse_params(cls.Params, params or {}, f"{node_id}.params")
        bus = self.network.endpoint(self.workspace, node_id)
        ctx = NodeContext(
            workspace=self.workspace,
            device_id=device_id,
            node_id=node_id,
            kind=cls.KIND,
            bus=bus,
            clock=self.clock,
            seed=self.seed * 1000 + self._counter,
            log=logging.getLogger(f"sarw_edge.{device_id}.{node_id}"),
            simulated=True,
            raise_errors=self.strict,
        )
        if incarnation is not None:
            ctx.incarnation = incarnation
        self._counter += 1
        node = cls(ctx, params)
        node.open()
        now = self.clock.now()
        self.slots.append(_Slot(node, bus, now, now + 1.0 / ctx.health_hz))
        self.settle()
        return node

    def node(self, node_id: str) -> Node[Any]:
        for s in self.slots:
            if s.node.node_id == node_id:
                return s.node
        raise KeyError(node_id)

    def kill(self, node_id: str) -> None:
        """The node dies without closing (as SIGKILL): its declarations vanish."""
        for s in list(self.slots):
            if s.node.node_id == node_id:
                self.network.drop(s.bus)
                self.slots.remove(s)
                self.settle()
                return
        raise KeyError(node_id)

    def partition(self, node_ids: Iterable[str]) -> None:
        """Cut these nodes off from the rest (a host whose link is lost), until
        :meth:`heal`; see :meth:`MemoryNetwork.partition`."""
        self.network.partition(node_ids)
        self.settle()

    def heal(self) -> None:
        self.network.heal()
        self.settle()

    def remove(self, node_id: str) -> None:
        """Stop a node cleanly."""
        for s in list(self.slots):
            if s.node.node_id == node_id:
                s.node.close()
                s.bus.close()
                self.slots.remove(s)
                self.settle()
                return
        raise KeyError(node_id)

    def settle(self, limit: int = 1_000_000) -> int:
        """Drain every inbox until all are empty (the nodes' and any other
        endpoint's on the network, such as a test's probe), in the order they
        joined. Returns thunks run."""
        total = 0
        while True:
            ran = 0
            nodes = {id(s.bus): s.node for s in self.slots}
            for bus in list(self.network.endpoints):
                if bus.inbox.empty():
                    continue
                node = nodes.get(id(bus))
                t0 = time.thread_time() if self.cpu is not None else 0.0
                ran += node.serve_inbox(limit=10_000) if node is not None else bus.inbox.drain(limit=10_000)
                if self.cpu is not None:
                    self.cpu[bus.name] = self.cpu.get(bus.name, 0.0) + time.thread_time() - t0
            total += ran
            if ran == 0:
                return total
            if total > limit:
                raise SarwError(f"lockstep: more than {limit} messages in one instant (a message loop?)")

    def _due(self) -> float:
        t = self.network.next_timer()
        for s in self.slots:
            if s.node.tick_hz > 0:
                t = min(t, s.next_tick)
            t = min(t, s.node.tick_at)
            if self.health:
                t = min(t, s.next_health)
        return t

    def step(self) -> float:
        """Advance to the next instant and run it. Returns the new time."""
        t = self._due()
        if math.isinf(t):
            self.settle()
            return self.clock.now()
        self.clock.set(max(t, self.clock.now()))
        now = self.clock.now()
        if self.network.fire_due(now + _EPS):  # query timeouts
            self.settle()
        for s in list(self.slots):
            t0 = time.thread_time() if self.cpu is not None else 0.0
            if s.node.tick_hz > 0 and s.next_tick <= now + _EPS:
                s.node.tick_at = math.inf
                s.node.step(now)
                period = 1.0 / s.node.tick_hz
                s.next_tick += period
                if s.next_tick <= now + _EPS:  # a node that changed its rate
                    s.next_tick = now + period
            elif s.node.tick_at <= now + _EPS:  # an extra tick the node asked for
                s.node.tick_at = math.inf
                s.node.step(now)
            if self.health and s.next_health <= now + _EPS:
                s.node.report_health()
                s.next_health = now + 1.0 / s.node.ctx.health_hz
            if self.cpu is not None:
                self.cpu[s.bus.name] = self.cpu.get(s.bus.name, 0.0) + time.thread_time() - t0
            self.settle()
        return now

    def run_until(
        self, t_end: float | None = None, until: Callable[[], bool] | None = None, max_steps: int = 10_000_000
    ) -> float:
        """Step until simulated time reaches ``t_end`` or ``until()`` holds."""
        for _ in range(max_steps):
            if until is not None and until():
                break
            if t_end is not None and self._due() > t_end + _EPS:
                self.clock.set(max(t_end, self.clock.now()))
                self.settle()
                break
            self.step()
        return self.clock.now()

    def close(self) -> None:
        for s in list(self.slots):
            s.node.close()
            s.bus.close()
        self.slots.clear()
