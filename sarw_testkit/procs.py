"""Real processes and real Zenoh sessions for integration tests.

::

    from sarw_testkit.procs import free_port, zenoh_router, spawn_node, open_test_bus, wait_for, stop_process

    port = free_port()
    with zenoh_router(port), open_test_bus(port, "test") as bus:
        proc = spawn_node("echo", "e1", port, params={"rate_hz": 20})
        try:
            got = []
            bus.subscribe("sarw/test/ros/**", lambda k, f: got.append(f))
            assert wait_for(lambda: len(got) >= 3, timeout=20, drain=bus)
        finally:
            stop_process(proc)

Every session is on 127.0.0.1 with multicast scouting off, so tests run side
by side on free ports. Node processes are started with ``subprocess`` (never
a fork after ``zenoh.open``) and write their stderr to a temporary file:
:func:`process_log` reads it back for a failing assertion's message.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from sarw_edge.bus.base import Bus
from sarw_edge.bus.zenoh_bus import ZenohBus, ZenohSettings, open_bus

REPO = Path(__file__).resolve().parents[1]

#: every process spawned through this module, so a test's finally can reap them
_SPAWNED: list[subprocess.Popen[bytes]] = []


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def listening(port: int) -> bool:
    """Whether something accepts TCP connections on 127.0.0.1:PORT."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def router_settings(port: int) -> ZenohSettings:
    return ZenohSettings(mode="router", listen=(endpoint(port),), connect=(), multicast_scouting=False)


def client_settings(port: int, mode: str = "client") -> ZenohSettings:
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",) if mode == "peer" else ()
    return ZenohSettings(mode=mode, connect=(endpoint(port),), listen=listen, multicast_scouting=False)


@contextlib.contextmanager
def zenoh_router(port: int, workspace: str = "test") -> Iterator[ZenohBus]:
    """A router-mode session listening on tcp/127.0.0.1:PORT (a bus too)."""
    bus = open_bus(workspace, router_settings(port))
    try:
        yield bus
    finally:
        bus.close()


def open_test_bus(port: int, workspace: str = "test", mode: str = "client") -> ZenohBus:
    """A bus connected to the router on ``port``; use it as a context manager
    and drain ``bus.inbox`` (or :func:`wait_for` with ``drain=bus``)."""
    return open_bus(workspace, client_settings(port, mode))


def node_command(
    kind: str,
    node_id: str,
    port: int,
    params: dict[str, Any] | None = None,
    workspace: str = "test",
    device: str = "dev",
    health_hz: float = 1.0,
    extra: Sequence[str] = (),
    mode: str = "client",
) -> list[str]:
    """The command line of a node joining the router on ``port`` as a client,
    or as a peer (listening on a free loopback port) with ``mode="peer"``."""
    listen = ["--listen", "tcp/127.0.0.1:0"] if mode == "peer" else []
    return [
        sys.executable,
        "-m",
        "sarw_edge",
        "node",
        kind,
        "--id",
        node_id,
        "--workspace",
        workspace,
        "--device",
        device,
        "--params",
        json.dumps(params or {}),
        "--health-hz",
        str(health_hz),
        "--mode",
        mode,
        "--connect",
        endpoint(port),
        "--no-multicast-scouting",
        *listen,
        *extra,
    ]


def spawn(cmd: Sequence[str], log_name: str = "proc") -> subprocess.Popen[bytes]:
    """Start ``cmd`` from the repository root, stdout and stderr to a temp file."""
    log = tempfile.NamedTemporaryFile(prefix=f"sarw-{log_name}-", suffix=".log", delete=False)  # noqa: SIM115
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    proc = subprocess.Popen(list(cmd), cwd=REPO, stdout=log, stderr=subprocess.STDOUT, env=env)
    proc.log_path = log.name  # type: ignore[attr-defined]
    log.close()
    _SPAWNED.append(proc)
    return proc


def spawn_node(
    kind: str,
    node_id: str,
    port: int,
    params: dict[str, Any] | None = None,
    workspace: str = "test",
    device: str = "dev",
    health_hz: float = 1.0,
) -> subprocess.Popen[bytes]:
    """``python -m sarw_edge node KIND --id NODE_ID`` as a client of the router on ``port``."""
    return spawn(node_command(kind, node_id, port, params, workspace, device, health_hz), node_id)


def process_log(proc: subprocess.Popen[bytes]) -> str:
    """What the process wrote so far (stdout and stderr together)."""
    path = getattr(proc, "log_path", None)
    if path is None:
        return ""
    try:
        return Path(path).read_text(errors="replace")
    except OSError:
        return ""


def stop_process(proc: subprocess.Popen[bytes], sig: int = signal.SIGTERM, timeout: float = 10.0) -> int:
    """Send ``sig``, wait, SIGKILL if it lingers; return the exit code."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout)
    if proc in _SPAWNED:
        _SPAWNED.remove(proc)
    return int(proc.returncode)


def kill_all() -> None:
    """SIGKILL every process this module spawned that is still running."""
    for proc in list(_SPAWNED):
        if proc.poll() is None:
            proc.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(5)
        _SPAWNED.remove(proc)


def wait_for(
    predicate: Callable[[], bool], timeout: float = 20.0, drain: Bus | None = None, interval: float = 0.02
) -> bool:
    """Drain ``drain``'s inbox (if given) until ``predicate()`` or ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        if drain is not None:
            drain.inbox.drain(timeout=interval)
        else:
            time.sleep(interval)


def children_of(pid: int) -> list[int]:
    """The pids whose parent is ``pid`` (Linux /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        # "pid (comm) state ppid ...": comm may hold spaces, so split after ')'
        fields = stat.rpartition(")")[2].split()
        if len(fields) > 1 and int(fields[1]) == pid:
            out.append(int(d.name))
    return sorted(out)


def sarw_edge(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    """Run ``python -m sarw_edge ARGS`` to completion, capturing its output."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH", "")) if p)}
    return subprocess.run(
        [sys.executable, "-m", "sarw_edge", *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


LAB = REPO / "deploy" / "lab"


def copy_lab(dst: Path) -> Path:
    """The shipped lab set (its device files and the room they name) in ``dst``,
    without certificates; ``dst`` itself is returned."""
    shutil.copytree(LAB, dst, dirs_exist_ok=True, ignore=shutil.ignore_patterns("certs"))
    return dst
