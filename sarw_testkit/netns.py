"""Hosts as Linux network namespaces on one machine, for tests across machines.

::

    with Hosts({"coord": "192.0.2.1", "robot": "192.0.2.2"}) as hosts:
        proc = spawn(hosts.cmd("robot", [sys.executable, "-m", "sarw_edge", "up", "robot.yaml"]))
        hosts.partition("robot")      # its cable unplugged: `ip link set ... down`
        hosts.heal("robot")

Each host is a namespace with its own loopback and one veth ``eth0`` plugged
into a bridge in a "switch" namespace, addressed in 192.0.2.0/24 (TEST-NET-1,
RFC 5737: documentation only, never routed), with no default route: nothing
leaves the machine. Needs root and ``ip`` (iproute2); :func:`available` says
whether the tests can run. Namespaces are named with the test process's id and
removed on exit (and a leftover of a killed run is removed by the next).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
from collections.abc import Sequence
from types import TracebackType

PREFIX = "sarwt"


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=10)


def available() -> str | None:
    """``None`` when namespaces can be made here, else why not."""
    if shutil.which("ip") is None:
        return "no ip (iproute2) command"
    if os.geteuid() != 0:
        return "network namespaces need root"
    name = f"{PREFIX}probe{os.getpid()}"
    try:
        _ip("netns", "add", name)
    except (subprocess.CalledProcessError, OSError) as err:
        return f"cannot make a network namespace: {getattr(err, 'stderr', err)}"
    _ip("netns", "del", name, check=False)
    return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_leftovers() -> None:
    """Namespaces of earlier test processes that are gone (a killed run)."""
    out = _ip("netns", "list", check=False).stdout
    for line in out.splitlines():
        name = line.split()[0] if line.strip() else ""
        if not name.startswith(PREFIX):
            continue
        tail = name[len(PREFIX) :].split("-")[0]
        if tail.isdigit() and not _alive(int(tail)):
            _ip("netns", "del", name, check=False)


class Hosts:
    """Namespaces ``<prefix><pid>-<host>`` joined by one switch."""

    def __init__(self, addresses: dict[str, str], prefix_len: int = 24) -> None:
        self.addresses = dict(addresses)
        self.tag = f"{PREFIX}{os.getpid()}"
        self.switch = f"{self.tag}-sw"
        self.prefix_len = prefix_len
        self._made: list[str] = []

    def ns(self, host: str) -> str:
        return f"{self.tag}-{host}"

    def _port(self, host: str) -> str:
        return f"p{os.getpid() % 100000}{list(self.addresses).index(host)}"[:15]

    def __enter__(self) -> Hosts:
        remove_leftovers()
        try:
            self._make()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, et: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    def _make(self) -> None:
        _ip("netns", "add", self.switch)
        self._made.append(self.switch)
        _ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        _ip("-n", self.switch, "link", "set", "br0", "up")
        for host, addr in self.addresses.items():
            ns, port = self.ns(host), self._port(host)
            _ip("netns", "add", ns)
            self._made.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", self.switch, "link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", ns)
            _ip("-n", self.switch, "link", "set", port, "master", "br0")
            _ip("-n", self.switch, "link", "set", port, "up")
            _ip("-n", ns, "addr", "add", f"{addr}/{self.prefix_len}", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")

    def cmd(self, host: str, argv: Sequence[str]) -> list[str]:
        """``argv`` run inside ``host``."""
        return ["ip", "netns", "exec", self.ns(host), *argv]

    def partition(self, host: str) -> None:
        """Unplug ``host`` from the switch."""
        _ip("-n", self.switch, "link", "set", self._port(host), "down")

    def heal(self, host: str) -> None:
        _ip("-n", self.switch, "link", "set", self._port(host), "up")

    def close(self) -> None:
        for ns in reversed(self._made):
            with contextlib.suppress(Exception):
                _ip("netns", "del", ns, check=False)
        self._made.clear()
