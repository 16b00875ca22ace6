"""``sarw-edge up``: one device's router session and its node processes.

The supervisor opens the device's own session (a router by default) on the
endpoint its file names, so a device needs nothing else running, and starts
one ``sarw-edge node`` process per node, connecting to it. It then watches
them:

* a node that exits is restarted by its ``restart`` policy (``always``,
  ``on-failure``: a non-zero code, ``never``), after a backoff that doubles
  with each quick exit (``backoff_initial_s`` up to ``backoff_max_s``); the
  backoff resets only once the node has run ``stable_s`` (10 s) in one go;
  after ``crash_loop_after`` (3) quick exits in a row the node is reported
  crash-looping, with its last error; the supervisor logs each exit with its
  code;
* a node that exits with code 2 (a configuration error: ``sarw-edge node``
  exits 2 when its kind, its parameters or its start raise
  :class:`~sarw_edge.errors.ConfigError`; an external process is taken at its
  word) is never restarted, whatever its ``restart`` policy, since it would
  fail the same way again: the supervisor logs the node and its last error
  line and stops the whole device, which then exits 2; a node marked
  ``optional: true`` is instead left stopped while the device goes on, its
  state ``config-error`` in the report;
* it keeps each node's last reported rejections and errors per incarnation
  (:mod:`sarw_edge.runtime.history`), which outlive the node's restarts, and
  answers ``device/<device>/report`` with them (``sarw-edge status`` shows
  them);
* a node with ``stop_device_on_exit: true`` that exits with code 0 (it set
  ``finished``: its work is done, e.g. a simulated game ended) stops the whole
  device, which then exits 0;
* when every node has ended and none will restart, the device stops, exit 0
  if they all exited 0, 2 if one ended with a configuration error, else 1 (a
  device without nodes is a plain router and runs until stopped);
* SIGINT, SIGTERM or ``--for`` stop it: SIGTERM to every node, SIGKILL after
  ``grace_s``, the session closed, exit 0.

Each run has a temporary directory (``$SARW_RUN_DIR`` in the nodes), removed
when the device stops: what a node keeps there outlives the node's restarts
but not the run (a coordinator without a ``db`` journals there).

Node processes run in their own sessions (process groups), so a Ctrl-C in the
terminal reaches the supervisor alone, which stops them in order; each node
watches its parent and stops if the supervisor vanishes.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from types import FrameType
from typing import IO, Any

from sarw_edge.errors import BusError
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import DeviceReport, Frame, Header, NodeHealth, NodePresence, NodeReport
from sarw_edge.runtime.device import DeviceFile, NodeSpec, beyond_loopback, node_endpoint
from sarw_edge.runtime.history import NodeHistory
from sarw_edge.runtime.node_proc import EXIT_CONFIG
from sarw_edge.store import ENV_RUN_DIR

#: a node's parameters longer than this (as JSON) go in a file, ``--params @FILE``
PARAMS_INLINE_MAX = 64 * 1024
ENV_SUPERVISOR = "SARW_SUPERVISOR_PID"

log = logging.getLogger("sarw_edge.up")


@dataclass
class _Child:
    spec: NodeSpec
    history: NodeHistory
    proc: subprocess.Popen[bytes] | None = None
    started_at: float = 0.0
    restarts: int = 0
    quick_exits: int = 0
    next_start: float | None = 0.0  # None: will not start again
    last_code: int | None = None
    threads: list[threading.Thread] = field(default_factory=list)
    #: the last lines the process printed (its last error line is kept at exit)
    tail: deque[str] = field(default_factory=lambda: deque(maxlen=50))
    finished: bool = False
    #: it exited with a configuration error (code 2): it is not started again
    config_error: bool = False


def _describe(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name} (exit code {code})"
        except ValueError:
            return f"killed by signal {-code} (exit code {code})"
    return f"exit code {code}"


_EXCEPTION_LINE = re.compile(r"^[A-Za-z_][\w.]*(Error|Exception|Exit|Interrupt)\b.*")


def _last_error(lines: list[str]) -> str:
    """What a process that ended said last about why: its last ``error: ...``
    line, else the last exception line of a traceback or critical log line."""
    for line in reversed(lines):
        if line.startswith("error: "):
            return line[len("error: ") :][:300]
    for line in reversed(lines):
        if _EXCEPTION_LINE.match(line) or " CRITICAL " in line:
            return line[:300]
    return ""


class Supervisor:
    """Run ``device``; ``overrides`` (zenoh settings from the command line)
    win over the file's."""

    def __init__(
        self,
        device: DeviceFile,
        overrides: Any = None,
        grace: float | None = None,
        verbose: int = 0,
        python: str = sys.executable,
    ) -> None:
        from sarw_edge.bus.zenoh_bus import ZenohSettings

        self.device = device
        z = device.zenoh
        from sarw_edge.security.profile import device_cfg

        settings = ZenohSettings(
            mode=z.mode,
            listen=z.listen,
            connect=z.connect,
            multicast_scouting=z.multicast_scouting,
            config_file=z.config,
            # the secure profile's TLS and access rules first, the file's own values after
            cfg=device_cfg(device) + z.cfg,
        )
        if overrides is not None:
            settings = settings.override(overrides)
        self.settings = settings
        listen = settings.listen or z.listen
        self.endpoint = node_endpoint(listen)
        self.grace = device.supervisor.grace_s if grace is None else grace
        self.verbose = verbose
        self.python = python
        self.children = [_Child(spec, NodeHistory(spec.id, spec.kind)) for spec in device.nodes]
        self._by_id = {c.spec.id: c for c in self.children}
        #: a directory that lives as long as this run: the nodes' temporary
        #: state that must outlive their restarts (the coordinator's journal)
        self.run_dir = ""
        self._stop = threading.Event()
        self._stop_reason = ""
        #: what :meth:`run` returns once stopped
        self._code = 0
        self._out_lock = threading.Lock()
        self._params_dir: str | None = None

    # ------------------------------------------------------------------ processes

    def command(self, spec: NodeSpec) -> list[str]:
        if spec.command:  # an external process: its own command line
            here = os.path.dirname(os.path.abspath(self.device.path))
            return [a.replace("{python}", self.python).replace("{device_dir}", here) for a in spec.command]
        mode = self.device.zenoh.node_mode
        cmd = [
            self.python,
            "-m",
            "sarw_edge",
            "node",
            spec.kind,
            "--id",
            spec.id,
            "--workspace",
            self.device.workspace,
            "--device",
            self.device.device,
            "--params",
            self._params_arg(spec),
            "--health-hz",
            repr(spec.health_hz),
            "--seed",
            str(spec.seed),
            "--mode",
            mode,
            "--connect",
            self.endpoint,
            "--no-multicast-scouting",
        ]
        if mode == "peer":
            cmd += ["--listen", "tcp/127.0.0.1:0"]
        if self.verbose > 1:
            cmd.insert(3, "-vv")
        return cmd

    def _params_arg(self, spec: NodeSpec) -> str:
        """The ``--params`` argument: the JSON itself, or ``@FILE`` when it is
        too long for a command line (Linux takes at most 128 KiB per argument:
        a coordinator preloading a thousand holograms has more)."""
        text = json.dumps(spec.params)
        if len(text) <= PARAMS_INLINE_MAX:
            return text
        if self._params_dir is None:
            self._params_dir = tempfile.mkdtemp(prefix="sarw-up-params-")
        path = os.path.join(self._params_dir, f"{spec.id}.json")
        with open(path, "w") as fh:
            fh.write(text)
        return "@" + path

    def _start(self, child: _Child) -> None:
        env = {**os.environ, **child.spec.env, ENV_SUPERVISOR: str(os.getpid()), "PYTHONUNBUFFERED": "1"}
        if self.run_dir:
            env[ENV_RUN_DIR] = self.run_dir
        child.proc = subprocess.Popen(
            self.command(child.spec),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        )
        child.started_at = time.monotonic()
        child.next_start = None
        child.tail.clear()
        child.history.started(child.proc.pid, time.time())
        assert child.proc.stdout is not None
        t = threading.Thread(target=self._forward, args=(child, child.proc.stdout), daemon=True)
        t.start()
        child.threads = [t]
        log.info("started node %s (%s) pid %d", child.spec.id, child.spec.kind, child.proc.pid)

    def _forward(self, child: _Child, stream: IO[bytes]) -> None:
        node_id = child.spec.id
        for raw in iter(stream.readline, b""):
            line = raw.decode(errors="replace").rstrip("\n")
            child.tail.append(line)
            with self._out_lock:
                print(f"[{node_id}] {line}", file=sys.stderr, flush=True)
        stream.close()

    def _exited(self, child: _Child, code: int, now: float) -> None:
        spec = child.spec
        pid = child.proc.pid if child.proc is not None else 0
        for t in child.threads:  # its last lines are read (EOF comes with its death) before they are looked at
            t.join(timeout=2.0)
        child.last_code = code
        child.proc = None
        child.finished = code == 0
        error = _last_error(list(child.tail)) if code else ""
        child.history.exited(pid, _describe(code), error)
        if self._stop.is_set():
            return
        if spec.stop_device_on_exit and code == 0:
            log.info("node %s finished (exit code 0): stopping device %s", spec.id, self.device.device)
            self.stop(f"node {spec.id} finished")
            return
        if code == EXIT_CONFIG:  # it would fail the same way again: never restarted
            child.config_error = True
            child.next_start = None
            why = error or "no error line printed"
            if spec.optional:
                log.error(
                    "node %s exited with a configuration error (exit code 2): %s; optional: left stopped, "
                    "device %s goes on",
                    spec.id,
                    why,
                    self.device.device,
                )
                return
            log.error(
                "node %s exited with a configuration error (exit code 2): %s; stopping device %s",
                spec.id,
                why,
                self.device.device,
            )
            self._code = EXIT_CONFIG
            self.stop(f"node {spec.id} has a configuration error: {why}")
            return
        again = spec.restart == "always" or (spec.restart == "on-failure" and code != 0)
        if not again:
            log.warning("node %s exited, %s; restart: %s, not restarting", spec.id, _describe(code), spec.restart)
            child.next_start = None
            return
        sup = self.device.supervisor
        if now - child.started_at >= sup.stable_s:
            child.quick_exits = 0  # it ran stably: the backoff starts over
        child.quick_exits += 1
        delay = min(sup.backoff_max_s, sup.backoff_initial_s * 2 ** (child.quick_exits - 1))
        child.restarts += 1
        child.next_start = now + delay
        log.warning(
            "node %s exited, %s: restarting in %.1f s (restart #%d)", spec.id, _describe(code), delay, child.restarts
        )

    # ------------------------------------------------------------------ history

    def _state(self, c: _Child, now: float) -> tuple[str, float]:
        sup = self.device.supervisor
        # crash-looping until a run lasts stable_s, whether it runs right now or waits
        looping = c.quick_exits >= sup.crash_loop_after
        if c.proc is not None:
            return ("crash-looping" if looping and now - c.started_at < sup.stable_s else "running"), 0.0
        if c.config_error:
            return "config-error", 0.0
        if c.next_start is None:
            return ("finished" if c.finished else "stopped"), 0.0
        return ("crash-looping" if looping else "restarting"), c.next_start - now

    def report(self) -> DeviceReport:
        """Every node's incarnations, counts and restart state, now."""
        now = time.monotonic()
        nodes: list[NodeReport] = []
        for c in self.children:
            state, wait = self._state(c, now)
            nodes.append(c.history.report(state, c.restarts, c.quick_exits, wait))
        header = Header(time.time(), "", f"{self.device.device}/supervisor")
        return DeviceReport(header, self.device.device, self.device.supervisor.stable_s, nodes)

    def _on_health(self, key: str, h: NodeHealth) -> None:
        c = self._by_id.get(h.node_id)
        if c is not None and h.device_id == self.device.device:
            c.history.on_health(h)

    def _on_presence(self, key: str, p: NodePresence) -> None:
        c = self._by_id.get(p.node_id)
        if c is not None and p.device_id == self.device.device:
            c.history.on_presence(p)

    def _on_report_query(self, key: str, payload: Frame | None) -> list[tuple[str, Frame]]:
        ws = self.device.workspace
        return [(keys.key(ws, "device.report", device_id=self.device.device), self.report())]

    # ------------------------------------------------------------------ control

    def stop(self, reason: str = "") -> None:
        if not self._stop.is_set():
            self._stop_reason = reason
            self._stop.set()

    def run(self, duration: float | None = None) -> int:
        """Run until a signal, ``duration`` seconds, a configuration error of
        a node that is not optional, or the nodes are done. Returns 0 on a
        clean stop, 2 on a configuration error (of a node that is not optional,
        or of one of the last nodes to end), 1 when the last nodes ended in
        another failure."""
        from sarw_edge.bus.zenoh_bus import open_bus

        def on_signal(signum: int, _frame: FrameType | None) -> None:
            self.stop(signal.Signals(signum).name)

        try:
            bus = open_bus(self.device.workspace, self.settings)
        except BusError as err:
            where = ", ".join(self.settings.listen or ())
            raise BusError(
                f"device {self.device.device}: cannot open its {self.settings.mode} session on {where} "
                f"(is another device running there?): {err}"
            ) from None
        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        self._warn_exposed()
        self.run_dir = tempfile.mkdtemp(prefix=f"sarw-{self.device.device}-")
        ws, dev = self.device.workspace, self.device.device
        bus.subscribe(keys.pattern(ws, "health", device_id=dev), self._on_health, NodeHealth)
        bus.subscribe(keys.pattern(ws, "presence", device_id=dev), self._on_presence, NodePresence)
        bus.declare_queryable(keys.key(ws, "device.report", device_id=dev), self._on_report_query)
        try:
            log.info(
                "device %s of workspace %s up: zenoh %s on %s, %d node(s)",
                self.device.device,
                self.device.workspace,
                self.settings.mode,
                ", ".join(self.settings.listen or ()),
                len(self.children),
            )
            deadline = None if duration is None else time.monotonic() + duration
            while not self._stop.is_set():
                now = time.monotonic()
                if deadline is not None and now >= deadline:
                    self.stop(f"--for {duration:g} s elapsed")
                    break
                for child in self.children:
                    if child.proc is not None:
                        rc = child.proc.poll()
                        if rc is not None:
                            self._exited(child, rc, now)
                    if self._stop.is_set():
                        break
                    if child.proc is None and child.next_start is not None and now >= child.next_start:
                        self._start(child)
                ended = all(c.proc is None and c.next_start is None for c in self.children)
                if self.children and ended and not self._stop.is_set():
                    failed = [c.spec.id for c in self.children if c.last_code not in (0, None)]
                    config = any(c.config_error for c in self.children)
                    self._code = EXIT_CONFIG if config else 1 if failed else 0
                    self.stop("every node has ended" + (f" ({', '.join(failed)} failed)" if failed else ""))
                    break
                bus.inbox.drain(timeout=0.05)  # health and presence of the nodes, report queries
            log.info("stopping device %s: %s", self.device.device, self._stop_reason or "stop requested")
            self._terminate()
        finally:
            bus.close()
            shutil.rmtree(self.run_dir, ignore_errors=True)
            for s, h in old.items():
                signal.signal(s, h)
            if self._params_dir is not None:
                shutil.rmtree(self._params_dir, ignore_errors=True)
        log.info("device %s stopped", self.device.device)
        return self._code

    def _warn_exposed(self) -> None:
        for ep in self.settings.listen or ():
            if beyond_loopback(ep) and not ep.startswith(("tls/", "quic/")):
                log.warning(
                    "device %s listens on %s beyond loopback without TLS: anyone on that network can join and act as "
                    "any device; between machines use the secure profile (certificates, TLS, access rules: docs/security.md)",
                    self.device.device,
                    ep,
                )

    def _terminate(self) -> None:
        running = [c for c in self.children if c.proc is not None and c.proc.poll() is None]
        for c in running:
            assert c.proc is not None
            with contextlib.suppress(ProcessLookupError):
                if c.spec.command:  # an external process may be a launcher: its whole group
                    os.killpg(c.proc.pid, signal.SIGTERM)
                else:
                    c.proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + self.grace
        for c in running:
            assert c.proc is not None
            try:
                c.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.warning("node %s did not stop within %.1f s: SIGKILL", c.spec.id, self.grace)
                with contextlib.suppress(ProcessLookupError):
                    if c.spec.command:
                        os.killpg(c.proc.pid, signal.SIGKILL)
                c.proc.kill()
                c.proc.wait()
        for c in self.children:
            for t in c.threads:
                t.join(timeout=1.0)
