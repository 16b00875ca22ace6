"""``echo``: a tiny demo and test node.

It publishes a counter (a ``std_msgs/msg/Int64``-shaped :class:`RosMessage`)
on ``sarw/<ws>/ros/echo/<node_id>`` at ``rate_hz``, counts the counters of the
other echo nodes it hears, and answers a query on
``sarw/<ws>/ros/echo/<node_id>/count`` with what it sent and received. With
``finish_after`` it finishes after that many ticks (sets ``finished``, which
ends its process with exit code 0: see ``deploy/README.md``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from sarw_edge.errors import ValidationError
from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame, RosMessage

INT64 = "std_msgs/msg/Int64"


@dataclass(frozen=True)
class EchoParams:
    #: counters published per second (0: publish none)
    rate_hz: float = 10.0
    #: which echo nodes to listen to: a node id or ``*`` for all
    listen: str = "*"
    #: finish after this many ticks (0: never)
    finish_after: int = 0


class Echo(Node[EchoParams]):
    KIND = "echo"
    Params = EchoParams
    USES = Uses(
        publishes=("ros(topic=echo/{@node})",),
        subscribes=("ros(topic=echo/{listen})",),
        answers=("ros(topic=echo/{@node}/count)",),
    )

    def start(self) -> None:
        if self.params.rate_hz < 0:
            raise ValidationError("rate_hz", "a number >= 0", self.params.rate_hz)
        self.tick_hz = self.params.rate_hz
        self.sent = 0
        self.received = 0
        self.ticks = 0
        self.finished = False
        #: last counter heard from each source
        self.last: dict[str, int] = {}
        self.topic = f"echo/{self.node_id}"
        listen = f"{keys.ROOT}/{self.workspace}/ros/echo/{self.params.listen}"
        self.subscribe(listen, RosMessage, self.on_counter)
        self.queryable(self.key("ros", topic=f"{self.topic}/count"), self.on_count_query)

    def on_counter(self, key: str, msg: RosMessage) -> None:
        if msg.topic == self.topic:
            return
        if msg.type != INT64:
            raise ValidationError("type", INT64, msg.type, cause="echo:type")
        try:
            value = json.loads(msg.msg_json)["data"]
        except (ValueError, KeyError, TypeError):
            raise ValidationError("msg_json", '{"data": <int>}', msg.msg_json, cause="echo:msg_json") from None
        if type(value) is not int:
            raise ValidationError("msg_json.data", "an integer", value, cause="echo:msg_json")
        self.received += 1
        self.last[msg.header.source] = value

    def on_count_query(self, key: str, _payload: Frame | None) -> list[tuple[str, Frame]]:
        topic = f"{self.topic}/count"
        body = json.dumps({"sent": self.sent, "received": self.received, "incarnation": self.ctx.incarnation})
        return [(self.key("ros", topic=topic), RosMessage(self.header(stream="count"), topic, "echo/Count", body))]

    def tick(self, now: float) -> None:
        self.ticks += 1
        self.sent += 1
        msg = RosMessage(self.header(stream="echo"), self.topic, INT64, json.dumps({"data": self.sent}))
        self.publish(self.key("ros", topic=self.topic), msg)
        if self.params.finish_after and self.ticks >= self.params.finish_after:
            self.finished = True

    def health_counters(self) -> dict[str, float]:
        return {"sent": float(self.sent), "received": float(self.received)}


NODE = Echo
