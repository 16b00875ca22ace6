"""The rclpy side of the bridge: a private context, one node, an executor
thread, QoS profiles from the device file.

rclpy's callbacks run on the executor's thread; each posts the message into
the sarw node's inbox, so every handler runs on the node's own thread (as
bus handlers do). Inputs are kept newest-first per topic: a burst the node
cannot keep up with replaces the message waiting on that topic (counted)
instead of queueing without bound.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from sarw_edge.errors import ConfigError
from sarw_edge.ros2.params import QosSpec

Handler = Callable[[str, Any, float], None]  # (topic, message, received wall time)


def qos_profile(spec: QosSpec, where: str) -> QoSProfile:
    rel = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}.get(spec.reliability)
    dur = {"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}.get(
        spec.durability
    )
    if rel is None:
        raise ConfigError(
            f"{where}.reliability: expected reliable or best_effort, got {spec.reliability!r}", field=where
        )
    if dur is None:
        raise ConfigError(
            f"{where}.durability: expected volatile or transient_local, got {spec.durability!r}", field=where
        )
    if spec.depth < 1:
        raise ConfigError(f"{where}.depth: expected >= 1, got {spec.depth}", field=where)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=spec.depth, reliability=rel, durability=dur)


class RosSide:
    """One rclpy node in its own context, spun on a daemon thread."""

    def __init__(
        self, name: str, namespace: str, domain_id: int, post: Callable[..., None], on_replaced: Callable[[str], None]
    ) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id if domain_id >= 0 else None)
        self.node = rclpy.create_node(name, namespace=namespace or None, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._post = post
        self._on_replaced = on_replaced
        self._lock = threading.Lock()
        self._waiting: dict[str, tuple[Any, float]] = {}
        self._handlers: dict[str, Handler] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="rclpy", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._stop.is_set() and self.context.ok():
                self.executor.spin_once(timeout_sec=0.1)
        except (ExternalShutdownException, rclpy.executors.ShutdownException):
            pass
        except Exception:
            if not self._stop.is_set():  # closing while a spin was under way: rcl says the context went
                raise

    def subscribe(self, msg_type: Any, topic: str, qos: QoSProfile, handler: Handler) -> None:
        self._handlers[topic] = handler

        def on_msg(msg: Any) -> None:
            received = time.time()
            with self._lock:
                replaced = topic in self._waiting
                self._waiting[topic] = (msg, received)
            if replaced:
                self._post(self._on_replaced, topic)
            else:
                self._post(self._deliver, topic)

        self.node.create_subscription(msg_type, topic, on_msg, qos)

    def _deliver(self, topic: str) -> None:
        with self._lock:
            msg, received = self._waiting.pop(topic)
        self._handlers[topic](topic, msg, received)

    def publisher(self, msg_type: Any, topic: str, qos: QoSProfile) -> Any:
        return self.node.create_publisher(msg_type, topic, qos)

    def close(self) -> None:
        """Stop the spin thread first (it leaves within one ``spin_once``), then
        the node and its context: the thread never spins a context shut down."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        try:
            self.node.destroy_node()
        finally:
            if self.context.ok():
                rclpy.shutdown(context=self.context)
