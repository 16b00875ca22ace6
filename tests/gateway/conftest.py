"""A gateway node on real sockets (127.0.0.1, a free port) in this process:
the node thread runs :func:`run_node` on an in-memory bus, its WebSocket
server runs on its own asyncio thread, as in a device process."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from sarw_edge.bus.memory import MemoryNetwork
from sarw_edge.kinds.gateway import Gateway
from sarw_edge.node.base import Node, NodeContext
from sarw_edge.node.clock import WallClock
from sarw_edge.node.params import parse_params
from sarw_edge.node.process import run_node


@contextlib.contextmanager
def running_gateway(
    params: dict[str, Any] | None = None, network: MemoryNetwork | None = None, node_id: str = "gw"
) -> Iterator[Gateway]:
    with running_node(Gateway, {"port": 0, "host": "127.0.0.1", **(params or {})}, network, node_id) as node:
        yield node


N = TypeVar("N", bound=Node[Any])


@contextlib.contextmanager
def running_node(
    cls: type[N], params: dict[str, Any], network: MemoryNetwork | None = None, node_id: str = "n"
) -> Iterator[N]:
    """A node of kind ``cls`` on its own thread (its process loop), on ``network``."""
    net = network or MemoryNetwork()
    bus = net.endpoint("test", node_id)
    ctx = NodeContext(workspace="test", device_id="dev", node_id=node_id, kind=cls.KIND, bus=bus, clock=WallClock())
    node = cls(ctx, parse_params(cls.Params, params))
    stop = threading.Event()
    errors: list[BaseException] = []

    def run() -> None:
        try:
            run_node(node, stop)
        except BaseException as err:
            errors.append(err)

    t = threading.Thread(target=run, name=f"node-{node_id}", daemon=True)
    t.start()
    deadline = time.monotonic() + 20
    while node.state != "running" and not errors and time.monotonic() < deadline:
        time.sleep(0.01)
    if errors:
        raise errors[0]
    try:
        yield node
    finally:
        stop.set()
        t.join(10)


def wait_until(cond: Callable[[], bool], timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


class Inbox:
    """A roslibpy callback that keeps what it gets (thread-safe)."""

    def __init__(self) -> None:
        self.items: list[Any] = []
        self.lock = threading.Lock()

    def __call__(self, m: Any) -> None:
        with self.lock:
            self.items.append(m)

    def __len__(self) -> int:
        return len(self.items)


def ros_client(port: int, timeout: float = 15.0) -> Any:
    """A roslibpy client (asyncio transport) connected to 127.0.0.1:port."""
    import roslibpy

    ros = roslibpy.Ros("127.0.0.1", port, transport="asyncio")
    ros.run(timeout=timeout)
    return ros
