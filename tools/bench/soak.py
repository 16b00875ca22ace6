"""A soak run: a whole workspace for a long time, measured (one JSON object per line).

The workspace is ``deploy/sim-team.yaml`` (two simulated humans with their
headsets, two simulated robots, the coordinator, alignment, VPT, the two
robot agents, the gateway) with, on top of it:

* the referee playing game after game (``games: 0``, ``between_s``, the
  coordinator's table reset between games, as ``deploy/play.yaml``);
* the robots' cameras on (``camera_hz``, as ``deploy/sim.yaml``) and an
  ``augment-cloud`` and an ``augment-image`` node per robot, so that clouds
  and images flow;
* a ``record`` node writing every frame of the workspace (split files of
  ``--split-s``, checked against a subscriber as they finish, then deleted
  unless ``--keep``);
* a ``view`` node (the live Foxglove server) with a Foxglove WebSocket client
  subscribed to the holograms' scene and transforms.

Every ``*_hz`` parameter of the simulated devices, the agents and the VPT
worker is multiplied by ``--rate-multiple`` (and the headsets'
``mesh_period_s`` divided by it); the coordinator, the gateway, the referee
and the recorder keep theirs. ``sarw-edge up`` runs the device as a
subprocess (its supervisor restarts a node that exits); this process joins
the router with a test bus and, after ``--warmup-s`` once the workspace is in
play (every node's health seen, a game started, every headset aligned to
``map``: the nodes then hold their working sets), measures for ``--minutes``
+ ``--seconds``:

* ``soak_rss_slope_mb_per_h``, one line per node (and ``up``, the supervisor
  with the router): the least-squares slope of its resident set (VmRSS in
  ``/proc/<pid>/status``, the pid from the supervisor's report on
  ``device/<id>/report``) over the run, sampled every ``--sample-s``, with
  ``rss_start_mb``, ``rss_end_mb``, ``growth_mb`` and the node's CPU share.
  Goal: under 5 MB/h (a slope over a short run is mostly warm-up).
* ``soak_move_p99_ms``, one line per ``--window-s`` window: from a hologram
  move's header stamp (the agent's clock when it published
  ``hologram/<id>/move/<agent>``) to the coordinator's state at that pose
  reaching the subscriber; p50, the count, the machine's CPU in that window.
  Only moves to a new pose are timed (a held hologram's repeated pose gives
  states no one can tell apart).
  ``soak_move_p99_spread_pct``: (max - min) / min of the full windows' p99.
  Goal: flat within 20 %.
* ``soak_frames_lost``: frames the subscriber (a client of the router) saw
  on ``sarw/<ws>/**`` that the recording lacks (read back with the
  recording's own reader), by stream; ``vanished_streams`` names those lost
  from some frame to the end of the run (a publisher the recorder stopped
  hearing), ``lost_at_s`` when. Goal: 0.
* ``soak_restarts``: restarts the supervisor reports, over the whole run
  (start-up included), per node. Goal: 0.
* ``soak_games``: games started during the measurement.
* ``soak_cpu_pct``: the machine's CPU use over the run (``/proc/stat``, all
  cores: 100 is every core busy), with the share of the workspace's own
  processes, so that a reader picks the highest ``--rate-multiple`` under 70,
  and ``niced_pct``, the share of processes at a positive nice value (other
  work the machine ran at low priority meanwhile).

Every line carries its ``rate_multiple``; several (``--rate-multiple 1 2 4``)
run one soak after another. ``--node-mode client`` has the nodes join the
router as clients instead of the base file's peers.

Usage: ``.venv/bin/python tools/bench/soak.py --minutes 60 --rate-multiple 2``
(``--print-device`` prints the device file it would run and exits).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sarw_edge.errors import SarwError
from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import decode
from sarw_edge.protocol.frames import (
    DeviceReport,
    GameEvent,
    HologramMove,
    HologramMoves,
    HologramStates,
)
from sarw_edge.recording.reader import Recording
from sarw_testkit.foxglove import ViewClient
from sarw_testkit.procs import free_port, listening, open_test_bus, process_log, spawn, stop_process

REPO = Path(__file__).resolve().parents[2]

BASE = REPO / "deploy" / "sim-team.yaml"
WORKSPACE = "soak"
#: kinds whose rates make the load: their ``*_hz`` are multiplied
SCALED_KINDS = ("sim-robot", "sim-human", "sim-headset", "robot-agent", "vpt-worker")
#: the camera rate of deploy/sim.yaml and deploy/play.yaml (sim-team.yaml has its cameras off)
CAMERA_HZ = 1.0
#: augmentation as deploy/sim.yaml has it
CLOUD_SAMPLES, IMAGE_SAMPLES = 512, 1024
#: a frame the subscriber saw this long before the recording's last message is lost if still missing
#: (the recorder stamps a frame when it handles it, which on a busy machine is seconds later)
RECORD_GRACE_S = 60.0


#: fields every line of a run carries (its rate multiple)
COMMON: dict[str, Any] = {}


def emit(name: str, value: float | None, unit: str, **extra: Any) -> dict[str, Any]:
    line: dict[str, Any] = {"name": name, "value": None if value is None else round(value, 4), "unit": unit}
    line.update(extra)
    line.update(COMMON)
    print(json.dumps(line), flush=True)
    return line


# --------------------------------------------------------------------------- the device file


def soak_device(
    base: Path,
    *,
    port: int,
    gateway_port: int,
    view_port: int,
    rate_multiple: float = 1.0,
    between_s: float = 10.0,
    time_limit_s: float | None = None,
    camera_hz: float = CAMERA_HZ,
    split_s: float = 60.0,
    output: str = "soak.mcap",
    workspace: str = WORKSPACE,
    node_mode: str | None = None,
) -> dict[str, Any]:
    """The soak's device file (a mapping) made from ``base`` (a sim-team-like file)."""
    dev: dict[str, Any] = yaml.safe_load(base.read_text())
    dev["workspace"] = workspace
    dev.setdefault("zenoh", {})["listen"] = [f"tcp/127.0.0.1:{port}"]
    if node_mode is not None:
        dev["zenoh"]["node_mode"] = node_mode
    nodes: list[dict[str, Any]] = dev["nodes"]
    robots: list[tuple[str, list[float] | None]] = []
    for n in nodes:
        params: dict[str, Any] = n.setdefault("params", {})
        kind = n.get("kind")
        if kind == "sim-robot":
            if not params.get("camera_hz"):
                params["camera_hz"] = camera_hz
            robots.append((params.get("robot_id", "r1"), params.get("camera_mount")))
        if kind in SCALED_KINDS:
            for k, v in list(params.items()):
                if k.endswith("_hz") and isinstance(v, (int, float)) and v > 0:
                    params[k] = round(float(v) * rate_multiple, 4)
            if kind == "sim-headset":
                params["mesh_period_s"] = round(float(params.get("mesh_period_s", 10.0)) / rate_multiple, 4)
        if kind == "gateway":
            params["port"] = gateway_port
        if kind == "game-referee":
            # game after game, restarted if it ever exits
            n.pop("restart", None)
            n.pop("stop_device_on_exit", None)
            params.update(games=0, between_s=between_s, finish=False, print_progress=True)
            if time_limit_s is not None:
                params["time_limit_s"] = time_limit_s
    for rid, mount in robots:
        extra = {"camera_mount": list(mount)} if mount else {}
        nodes.append(
            {
                "id": f"augment-cloud-{rid}",
                "kind": "augment-cloud",
                "params": {"robot_id": rid, "sample_count": CLOUD_SAMPLES, **extra},
            }
        )
        nodes.append(
            {
                "id": f"augment-image-{rid}",
                "kind": "augment-image",
                "params": {"robot_id": rid, "sample_count": IMAGE_SAMPLES, **extra},
            }
        )
    nodes.append({"id": "record", "kind": "record", "params": {"output": output, "split_s": split_s}})
    nodes.append({"id": "view", "kind": "view", "params": {"host": "127.0.0.1", "port": view_port}})
    return dev


# --------------------------------------------------------------------------- /proc


def rss_mb(pid: int) -> float | None:
    """VmRSS of ``pid`` in MB, or None when it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024 / 1e6
    except (OSError, ValueError):
        return None
    return None


def cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of ``pid`` (None when it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def machine_cpu() -> tuple[float, float, float]:
    """(busy, total, niced) jiffies of every core together, from /proc/stat
    (niced: the part of busy spent by processes at a positive nice value)."""
    f = [int(x) for x in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    idle = f[3] + (f[4] if len(f) > 4 else 0)  # idle + iowait
    total = sum(f[:8])  # guest time is already in user
    return float(total - idle), float(total), float(f[1])


def cpu_pct(a: tuple[float, float, float], b: tuple[float, float, float], niced: bool = False) -> float:
    """Busy share between two readings (``niced``: the niced processes' share only)."""
    i = 2 if niced else 0
    return 100.0 * (b[i] - a[i]) / (b[1] - a[1]) if b[1] > a[1] else 0.0


def slope_per_h(points: list[tuple[float, float]]) -> float:
    """Least-squares slope of (seconds, MB) points, in MB per hour."""
    if len(points) < 2:
        return 0.0
    n = len(points)
    mt = sum(t for t, _ in points) / n
    mv = sum(v for _, v in points) / n
    den = sum((t - mt) ** 2 for t, _ in points)
    return sum((t - mt) * (v - mv) for t, v in points) / den * 3600.0 if den else 0.0


def pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, math.ceil(q * len(s)) - 1))]


# --------------------------------------------------------------------------- the subscriber


@dataclass
class Tap:
    """Everything the workspace publishes, as a subscriber of ``sarw/<ws>/**``
    sees it: each frame's (key, hash) while ``counting`` (for the recording
    check), and hologram moves matched with the coordinator's states."""

    workspace: str
    counting: bool = False
    seen: int = 0
    #: (key, hash of the bytes) -> how many seen and not yet found in the recording
    pending: dict[tuple[str, int], int] = field(default_factory=dict)
    #: (receipt time, key, hash), oldest first
    order: deque[tuple[float, str, int]] = field(default_factory=deque)
    #: (hologram, position) -> the stamp of a move to a new pose, waiting for its state
    moves: dict[tuple[str, tuple[float, ...]], float] = field(default_factory=dict)
    #: (hologram, position) -> when its state came (a state may come before the
    #: move that caused it: the move goes straight to the coordinator)
    states: dict[tuple[str, tuple[float, ...]], float] = field(default_factory=dict)
    #: hologram -> the position its last move asked for
    asked: dict[str, tuple[float, ...]] = field(default_factory=dict)
    #: (state's receipt time, move latency s) while counting
    latencies: list[tuple[float, float]] = field(default_factory=list)
    move_oneway: list[float] = field(default_factory=list)
    moves_seen: int = 0
    #: moves to the pose the hologram was already asked to be at (a still hand):
    #: no state tells them apart, so they are not timed
    moves_repeated: int = 0
    moves_unmatched: int = 0
    errors: Counter[str] = field(default_factory=Counter)
    #: stream -> receipt time of its last frame counted
    last_seen: dict[str, float] = field(default_factory=dict)
    #: the humans whose headset's alignment was published; whether a game started
    aligned: set[str] = field(default_factory=set)
    games: int = 0
    #: games started while counting
    games_counted: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_sample(self, key: str, data: bytes, _enc: str | None) -> None:
        now = time.time()
        parts = key.split("/")
        with self.lock:
            if self.counting:
                k = (key, hash(data))
                self.pending[k] = self.pending.get(k, 0) + 1
                self.order.append((now, key, k[1]))
                self.seen += 1
                self.last_seen[key.split("/", 2)[2]] = now
            try:
                if len(parts) == 6 and parts[2] == "hologram" and parts[4] == "move":
                    m = decode(data, HologramMove)
                    self._move(m.hologram_id, tuple(m.pose.position), m.header.stamp, now)
                elif len(parts) == 5 and parts[2:4] == ["holograms", "move"]:
                    ms = decode(data, HologramMoves)
                    for hp in ms.moves:
                        self._move(hp.hologram_id, tuple(hp.pose.position), ms.header.stamp, now)
                elif len(parts) == 5 and parts[2] == "human" and parts[4] == "alignment":
                    self.aligned.add(parts[3])
                elif len(parts) == 4 and parts[2:4] == ["game", "events"]:
                    ev = decode(data, GameEvent)
                    if ev.kind == "start":
                        self.games += 1
                        if self.counting:
                            self.games_counted += 1
                elif len(parts) == 4 and parts[2:4] == ["holograms", "state"]:
                    st = decode(data, HologramStates)
                    # a snapshot (the keepalive, a restart) repeats the table: it answers no move
                    for s in [] if st.snapshot else st.states:
                        at = (s.hologram_id, tuple(s.pose.position))
                        stamp = self.moves.pop(at, None)
                        if stamp is None:
                            self.states[at] = now
                        elif self.counting:
                            self.latencies.append((now, now - stamp))
            except SarwError as err:
                self.errors[type(err).__name__] += 1

    def _move(self, hologram_id: str, position: tuple[float, ...], stamp: float, now: float) -> None:
        """A move to time: the first state at its pose received after its stamp answers it."""
        if self.counting:
            self.moves_seen += 1
            self.move_oneway.append(now - stamp)
        if self.asked.get(hologram_id) == position:
            self.moves_repeated += self.counting
            return
        self.asked[hologram_id] = position
        k = (hologram_id, position)
        came = self.states.pop(k, None)
        if came is not None and came >= stamp:
            if self.counting:
                self.latencies.append((came, came - stamp))
        else:
            self.moves[k] = stamp
        for table in (self.moves, self.states):
            if len(table) > 1000:  # refused moves; states of moves this tap missed
                old = [key for key, t in table.items() if now - t > 10.0]
                for key in old:
                    del table[key]
                if table is self.moves:
                    self.moves_unmatched += len(old)


@dataclass
class RecordingCheck:
    """The recording's split files, read back as they finish, against the tap."""

    base: Path
    keep: bool = False
    next_index: int = 0
    matched: int = 0
    lost: int = 0
    #: frames in the recording the subscriber did not count (before or after its window)
    unseen: int = 0
    lost_by_stream: Counter[str] = field(default_factory=Counter)
    #: receipt times of the lost frames (the first thousand)
    lost_at: list[float] = field(default_factory=list)
    #: stream -> receipt time of its last lost frame
    last_lost: dict[str, float] = field(default_factory=dict)
    files: int = 0
    frames: int = 0
    damage: list[str] = field(default_factory=list)

    def path(self, i: int) -> Path:
        return self.base.with_name(f"{self.base.stem}_{i:03d}.mcap")

    def poll(self, tap: Tap, final: bool = False) -> None:
        """Read every finished file (one with a successor; all when ``final``);
        a recording not split is one file, read when ``final``."""
        if final and self.next_index == 0 and self.base.exists():
            self.read(self.base, tap)
        while self.path(self.next_index).exists() and (final or self.path(self.next_index + 1).exists()):
            self.read(self.path(self.next_index), tap)
            self.next_index += 1
        if final:
            with tap.lock:
                for t, key, h in tap.order:
                    self._lost(tap, key, h, t)
                tap.order.clear()

    def read(self, path: Path, tap: Tap) -> None:
        rec = Recording(path)
        last_s = 0.0
        found: list[tuple[str, int]] = []
        for m in rec.messages(roles=("frame",)):
            found.append((m.topic, hash(m.data)))
            last_s = max(last_s, m.log_ns / 1e9)
        self.damage += [f"{path.name}: {d}" for d in rec.damage]
        self.files += 1
        self.frames += len(found)
        with tap.lock:
            for k in found:
                n = tap.pending.get(k, 0)
                if n > 0:
                    self.matched += 1
                    if n == 1:
                        del tap.pending[k]
                    else:
                        tap.pending[k] = n - 1
                else:
                    self.unseen += 1
            while tap.order and tap.order[0][0] < last_s - RECORD_GRACE_S:
                t, key, h = tap.order.popleft()
                self._lost(tap, key, h, t)
        if not self.keep:
            with contextlib.suppress(OSError):
                path.unlink()

    def _lost(self, tap: Tap, key: str, h: int, t: float) -> None:
        n = tap.pending.get((key, h), 0)
        if n <= 0:
            return  # found (it, or a frame of the same bytes)
        self.lost += 1
        if len(self.lost_at) < 1000:
            self.lost_at.append(t)
        stream = key.split("/", 2)[2]
        self.lost_by_stream[stream] += 1
        self.last_lost[stream] = max(t, self.last_lost.get(stream, 0.0))
        if n == 1:
            del tap.pending[(key, h)]
        else:
            tap.pending[(key, h)] = n - 1

    def vanished(self, tap: Tap) -> list[str]:
        """Streams the recording lost from some frame on to the end of the run
        (their last frame the subscriber saw is lost too, and more than one)."""
        return sorted(
            s for s, t in self.last_lost.items() if self.lost_by_stream[s] > 1 and t >= tap.last_seen.get(s, 0.0)
        )


# --------------------------------------------------------------------------- the run


@dataclass
class NodeSeries:
    """One node's samples: (seconds since the measurement's start, MB) of its current process."""

    pid: int = 0
    points: list[tuple[float, float]] = field(default_factory=list)
    pids: list[int] = field(default_factory=list)
    cpu0: float | None = None
    cpu_prev: float = 0.0  # CPU of the processes it had before this one
    cpu_last: float = 0.0


def report(bus: Any, workspace: str, device: str) -> DeviceReport | None:
    try:
        replies = bus.query(keys.key(workspace, "device.report", device_id=device), timeout=3.0)
    except SarwError:
        return None
    return next((f for _k, f in replies if isinstance(f, DeviceReport)), None)


def current_pids(rep: DeviceReport) -> dict[str, int]:
    out = {}
    for n in rep.nodes:
        live = [i for i in n.incarnations if not i.exit and i.pid]
        if live:
            out[n.node_id] = live[-1].pid
    return out


def run(ns: argparse.Namespace) -> list[dict[str, Any]]:
    """One soak at ``ns.rate_multiple`` (a number); its lines, printed as they come."""
    COMMON["rate_multiple"] = ns.rate_multiple
    duration = ns.minutes * 60.0 + ns.seconds
    port, gw_port, view_port = free_port(), free_port(), free_port()
    tmp = Path(tempfile.mkdtemp(prefix="sarw-soak-"))
    dev = soak_device(
        Path(ns.device),
        port=port,
        gateway_port=gw_port,
        view_port=view_port,
        rate_multiple=ns.rate_multiple,
        between_s=ns.between_s,
        time_limit_s=ns.time_limit_s,
        split_s=ns.split_s,
        node_mode=ns.node_mode,
    )
    ws, device = dev["workspace"], dev["device"]
    dev_file = tmp / "soak.yaml"
    dev_file.write_text(yaml.safe_dump(dev, sort_keys=False))
    node_ids = [n["id"] for n in dev["nodes"]]
    tap = Tap(ws)
    check = RecordingCheck(tmp / "soak.mcap", keep=ns.keep)
    series: dict[str, NodeSeries] = {}
    health_seen: set[str] = set()
    t_launch = time.monotonic()
    up = spawn([sys.executable, "-m", "sarw_edge", "up", str(dev_file)], "soak-up")
    lines: list[dict[str, Any]] = []
    client = ViewClient(f"ws://127.0.0.1:{view_port}", ("/tf/holograms", "/scene/holograms"))
    view_msgs = 0
    try:
        deadline = time.monotonic() + ns.start_timeout_s
        while not listening(port):
            if up.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"sarw-edge up did not come up:\n{process_log(up)[-3000:]}")
            time.sleep(0.2)
        with open_test_bus(port, ws) as bus:
            bus.inbox.inline = True  # samples stamped on arrival, on zenoh's thread
            bus.subscribe_raw(keys.workspace_pattern(ws), tap.on_sample)

            def on_health(key: str, _d: bytes, _e: str | None) -> None:
                health_seen.add(key.rsplit("/", 1)[1])

            health = bus.subscribe_raw(keys.pattern(ws, "health", device_id=device), on_health)
            while not set(node_ids) <= health_seen:
                if up.poll() is not None or time.monotonic() > deadline:
                    missing = sorted(set(node_ids) - health_seen)
                    raise SystemExit(f"nodes not up: {missing}\n{process_log(up)[-3000:]}")
                bus.inbox.drain(timeout=0.1)
            health.undeclare()
            started_s = time.monotonic() - t_launch
            th = threading.Thread(target=client.run, daemon=True)
            th.start()
            # in play: a game under way and every headset aligned to map (the VPT
            # worker then has the humans' meshes and the nodes their working sets)
            humans = {n["params"]["human_id"] for n in dev["nodes"] if n["kind"] == "sim-headset"}
            play_deadline = time.monotonic() + ns.play_timeout_s
            while not (tap.games and humans <= tap.aligned) and time.monotonic() < play_deadline:
                bus.inbox.drain(timeout=0.1)
            in_play = bool(tap.games) and humans <= tap.aligned
            in_play_s = time.monotonic() - t_launch
            end_warm = time.monotonic() + ns.warmup_s
            while time.monotonic() < end_warm:
                bus.inbox.drain(timeout=0.1)
            # the measurement
            t0 = time.time()
            m0 = time.monotonic()
            with tap.lock:
                tap.counting = True
            cpu_start = machine_cpu()
            window_cpu: list[tuple[float, float, float]] = [cpu_start]
            next_sample = m0
            next_window = m0 + ns.window_s
            while True:
                now = time.monotonic()
                if now >= next_sample:
                    rep = report(bus, ws, device)
                    pids = {"up": up.pid, **(current_pids(rep) if rep is not None else {})}
                    t = now - m0
                    for nid, pid in pids.items():
                        s = series.setdefault(nid, NodeSeries())
                        c = cpu_s(pid)
                        if pid != s.pid:  # started, or restarted
                            if s.pid:
                                s.cpu_prev += s.cpu_last
                                s.points = []  # the slope is of its latest process
                            s.pid = pid
                            s.pids.append(pid)
                            if s.cpu0 is None:
                                s.cpu0 = c or 0.0
                        r = rss_mb(pid)
                        if r is not None:
                            s.points.append((t, r))
                        if c is not None:
                            s.cpu_last = c
                    view_msgs += len(client.got)
                    del client.got[:]
                    check.poll(tap)
                    next_sample = now + ns.sample_s
                if now >= next_window:
                    window_cpu.append(machine_cpu())
                    next_window += ns.window_s
                if now - m0 >= duration or up.poll() is not None:
                    break
                bus.inbox.drain(timeout=min(0.1, max(0.0, min(next_sample, next_window) - time.monotonic())))
            span = time.monotonic() - m0
            cpu_end = machine_cpu()
            window_cpu.append(cpu_end)
            t_end = time.time()
            with tap.lock:
                tap.counting = False
            up_died = up.poll() is not None
            rep_end = report(bus, ws, device)
            client.stop.set()
            end_drain = time.monotonic() + 2.0  # the recorder writes what it has seen
            while time.monotonic() < end_drain:
                bus.inbox.drain(timeout=0.1)
    finally:
        rc = stop_process(up, signal.SIGINT, 60)
    check.poll(tap, final=True)
    if not ns.keep:
        shutil.rmtree(tmp, ignore_errors=True)

    # ------------------------------------------------------------------ results
    restarts = {n.node_id: int(n.restarts) for n in rep_end.nodes} if rep_end is not None else {}
    ncpu = os.cpu_count() or 1
    ws_cpu_total = 0.0
    for nid in sorted(series, key=lambda k: (k != "up", k)):
        s = series[nid]
        pts = s.points
        node_cpu = s.cpu_prev + s.cpu_last - (s.cpu0 or 0.0)
        ws_cpu_total += node_cpu
        lines.append(
            emit(
                "soak_rss_slope_mb_per_h",
                slope_per_h(pts),
                "MB/h",
                node=nid,
                rss_start_mb=round(pts[0][1], 2) if pts else None,
                rss_end_mb=round(pts[-1][1], 2) if pts else None,
                rss_max_mb=round(max(v for _, v in pts), 2) if pts else None,
                growth_mb=round(pts[-1][1] - pts[0][1], 2) if pts else None,
                samples=len(pts),
                cpu_pct=round(100.0 * node_cpu / span, 1),
                processes=len(s.pids),
                goal="< 5",
            )
        )
    windows: list[float] = []
    nwin = max(1, math.ceil(span / ns.window_s - 0.01))  # no window of a few ms at the end
    if len(window_cpu) > nwin + 1:  # the last boundary was the end
        del window_cpu[nwin:-1]
    window_pcts = [cpu_pct(window_cpu[i], window_cpu[i + 1]) for i in range(len(window_cpu) - 1)]
    for w in range(nwin):
        a, b = t0 + w * ns.window_s, min(t0 + (w + 1) * ns.window_s, t_end)
        lat = [x * 1e3 for t, x in tap.latencies if a <= t < b]
        full = b - a >= ns.window_s * 0.999
        p99 = pct(lat, 0.99) if lat else None
        if full and p99 is not None:
            windows.append(p99)
        wc = window_pcts[w] if w < len(window_pcts) else None
        lines.append(
            emit(
                "soak_move_p99_ms",
                p99,
                "ms",
                window=w,
                start_s=round(a - t0, 1),
                end_s=round(b - t0, 1),
                full=full,
                moves=len(lat),
                p50_ms=round(pct(lat, 0.5), 3) if lat else None,
                max_ms=round(max(lat), 3) if lat else None,
                cpu_pct=round(wc, 1) if wc is not None else None,
            )
        )
    if len(windows) < 2:  # a short run: every window with moves
        windows = [
            pct(lat, 0.99)
            for w in range(nwin)
            if (lat := [x * 1e3 for t, x in tap.latencies if t0 + w * ns.window_s <= t < t0 + (w + 1) * ns.window_s])
        ]
    spread = (max(windows) - min(windows)) / min(windows) * 100.0 if len(windows) >= 2 and min(windows) > 0 else None
    oneway = [x * 1e3 for x in tap.move_oneway]
    lines.append(
        emit(
            "soak_move_p99_spread_pct",
            spread,
            "%",
            windows=len(windows),
            p99_all_ms=round(pct([x * 1e3 for _, x in tap.latencies], 0.99), 3) if tap.latencies else None,
            moves_matched=len(tap.latencies),
            moves_seen=tap.moves_seen,
            moves_repeated=tap.moves_repeated,
            move_bus_p99_ms=round(pct(oneway, 0.99), 3) if oneway else None,
            goal="< 20",
        )
    )
    lines.append(
        emit(
            "soak_frames_lost",
            check.lost,
            "frames",
            seen=tap.seen,
            recorded=check.matched,
            recorded_outside_window=check.unseen,
            files=check.files,
            lost_by_stream=dict(check.lost_by_stream.most_common(10)),
            lost_at_s=sorted({round(t - t0) for t in check.lost_at})[:20],
            vanished_streams=check.vanished(tap),
            damage=check.damage[:5],
            kept=str(tmp) if ns.keep else None,
            decode_errors=dict(tap.errors),
            goal=0,
        )
    )
    lines.append(
        emit(
            "soak_restarts",
            sum(restarts.values()) if rep_end is not None else None,
            "restarts",
            by_node={k: v for k, v in restarts.items() if v},
            report=rep_end is not None,
            device_exited=up_died,
            goal=0,
        )
    )
    lines.append(emit("soak_games", tap.games_counted, "games", started_in_all=tap.games))
    lines.append(
        emit(
            "soak_cpu_pct",
            cpu_pct(cpu_start, cpu_end),
            "%",
            cores=ncpu,
            workspace_pct=round(100.0 * ws_cpu_total / span / ncpu, 1),
            niced_pct=round(cpu_pct(cpu_start, cpu_end, niced=True), 1),
            window_max_pct=round(max(window_pcts), 1),
            seconds=round(span, 1),
            startup_s=round(started_s, 1),
            in_play=in_play,
            in_play_s=round(in_play_s, 1),
            view_messages=view_msgs,
            up_exit=rc,
            up_log=getattr(up, "log_path", None),
            goal="< 70",
        )
    )
    return lines


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--minutes", type=float, default=0.0, help="how long to measure (added to --seconds)")
    ap.add_argument("--seconds", type=float, default=0.0, help="how long to measure (added to --minutes)")
    ap.add_argument(
        "--rate-multiple",
        type=float,
        nargs="+",
        default=[1.0],
        help="multiple of the shipped rates; several: one soak after another",
    )
    ap.add_argument("--window-s", type=float, default=600.0, help="the move latency's window")
    ap.add_argument("--warmup-s", type=float, default=20.0, help="once the workspace is in play, before measuring")
    ap.add_argument(
        "--play-timeout-s", type=float, default=90.0, help="at most this long for a game and every headset aligned"
    )
    ap.add_argument("--sample-s", type=float, default=5.0, help="how often RSS and CPU are read")
    ap.add_argument("--split-s", type=float, default=60.0, help="the recording's split files (checked as they end)")
    ap.add_argument("--between-s", type=float, default=10.0, help="the referee's pause between two games")
    ap.add_argument("--time-limit-s", type=float, default=None, help="each game's time limit (the base file's)")
    ap.add_argument(
        "--node-mode", choices=("peer", "client"), default=None, help="how nodes join the router (the base file's)"
    )
    ap.add_argument("--start-timeout-s", type=float, default=120.0)
    ap.add_argument("--device", default=str(BASE), help="the base device file")
    ap.add_argument("--keep", action="store_true", help="keep the device file and the recording's files")
    ap.add_argument("--print-device", action="store_true", help="print the soak's device file and exit")
    return ap


def main() -> None:
    ns = parser().parse_args()
    if ns.print_device:
        dev = soak_device(
            Path(ns.device),
            port=7447,
            gateway_port=9090,
            view_port=8765,
            rate_multiple=ns.rate_multiple[0],
            between_s=ns.between_s,
            time_limit_s=ns.time_limit_s,
            split_s=ns.split_s,
            node_mode=ns.node_mode,
        )
        print(yaml.safe_dump(dev, sort_keys=False), end="")
        return
    if ns.minutes * 60 + ns.seconds <= 0:
        parser().error("give --minutes or --seconds")
    if min(ns.rate_multiple) <= 0 or ns.window_s <= 0 or ns.sample_s <= 0:
        parser().error("--rate-multiple, --window-s and --sample-s must be > 0")
    for multiple in ns.rate_multiple:
        run(argparse.Namespace(**{**vars(ns), "rate_multiple": multiple}))


if __name__ == "__main__":
    main()
