"""``view``: a live Foxglove WebSocket server on a workspace.

Subscribes to the streams the scene view draws, asks the coordinator's
snapshot and the models the holograms show, watches the coordinator's
``coord/epoch/<n>`` token (its hologram table takes states from the live
coordinator only, as every mirror does; a forged state is refused and
counted, ``not_coordinator`` or ``version_jump``, and a new incarnation's
snapshot is asked for), and serves the derived channels
(the same as a recording's: scene, transforms, region grids, augmented
clouds and images, logs) with ``foxglove-sdk``: open Foxglove at
``ws://HOST:PORT`` and watch the game. It listens on loopback unless
``host`` says otherwise. ``sarw-edge view`` runs this node alone; a device
file starts it with the game (``deploy/sim.yaml``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from sarw_edge.node.base import Node
from sarw_edge.node.uses import Uses
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame, ModelBlob
from sarw_edge.sceneview import STREAMS, Output, SceneView, ViewConfig
from sarw_edge.viewer.server import FoxgloveServer

#: streams where only the newest frame matters to a viewer that falls behind
_LATEST = ("robot.cloud_aug", "robot.color_aug")


@dataclass(frozen=True)
class ViewParams:
    host: str = "127.0.0.1"
    port: int = 8765
    name: str = "sarw-edge"
    #: thin augmented clouds to at most this many points (0: all)
    cloud_max_points: int = 20000
    #: how far the FoV frustums reach (m)
    frustum_m: float = 2.0
    answer_timeout_s: float = 2.0


class ViewNode(Node[ViewParams]):
    KIND = "view"
    Params = ViewParams
    USES = Uses(subscribes=STREAMS, queries=("coord.snapshot", "model"), watches=("coord.epoch",))

    def start(self) -> None:
        p = self.params
        self.view = SceneView(ViewConfig(cloud_max_points=p.cloud_max_points, frustum_m=p.frustum_m))
        self.server = FoxgloveServer(p.host, p.port, p.name)
        self.log.info("Foxglove WebSocket server on %s", self.server.url)
        self._asked: set[str] = set()
        for stream in STREAMS:
            self.subscribe(self.pattern(stream), None, self.on_frame, latest=stream in _LATEST)
        self.watch(self.pattern("coord.epoch"), self.on_coordinator)
        self._ask_snapshot()

    def _ask_snapshot(self) -> None:
        self.request(self.key("coord.snapshot"), None, self.on_answers, self.params.answer_timeout_s)

    def on_coordinator(self, token: str, alive: bool) -> None:
        epoch = keys.epoch_of(token)
        if not alive:
            self.view.coordinator_down(epoch)
        elif self.view.coordinator_up(epoch):  # a new incarnation: its table
            self._ask_snapshot()

    def _publish(self, outs: list[Output]) -> None:
        ns = time.time_ns() if not self.ctx.simulated else round(self.clock.now() * 1e9)
        for out in outs:
            self.server.publish(out, ns)
        if self.view.table.wants_snapshot:  # a new incarnation spoke before its snapshot came
            self.view.table.wants_snapshot = False
            self._ask_snapshot()
        for h in self.view.wanted_models():
            if h not in self._asked:
                self._asked.add(h)
                self.request(self.key("model", model_hash=h), None, self.on_answers, self.params.answer_timeout_s)

    def on_frame(self, key: str, frame: Frame) -> None:
        self._publish(self.view.ingest(key, frame))

    def on_answers(self, replies: list[tuple[str, Frame]]) -> None:
        for key, frame in replies:
            if isinstance(frame, ModelBlob):
                self._publish(self.view.add_model(frame))
            else:
                self._publish(self.view.ingest(key, frame))

    def stop(self) -> None:
        self.server.stop()

    def health_counters(self) -> dict[str, float]:
        return {
            "port": float(self.server.port),
            "sent": float(self.server.sent),
            "subscriptions": float(self.server.subscribed),
            "channels": float(len(self.server.channels)),
        }


NODE = ViewNode
