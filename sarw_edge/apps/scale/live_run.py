"""A configuration live: its device file run by ``sarw-edge up`` (one
process per node on an embedded Zenoh router, as a deployment's laptop runs
them), the probe on its own Zenoh session and the headset apps as WebSocket
clients of the gateways, both in this process.

Per node, from ``/proc``: CPU time over the measured window and resident
memory at its end (the process ids come from the nodes' presence frames).
The run (:class:`LiveRun`) waits for every node's presence and every
headset's connection, then ``warmup_s``, then measures for ``seconds``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import yaml

from sarw_edge.apps.scale.config import ScaleConfig
from sarw_edge.apps.scale.figures import Capture
from sarw_edge.apps.scale.headset import HeadsetFarm
from sarw_edge.apps.scale.layout import deployment, device_file, gateway_of
from sarw_edge.apps.scale.lockstep_run import probe_params, write_scenario
from sarw_edge.apps.scale.probe import ScaleProbe
from sarw_edge.apps.scale.room import human_id
from sarw_edge.bus.base import Bus
from sarw_edge.errors import BusError, SarwError
from sarw_edge.node.base import NodeContext
from sarw_edge.node.clock import WallClock
from sarw_edge.node.process import run_node
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import NodePresence


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a process so far (None: it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


#: arrivals are collected this long after the window (only the moves sent in it count)
FANOUT_GRACE_S = 1.0


def _open_bus(workspace: str, port: int, timeout: float) -> Bus:
    from sarw_edge.bus.zenoh_bus import ZenohSettings, open_bus

    # a peer, as the device's nodes are: no router hop more than theirs
    settings = ZenohSettings(
        mode="peer", connect=(f"tcp/127.0.0.1:{port}",), listen=("tcp/127.0.0.1:0",), multicast_scouting=False
    )
    deadline = time.monotonic() + timeout
    while True:
        try:
            return open_bus(workspace, settings)
        except BusError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def _ask_presence(bus: Bus, probe: ScaleProbe) -> None:
    """Ask who is there (as a late joiner does) and hand the answers to the
    probe's thread."""
    try:
        replies = bus.query(keys.pattern(probe.workspace, "presence"), timeout=1.0)
    except BusError:
        return
    for key, frame in replies:
        if isinstance(frame, NodePresence):
            bus.inbox.post(probe.on_presence, key, frame)


@dataclass
class Window:
    """What :meth:`LiveRun.measure` metered: the window, and per node its CPU
    seconds in it and its resident memory at its end."""

    t_from: float
    seconds: float
    cpu_s: dict[str, float]
    kinds: dict[str, str]
    rss_mb: dict[str, float]
    headset_bytes: int


class LiveRun:
    """One live run of ``cfg``, in phases. Entering it writes the scenario
    and the device file, starts ``sarw-edge up`` and the probe; :meth:`ready`
    waits for every node and headset, then ``warmup_s``; :meth:`measure`
    meters ``seconds``; :meth:`collect` gives the capture. Leaving it stops
    the headsets, the probe and the device, whatever happened::

        with LiveRun(cfg, workdir) as run:
            run.ready()
            run.measure()
            return run.collect()
    """

    def __init__(self, cfg: ScaleConfig, workdir: Path, start_timeout_s: float = 300.0) -> None:
        self.cfg = cfg
        self.workdir = workdir
        self.start_timeout_s = start_timeout_s
        self.errors: list[str] = []
        self.window: Window | None = None
        self._stop = threading.Event()
        self._log: BinaryIO | None = None
        self._up: subprocess.Popen[bytes] | None = None
        self._switch: float | None = None
        self._bus: Bus | None = None
        self._thread: threading.Thread | None = None
        self._farm: HeadsetFarm | None = None

    def __enter__(self) -> LiveRun:
        try:
            self._start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _start(self) -> None:
        cfg = self.cfg
        path, sc = write_scenario(cfg, self.workdir)
        zport = free_port()
        self.workspace = f"scale{zport}"  # runs side by side never meet
        self.ports = [free_port() for _ in range(cfg.gateways)]
        specs = deployment(cfg, sc, str(path.resolve()), self.ports)
        dev = device_file(cfg, specs, self.workspace, f"tcp/127.0.0.1:{zport}")
        dev_path = self.workdir / f"device-{cfg.label}.yaml"
        dev_path.write_text(yaml.safe_dump(dev, sort_keys=False))
        self.expected = {
            n["id"] if n.get("replicas", 1) == 1 else f"{n['id']}-{r}"
            for n in dev["nodes"]
            for r in range(n.get("replicas", 1))
        }
        self._log = (self.workdir / f"device-{cfg.label}.log").open("wb")
        self.log_name = self._log.name
        self.load = os.getloadavg()[0]
        self.wall0 = time.perf_counter()
        run_for = self.start_timeout_s + cfg.warmup_s + cfg.seconds + 60
        self._up = subprocess.Popen(
            [sys.executable, "-m", "sarw_edge", "up", str(dev_path), "--for", str(run_for)],
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        # the probe's zenoh callbacks and the headset apps' loop share this
        # process's GIL: with Python's 5 ms switch interval one waits up to 5 ms for
        # the other, and every move timed here would carry it (the gateway sets the
        # same for the same reason)
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(0.0005)
        self._bus = _open_bus(self.workspace, zport, 60.0)
        ctx = NodeContext(self.workspace, "harness", "probe", ScaleProbe.KIND, self._bus, WallClock())
        self.probe = ScaleProbe(ctx, probe_params(cfg, measure_from=float("inf")))
        self._thread = threading.Thread(target=run_node, args=(self.probe, self._stop), name="probe", daemon=True)
        self._thread.start()

    def ready(self) -> None:
        """Every node present, the coordinator answering claims, every headset
        connected, then ``warmup_s``; a :class:`SarwError` after ``start_timeout_s``."""
        assert self._up is not None and self._bus is not None and self._thread is not None
        probe, up = self.probe, self._up
        deadline = time.monotonic() + self.start_timeout_s
        while probe.state != "running" and self._thread.is_alive():
            time.sleep(0.05)  # its start (on the probe's thread) makes its tables
        asked = 0.0
        while not self.expected <= set(probe.present) and time.monotonic() < deadline:
            if up.poll() is not None:
                raise SarwError(
                    f"sarw-edge up exited with {up.returncode} before every node started (see {self.log_name})"
                )
            if time.monotonic() - asked > 2.0:  # a presence sent before our subscription reached its node
                asked = time.monotonic()
                _ask_presence(self._bus, probe)
            time.sleep(0.2)
        missing = self.expected - set(probe.present)
        if missing:
            raise SarwError(
                f"nodes not present after {self.start_timeout_s:.0f} s: {sorted(missing)} (see {self.log_name})"
            )
        # the coordinator answers claims: a claim sent before it was reachable
        # waits for its timeout, which would leave the window without one
        while probe.params.claim_id and probe.granted == 0 and time.monotonic() < deadline:
            time.sleep(0.1)
        cfg = self.cfg
        self._farm = HeadsetFarm(
            {human_id(i): self.ports[int(gateway_of(cfg, i).rsplit("-", 1)[1])] for i in range(cfg.humans)},
            cfg.headset_hz,
            probe.head_at,
        )
        self._farm.start()
        if not self._farm.connected.wait(60.0):
            raise SarwError(f"headsets did not connect: {self._farm.errors}")
        time.sleep(cfg.warmup_s)

    def measure(self) -> Window:
        """Meter ``seconds``: each node's CPU time over them (from ``/proc``,
        the process ids from the nodes' presence), its memory at their end,
        this process's own CPU time and the headsets' bytes."""
        assert self._farm is not None
        probe, farm = self.probe, self._farm
        pids = {n: p.pid for n, p in probe.present.items() if n in self.expected}
        kinds = {n: p.kind for n, p in probe.present.items() if n in self.expected}
        t_from = time.time()
        probe.measure_from = t_from
        cpu0 = {n: cpu_seconds(pid) for n, pid in pids.items()}
        ws0 = sum(a.bytes_in for a in farm.apps.values())
        own0 = time.process_time()
        time.sleep(self.cfg.seconds)
        cpu1 = {n: cpu_seconds(pid) for n, pid in pids.items()}
        ws1 = sum(a.bytes_in for a in farm.apps.values())
        own = time.process_time() - own0
        seconds = time.time() - t_from
        rss = {n: r for n, pid in pids.items() if (r := rss_mb(pid)) is not None}
        cpu: dict[str, float] = {}
        for n in pids:
            a, b = cpu0.get(n), cpu1.get(n)
            if a is None or b is None:
                self.errors.append(f"node {n} exited during the run")
            else:
                cpu[n] = b - a
        cpu["harness"] = own
        kinds["harness"] = "scale-probe"
        self.window = Window(t_from, seconds, cpu, kinds, rss, ws1 - ws0)
        return self.window

    def collect(self) -> Capture:
        """The capture of the measured window, once the moves sent at its end
        have had ``FANOUT_GRACE_S`` to arrive; the headsets stop."""
        w, probe, farm = self.window, self.probe, self._farm
        assert w is not None and farm is not None, "collect() after measure()"
        time.sleep(FANOUT_GRACE_S)  # the moves sent at the window's end reach the headset apps
        self.errors += farm.errors
        farm.stop()
        apps = {f"app-{h}": a.seen for h, a in farm.apps.items()}
        self._farm = None
        cfg = self.cfg
        return Capture(
            cfg=cfg,
            mode="live",
            window_s=w.seconds,
            t_from=w.t_from,
            humans=[human_id(i) for i in range(cfg.humans)],
            vpt={h: [t for t in ts if t <= w.t_from + w.seconds] for h, ts in probe.vpt.items()},
            published={hid: s.states for hid, s in probe.seen.items()},
            moves=probe.moves,
            subscribers={"probe": {h: [(pk, t) for _, pk, t in s.states] for h, s in probe.seen.items()}} | apps,
            claim_ms=probe.claim_ms,
            cpu_s=w.cpu_s,
            kinds=w.kinds,
            rss_mb=w.rss_mb,
            bus={"headset_bytes": w.headset_bytes},
            counters={n: dict(h.counters) for n, h in probe.health.items()},
            checks=probe.summary(),
            wall_s=time.perf_counter() - self.wall0,
            load=self.load,
            errors=self.errors,
        )

    def close(self) -> None:
        """Stop the headsets, the probe and its bus, then the device (SIGINT,
        SIGKILL after 60 s); restore the switch interval."""
        if self._farm is not None:
            self._farm.stop()
            self._farm = None
        self._stop.set()
        if self._thread is not None:
            self._thread.join(10.0)
            self._thread = None
        if self._bus is not None:
            self._bus.close()
            self._bus = None
        up, self._up = self._up, None
        if up is not None and up.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                up.send_signal(signal.SIGINT)
            try:
                up.wait(60)
            except subprocess.TimeoutExpired:
                os.killpg(up.pid, signal.SIGKILL)
                up.wait(10)
        if self._log is not None:
            self._log.close()
            self._log = None
        if self._switch is not None:
            sys.setswitchinterval(self._switch)
            self._switch = None


def run_live(cfg: ScaleConfig, workdir: Path, start_timeout_s: float = 300.0) -> Capture:
    with LiveRun(cfg, workdir, start_timeout_s) as run:
        run.ready()
        run.measure()
        return run.collect()
