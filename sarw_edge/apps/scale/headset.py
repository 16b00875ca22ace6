"""The headset apps: rosbridge clients of the gateways, as a HoloLens app
with ROS#'s components is (a PoseStampedPublisher of the camera in ROS axes,
a subscriber of every hologram's transform).

:class:`HeadsetApp` is the protocol, without I/O: what the app sends when it
connects and every frame, and what it makes of what it receives (the
position of every hologram, with the time each new position first came).
Two drivers: :class:`ScaleHeadset`, a node feeding its gateway's inline hub
under the lockstep driver, and :class:`HeadsetFarm`, every headset of a live
run as a WebSocket client on one asyncio loop in the harness's process.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from sarw_edge.gateway.session import ClientSession
from sarw_edge.node.base import Node
from sarw_edge.protocol.frames import HeadPose, Pose

#: a position as the harness compares them: rounded to a micrometre
PosKey = tuple[float, float, float]

log = logging.getLogger("sarw_edge.scale")


def pos_key(p: tuple[float, float, float] | list[float]) -> PosKey:
    return (round(float(p[0]), 6), round(float(p[1]), 6), round(float(p[2]), 6))


class HeadTrack:
    """A human's true head, as a headset tracks it between the simulation's
    steps: the newest pose moved on at the velocity of the last two (a real
    headset reports a new pose every frame; repeating the simulation's 10 Hz
    poses at 30 Hz would let the VPT workers skip two frames in three)."""

    def __init__(self) -> None:
        self._prev: tuple[float, Pose] | None = None
        self._last: tuple[float, Pose] | None = None

    def update(self, stamp: float, pose: Pose) -> None:
        if self._last is None or stamp > self._last[0]:
            self._prev, self._last = self._last, (stamp, pose)

    def at(self, t: float) -> Pose | None:
        if self._last is None:
            return None
        t1, p1 = self._last
        if self._prev is None:
            return p1
        t0, p0 = self._prev
        # at most one step of the simulation ahead
        f = min(max(t - t1, 0.0), t1 - t0) / max(t1 - t0, 1e-6)
        q0, q1 = p0.orientation, p1.orientation
        sign = 1.0 if sum(a * b for a, b in zip(q0, q1, strict=True)) >= 0 else -1.0
        q = [b + (b - sign * a) * f for a, b in zip(q0, q1, strict=True)]
        n = math.sqrt(sum(c * c for c in q)) or 1.0
        pos = tuple(b + (b - a) * f for a, b in zip(p0.position, p1.position, strict=True))
        return Pose((pos[0], pos[1], pos[2]), (q[0] / n, q[1] / n, q[2] / n, q[3] / n))


@dataclass
class HeadsetApp:
    """One headset's side of rosbridge. ``seen[hologram_id]``: the positions it
    was shown, in order, each once (a message repeating a position is not a
    new one) with the time it first came."""

    human_id: str
    seen: dict[str, list[tuple[PosKey, float]]] = field(default_factory=dict)
    messages: int = 0
    bytes_in: int = 0
    head_seq: int = 0
    bad: int = 0

    @property
    def head_topic(self) -> str:
        return f"/{self.human_id}/head"

    @property
    def holograms_topic(self) -> str:
        return f"/{self.human_id}/holograms"

    def opening(self) -> list[str]:
        return [
            json.dumps({"op": "advertise", "topic": self.head_topic, "type": "geometry_msgs/PoseStamped"}),
            json.dumps({"op": "subscribe", "topic": self.holograms_topic, "type": "tf2_msgs/TFMessage"}),
        ]

    def head(self, pose: Pose, t: float) -> str:
        self.head_seq += 1
        secs = int(t)
        p, q = pose.position, pose.orientation
        msg = {
            "header": {
                "seq": self.head_seq,
                "stamp": {"secs": secs, "nsecs": int((t - secs) * 1e9)},
                "frame_id": "Unity",
            },
            "pose": {
                "position": {"x": p[0], "y": p[1], "z": p[2]},
                "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
            },
        }
        return json.dumps({"op": "publish", "topic": self.head_topic, "msg": msg})

    def receive(self, data: str | bytes, now: float) -> None:
        """Take one message from the gateway (anything but the holograms' is ignored)."""
        self.messages += 1
        self.bytes_in += len(data)
        try:
            m = json.loads(data)
            if m.get("op") != "publish" or m.get("topic") != self.holograms_topic:
                return
            for tf in m["msg"]["transforms"]:
                tr = tf["transform"]["translation"]
                key = pos_key((tr["x"], tr["y"], tr["z"]))
                seq = self.seen.setdefault(str(tf["child_frame_id"]), [])
                if not seq or seq[-1][0] != key:
                    seq.append((key, now))
        except (ValueError, KeyError, TypeError):
            self.bad += 1  # a gateway bug: the harness reports it


# --------------------------------------------------------------------------- lockstep


class ScaleHeadset(Node[Any]):
    """A headset app on a gateway's inline hub (lockstep): :meth:`attach` it
    to its gateway's runner after both are added. It follows its human's true
    head (``sim/human/<id>/truth``) and sends it at ``rate_hz``."""

    KIND = "scale-headset"

    def start(self) -> None:
        self.app: HeadsetApp = HeadsetApp(self.node_id.removeprefix("app-"))
        self.track = HeadTrack()
        self.client: ClientSession | None = None
        self.feed: Callable[[ClientSession, str], None] | None = None
        self.subscribe(self.key("sim.human", human_id=self.app.human_id), HeadPose, self._on_truth)

    def attach(self, runner: Any, rate_hz: float) -> None:
        self.client = runner.connect(f"app-{self.app.human_id}")
        self.feed = runner.feed
        for text in self.app.opening():
            runner.feed(self.client, text)
        self.tick_hz = rate_hz

    def _on_truth(self, key: str, frame: HeadPose) -> None:
        self.track.update(frame.header.stamp, frame.pose)

    def tick(self, now: float) -> None:
        if self.client is None or self.feed is None:
            return
        pose = self.track.at(now)
        if pose is not None:
            self.feed(self.client, self.app.head(pose, now))
        self.collect(now)

    def collect(self, now: float) -> None:
        """Read what the gateway queued for this app."""
        if self.client is not None:
            for item in self.client.data_to_send():
                self.app.receive(item, now)


# --------------------------------------------------------------------------- live


class HeadsetFarm:
    """Every headset app of a live run: one WebSocket client each to its
    gateway's port, on an asyncio loop in a thread. ``truth(human_id, t)``
    gives the human's head at ``t`` (the harness's zenoh subscription of the
    true heads feeds a :class:`HeadTrack` each)."""

    def __init__(self, ports: dict[str, int], rate_hz: float, truth: Callable[[str, float], Pose | None]) -> None:
        self.apps = {h: HeadsetApp(h) for h in ports}
        self.ports = ports
        self.rate_hz = rate_hz
        self.truth = truth
        self.connected = threading.Event()
        self.errors: list[str] = []
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._thread = threading.Thread(target=self._run, name="headset-farm", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout: float = 10.0) -> None:
        loop, stop = self._loop, self._stop
        if loop is not None and stop is not None:
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(stop.set)
        self._thread.join(timeout)

    def _run(self) -> None:
        asyncio.run(self._main())

    async def _main(self) -> None:
        from websockets.asyncio.client import connect

        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        conns = []
        try:
            for h, port in self.ports.items():
                for _ in range(600):
                    try:
                        conns.append((h, await connect(f"ws://127.0.0.1:{port}", compression=None, max_queue=None)))
                        break
                    except OSError:
                        await asyncio.sleep(0.1)
                else:
                    self.errors.append(f"headset {h}: gateway port {port} did not open")
                    return
            for h, c in conns:
                for text in self.apps[h].opening():
                    await c.send(text)
            self.connected.set()
            tasks = [asyncio.create_task(self._reader(h, c)) for h, c in conns]
            tasks += [asyncio.create_task(self._sender(h, c, i / len(conns))) for i, (h, c) in enumerate(conns)]
            await self._stop.wait()
            for t in tasks:
                t.cancel()
        finally:
            for _, c in conns:
                with contextlib.suppress(Exception):
                    await c.close()

    async def _reader(self, h: str, c: Any) -> None:
        app = self.apps[h]
        with contextlib.suppress(Exception):
            async for m in c:
                app.receive(m, time.time())

    async def _sender(self, h: str, c: Any, phase: float) -> None:
        app = self.apps[h]
        period = 1.0 / self.rate_hz
        await asyncio.sleep(phase * period)
        t0 = time.perf_counter()
        k = 0
        try:
            while True:
                now = time.time()
                pose = self.truth(h, now)
                if pose is not None:
                    await c.send(app.head(pose, now))
                k += 1
                # keep the phase; a late loop skips frames rather than bursting
                k = max(k, int((time.perf_counter() - t0) / period))
                await asyncio.sleep(max(0.0, t0 + k * period - time.perf_counter()))
        except Exception as err:  # a connection closed under us: the run's report says so
            if not isinstance(err, asyncio.CancelledError):
                self.errors.append(f"headset {h}: {err}")
