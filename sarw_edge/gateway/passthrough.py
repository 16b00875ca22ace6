"""Pass-through between gateways: a client's publication on an unmapped topic
goes over zenoh as a :class:`~sarw_edge.protocol.frames.RosMessage` on
``sarw/<ws>/ros/<topic>``, and what other gateways publish there goes to the
clients here subscribed to that topic.

What comes from zenoh is checked as a client's message would be: a
RosMessage (decoded with the codec's limits: its longest string is above the
gateway's ``max_message_bytes``), whose ``msg_json`` is at most
``max_message_bytes`` of JSON, an object nested at most ``max_depth``; the
rest is a counted rejection.

A zenoh session hears its own publications. The frame is encoded once and
sent with :meth:`Bus.publish_bytes`; its bytes are remembered, so the echo is
known by its bytes on the raw subscription and skipped before any decoding
(our clients had it already, from the hub). A frame from this node that
escaped that table (it overflowed) is still known by ``header.source``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sarw_edge.errors import KeyExprError, SarwError
from sarw_edge.gateway.ops import canonical_type
from sarw_edge.gateway.payload import MAX_DEPTH, WireError, decode_object
from sarw_edge.gateway.rosmsg import TimeStyle
from sarw_edge.node.base import Node
from sarw_edge.protocol.codec import encode, encoding_for
from sarw_edge.protocol.frames import RosMessage
from sarw_edge.protocol.sample import decode_sample

#: (topic with its leading slash, the message's JSON text, the message, its type, its binding) to the hub
Deliver = Callable[[str, str, dict[str, Any], str, TimeStyle], None]

#: own publications whose echo has not come yet, at most (the oldest forgotten)
OWN_ECHOES = 4096


def spelled(type_name: str, binding: TimeStyle) -> str:
    """A type's name as a client bound so writes it: ``pkg/msg/Type`` (ROS 2) or ``pkg/Type`` (ROS 1)."""
    c = canonical_type(type_name)
    pkg, _, rest = c.partition("/")
    return f"{pkg}/msg/{rest}" if binding is TimeStyle.ROS2 and rest and "/" not in rest else c


class PassThrough:
    """Unmapped topics of one gateway node to and from zenoh."""

    def __init__(
        self,
        node: Node[Any],
        deliver: Deliver,
        has_subscribers: Callable[[str], bool],
        max_message_bytes: int,
        max_depth: int = MAX_DEPTH,
    ) -> None:
        self.node = node
        self.deliver = deliver
        self.has_subscribers = has_subscribers
        self.max_message_bytes = max_message_bytes
        self.max_depth = max_depth
        self._own: dict[bytes, None] = {}
        self._keys: dict[str, str] = {}
        self._spelled: dict[tuple[str, TimeStyle], str] = {}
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

    def publish(self, topic: str, type_name: str, msg_json: str, binding: TimeStyle, known: bool) -> None:
        """A client here published ``msg_json`` on the unmapped ``topic``: of
        a ``known`` type, it is in ``binding``'s form, which the type's
        spelling tells the receiving gateways (``pkg/msg/Type`` ROS 2,
        ``pkg/Type`` ROS 1)."""
        name = topic.strip("/")  # the key's id: a ROS name without its leading slash
        try:
            k = self._key(name)
        except KeyExprError:
            self.node.count("ros_unkeyable")
            return
        self.node.count("ros_out")
        if known:
            sk = (type_name, binding)
            got = self._spelled.get(sk)
            if got is None:
                got = spelled(type_name, binding)
                if len(self._spelled) < 10_000:  # clients may name any number of types
                    self._spelled[sk] = got
            type_name = got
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
            self.on_frame(key, decode_sample(key, data, RosMessage))
        except SarwError as err:
            self.node.rejections.record(key, err, self.node.clock.now())

    def on_frame(self, key: str, frame: RosMessage) -> None:
        if frame.header.source == self.node.source:
            return  # our own publication, already delivered to our clients
        self.node.count("ros_in")
        topic = "/" + frame.topic.strip("/")
        if not self.has_subscribers(topic):
            return
        if len(frame.msg_json) > self.max_message_bytes:
            raise WireError(
                f"msg_json: expected at most {self.max_message_bytes} bytes (max_message_bytes), "
                f"got {len(frame.msg_json)}",
                field="msg_json",
                cause="gateway:too_big",
            )
        binding = TimeStyle.ROS2 if frame.type.count("/") == 2 else TimeStyle.ROS1
        self.deliver(topic, frame.msg_json, decode_object(frame.msg_json, self.max_depth), frame.type, binding)
