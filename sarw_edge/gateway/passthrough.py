"""Pass-through between gateways: a client's publication on an unmapped topic
goes over zenoh as a :class:`~sarw_edge.protocol.frames.RosMessage` on
``sarw/<ws>/ros/<topic>``, and what other gateways publish there goes to the
clients here subscribed to that topic.

A zenoh session hears its own publications. The frame is encoded once and
sent with :meth:`Bus.publish_bytes`; its bytes are remembered, so the echo is
known by its bytes on the raw subscription and skipped before any decoding
(our clients had it already, from the hub). A frame from this node that
escaped that table (it overflowed) is still known by ``header.source``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sarw_edge.errors import KeyExprError, ProtocolError
from sarw_edge.node.base import Node
from sarw_edge.protocol.codec import encode, encoding_for
from sarw_edge.protocol.frames import RosMessage
from sarw_edge.protocol.sample import decode_sample

#: (topic with its leading slash, the message's JSON text) to the hub's subscribers
Deliver = Callable[[str, str], None]

#: own publications whose echo has not come yet, at most (the oldest forgotten)
OWN_ECHOES = 4096


class PassThrough:
    """Unmapped topics of one gateway node to and from zenoh."""

    def __init__(self, node: Node[Any], deliver: Deliver, has_subscribers: Callable[[str], bool]) -> None:
        self.node = node
        self.deliver = deliver
        self.has_subscribers = has_subscribers
        self._own: dict[bytes, None] = {}
        self._keys: dict[str, str] = {}
        self._sub = node.bus.subscribe_raw(node.pattern("ros"), self._on_raw)

    def close(self) -> None:
        self._sub.undeclare()

    def _key(self, name: str) -> str:
        k = self._keys.get(name)
        if k is None:
            if len(self._keys) >= 10_000:  # clients may invent any number of topics
                self._keys.clear()
            k = self._keys[name] = self.node.key("ros", topic=name)
        return k

    def publish(self, topic: str, type_name: str, msg_json: str) -> None:
        """A client here published ``msg_json`` on the unmapped ``topic``."""
        name = topic.strip("/")  # the key's id: a ROS name without its leading slash
        try:
            k = self._key(name)
        except KeyExprError:
            self.node.count("ros_unkeyable")
            return
        self.node.count("ros_out")
        frame = RosMessage(self.node.header(stream="ros"), name, type_name, msg_json)
        data = encode(frame)
        self._own[data] = None
        if len(self._own) > OWN_ECHOES:  # echoes that never came (dropped): forget the oldest
            del self._own[next(iter(self._own))]
        self.node.bus.publish_bytes(k, data, encoding_for(frame))

    def _on_raw(self, key: str, data: bytes, encoding: str | None) -> None:
        if data in self._own:
            del self._own[data]
            return
        try:
            frame = decode_sample(key, data, RosMessage)
        except ProtocolError as err:
            self.node.rejections.record(key, err, self.node.clock.now())
            return
        self.on_frame(frame)

    def on_frame(self, frame: RosMessage) -> None:
        if frame.header.source == self.node.source:
            return  # our own publication, already delivered to our clients
        self.node.count("ros_in")
        topic = "/" + frame.topic.strip("/")
        if self.has_subscribers(topic):
            self.deliver(topic, frame.msg_json)
