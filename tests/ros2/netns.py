"""ROS 2 peers in a network namespace of their own, joined to the test's Zenoh
router through a Unix socket.

DDS discovery multicasts on every interface; in a test it must never leave
the machine. :class:`NetNs` holds a private user and network namespace
(``unshare -rn``, then ``ip link set lo up``: only a loopback, nothing to
leak onto) and runs commands inside it with ``nsenter``. A Unix socket is a
file, so it reaches across namespaces: the router of the test listens on one
and the bridge inside the namespace connects to it. Each namespace gets its
own ROS domain id too, so parallel tests never cross.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from typing import Any

from sarw_edge.bus.zenoh_bus import ZenohBus, ZenohSettings, open_bus
from sarw_testkit.procs import REPO, endpoint, free_port, spawn

_DOMAINS = itertools.count((os.getpid() * 7) % 60)


def netns_available() -> bool:
    if not (shutil.which("unshare") and shutil.which("nsenter") and shutil.which("ip")):
        return False
    r = subprocess.run(["unshare", "-n" if os.geteuid() == 0 else "-rn", "true"], capture_output=True)
    return r.returncode == 0


def ros2_available() -> bool:
    r = subprocess.run([sys.executable, "-c", "import rclpy, sensor_msgs.msg"], capture_output=True)
    return r.returncode == 0


class NetNs:
    """A private network namespace with a ROS domain id; ``env`` is what its processes get."""

    def __init__(self) -> None:
        # as root a plain network namespace; otherwise inside a user namespace too (-r), where
        # Zenoh over the Unix socket loses large messages (seen here): the tests need root for those
        self.user = os.geteuid() != 0
        self.holder = subprocess.Popen(
            ["unshare", "-rn" if self.user else "-n", "sh", "-c", "ip link set lo up && exec sleep 100000"],
            stdin=subprocess.DEVNULL,
        )
        self.domain = 1 + next(_DOMAINS) % 100
        self.env = {
            "ROS_DOMAIN_ID": str(self.domain),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "FASTDDS_BUILTIN_TRANSPORTS": "LARGE_DATA",
        }
        # wait until the loopback is up inside
        for _ in range(100):
            r = subprocess.run(self.wrap(["ip", "-br", "link", "show", "lo"]), capture_output=True, text=True)
            if "UP" in r.stdout or "UNKNOWN" in r.stdout:
                break

    def wrap(self, cmd: Sequence[str]) -> list[str]:
        user = ["-U", "--preserve-credentials"] if self.user else []
        return ["nsenter", "-t", str(self.holder.pid), *user, "-n", "--", *cmd]

    def spawn(self, cmd: Sequence[str], name: str, env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
        """``cmd`` inside the namespace (output to a log, see ``process_log``)."""
        saved = dict(os.environ)
        os.environ.update({**self.env, **(env or {})})
        try:
            return spawn(self.wrap(cmd), name)
        finally:
            os.environ.clear()
            os.environ.update(saved)

    def peer(self, out: str, *args: str) -> Peer:
        """The ROS 2 test peer (``peer.py``) inside the namespace, writing JSON lines to ``out``."""
        env = {**os.environ, **self.env, "PYTHONUNBUFFERED": "1"}
        proc = subprocess.Popen(
            self.wrap([*PEER, "--out", out, *args]),
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=open(out + ".log", "wb"),  # noqa: SIM115 (the child keeps it)
            env=env,
            cwd=REPO,
        )
        return Peer(proc, out)

    def close(self) -> None:
        self.holder.kill()
        self.holder.wait(5)


@contextlib.contextmanager
def netns() -> Iterator[NetNs]:
    ns = NetNs()
    try:
        yield ns
    finally:
        ns.close()


@contextlib.contextmanager
def router_with_socket(workspace: str) -> Iterator[tuple[int, str, ZenohBus]]:
    """A Zenoh router on 127.0.0.1 and on a Unix socket: ``(port, socket endpoint, bus)``."""
    port = free_port()
    path = tempfile.mktemp(prefix="sarw-ros-", suffix=".sock", dir="/tmp")
    sock = f"unixsock-stream/{path}"
    bus = open_bus(
        workspace, ZenohSettings(mode="router", listen=(endpoint(port), sock), connect=(), multicast_scouting=False)
    )
    try:
        yield port, sock, bus
    finally:
        bus.close()
        with contextlib.suppress(OSError):
            os.unlink(path)


def bridge_command(
    node_id: str, sock: str, params: dict[str, Any], workspace: str, kind: str = "ros2-bridge"
) -> list[str]:
    """A node joining through the Unix socket (from inside a namespace)."""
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
        "robot",
        "--params",
        json.dumps(params),
        "--health-hz",
        "2",
        "--mode",
        "client",
        "--connect",
        sock,
        "--no-multicast-scouting",
    ]


PEER = [sys.executable, str(REPO / "tests" / "ros2" / "peer.py")]


class Peer:
    """A running peer: ``send`` a command, ``lines`` what it recorded."""

    def __init__(self, proc: subprocess.Popen[bytes], out: str) -> None:
        self.proc = proc
        self.out = out

    def send(self, **cmd: Any) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write((json.dumps(cmd) + "\n").encode())
        self.proc.stdin.flush()

    def lines(self, topic: str | None = None) -> list[dict[str, Any]]:
        try:
            with open(self.out) as f:
                rows = [json.loads(ln) for ln in f if ln.endswith("\n")]
        except OSError:
            return []
        return [r for r in rows if topic is None or r.get("topic") == topic]

    def log(self) -> str:
        try:
            with open(self.out + ".log", errors="replace") as f:
                return f.read()
        except OSError:
            return ""

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
