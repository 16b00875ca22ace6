"""Checks of a set of device files together: what one file alone cannot show.

``sarw-edge check FILE [FILE ...]`` loads each file strictly
(:mod:`sarw_edge.runtime.device`), then checks the set as one workspace:

* **keypoints for alignment**: every ``alignment`` node needs a node of the
  set that publishes robot keypoints (a ``human-detector`` on a robot's
  colour images, or a simulated robot's detector); keypoints in pixels (the
  detector's) need ``pixel_keypoints: true`` and the same robot's depth
  images and camera info;
* **a robot's map**: a ``robot-agent`` that names no map plans in a built-in
  scenario (a note);
* **the game's holograms**: a ``game-referee`` waits until the coordinator
  holds every hologram of its game, so a coordinator of the set must preload
  them (``game:`` naming the same game, or ``holograms``);
* **ports**: no two listeners (a device's Zenoh endpoints, a node's server
  ``host``/``port``) share a port of one address. The files are taken to be
  able to run on one machine, as a rehearsal of a lab runs them
  (``one_host``); with ``one_host=False`` (``check --separate-hosts``) only
  listeners of one device, or on one named address, are compared;
* **the workspace policy**: a secure device whose ``policy.json`` is not
  signed by its CA (``policy.json.sig``) or no longer matches its file
  (re-run ``sarw-edge certs``).

Each finding names the file, the line and the field, as load errors do.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sarw_edge.errors import SarwError
from sarw_edge.node.uses import Action, parse_entry
from sarw_edge.runtime.device import DeviceFile, NodeSpec, endpoint_host

ERROR = "error"
NOTE = "note"

#: node kinds whose keypoints are pixels of the robot's colour image
PIXEL_KEYPOINT_KINDS = frozenset({"human-detector"})
_ANY_HOSTS = ("0.0.0.0", "::", "[::]", "")
_UDP = ("udp", "quic")


@dataclass(frozen=True)
class Finding:
    level: str
    message: str

    def __str__(self) -> str:
        return f"{self.level}: {self.message}"


@dataclass(frozen=True)
class _Placed:
    """One node of the set, with its parsed parameters."""

    dev: DeviceFile
    node: NodeSpec
    params: Any

    def at(self, field_: str = "") -> str:
        where = f"nodes[{self.node.group or self.node.id}]" + (f".params.{field_}" if field_ else "")
        return f"{self.dev.path}:{self.node.line}: {where}"

    def publishes(self, stream: str) -> bool:
        from sarw_edge.kinds import node_class

        return any(
            action is Action.PUBLISH and parse_entry(text).stream == stream
            for action, text in node_class(self.node.kind).USES.entries()
        )

    def param(self, name: str, default: Any = None) -> Any:
        return getattr(self.params, name, default)


def _placed(devices: Sequence[DeviceFile]) -> list[_Placed]:
    from sarw_edge.kinds import node_class
    from sarw_edge.node.params import parse_params

    out: list[_Placed] = []
    for dev in devices:
        seen: set[str] = set()
        for n in dev.nodes:
            if n.command or (n.group or n.id) in seen:
                continue
            seen.add(n.group or n.id)
            out.append(_Placed(dev, n, parse_params(node_class(n.kind).Params, n.params, f"{n.id}.params")))
    return out


def check_set(devices: Sequence[DeviceFile], *, one_host: bool = True) -> list[Finding]:
    """Every finding of the set, errors first."""
    nodes = _placed(devices)
    found = [
        *_keypoints(nodes),
        *_game_holograms(nodes),
        *_default_maps(nodes),
        *_ports(devices, nodes, one_host),
        *_policies(devices),
    ]
    return sorted(found, key=lambda f: f.level != ERROR)


# --------------------------------------------------------------------------- keypoints


def _keypoints(nodes: list[_Placed]) -> Iterable[Finding]:
    sources = [n for n in nodes if n.publishes("robot.keypoints") and (n.param("keypoints_hz", 1.0) or 0) > 0]
    for a in (n for n in nodes if n.node.kind == "alignment"):
        if not sources:
            yield Finding(
                ERROR,
                f"{a.at()}: alignment: no node of these device files publishes robot keypoints (a human-detector "
                "on the robot's colour images): no headset can be aligned (give check every device file of the lab)",
            )
            continue
        pixels = [s for s in sources if s.node.kind in PIXEL_KEYPOINT_KINDS]
        if pixels and not a.param("pixel_keypoints"):
            s = pixels[0]
            yield Finding(
                ERROR,
                f"{a.at('pixel_keypoints')}: the keypoints of robot {s.param('robot_id')!r} come from "
                f"{s.node.kind} ({s.at()}) in pixels: set pixel_keypoints: true",
            )
        if a.param("pixel_keypoints"):
            for s in pixels:
                rid = s.param("robot_id")
                for stream in ("robot.depth", "robot.camera_info"):
                    if not any(n.publishes(stream) and n.param("robot_id") == rid for n in nodes):
                        yield Finding(
                            ERROR,
                            f"{a.at('pixel_keypoints')}: pixel keypoints of robot {rid!r} need its "
                            f"{stream.split('.')[1]} (a camera with depth, or the ros2-bridge's depth and "
                            "camera_info topics): no node of these files publishes it",
                        )


# --------------------------------------------------------------------------- the game's holograms


def _game_holograms(nodes: list[_Placed]) -> Iterable[Finding]:
    from sarw_edge.kinds.coordinator import preload
    from sarw_edge.workspace.files import load_game

    referees = [n for n in nodes if n.node.kind == "game-referee"]
    coordinators = [n for n in nodes if n.node.kind == "coordinator"]
    if not referees:
        return
    if not coordinators:
        for r in referees:
            yield Finding(
                NOTE,
                f"{r.at('game')}: no coordinator among these files: whether it holds the game's holograms is "
                "not checked (give check the coordinator's file too)",
            )
        return
    held: set[str] = set()
    for c in coordinators:
        try:
            held |= {h.id for h in preload(c.params)}
        except SarwError as err:  # already refused when the file loaded
            yield Finding(ERROR, f"{c.at('game')}: {err.message}")
    for r in referees:
        missing = sorted(load_game(r.param("game")).hologram_ids - held)
        if missing:
            c = coordinators[0]
            yield Finding(
                ERROR,
                f"{r.at('game')}: the game's holograms {', '.join(missing)} are held by no coordinator "
                f"({c.at()}): the referee would wait for them forever; give the coordinator "
                "game: (the same game file) or list them in its holograms",
            )


def _default_maps(nodes: list[_Placed]) -> Iterable[Finding]:
    for n in nodes:
        if n.node.kind == "robot-agent" and "map" not in n.node.params and n.param("map_source") == "map":
            yield Finding(
                NOTE,
                f"{n.at('map')}: names no map: the robot plans in the built-in scenario {n.param('map')!r} "
                "(name your room's map, or map_source: topic for the robot's own)",
            )


# --------------------------------------------------------------------------- ports


@dataclass(frozen=True)
class _Listener:
    where: str
    transport: str
    host: str
    port: int
    device: str

    def clashes(self, other: _Listener, one_host: bool) -> bool:
        if self.port != other.port or self.transport != other.transport:
            return False
        if self.device != other.device and not one_host:
            # apart, two devices meet only on an address they both name
            return self.host == other.host and self.host not in _ANY_HOSTS and not _loopback(self.host)
        return self.host == other.host or self.host in _ANY_HOSTS or other.host in _ANY_HOSTS


def _loopback(host: str) -> bool:
    return host.startswith("127.") or host in ("localhost", "::1", "[::1]")


def _listeners(devices: Sequence[DeviceFile], nodes: list[_Placed]) -> list[_Listener]:
    out: list[_Listener] = []
    for dev in devices:
        for i, ep in enumerate(dev.zenoh.listen):
            proto, host, port = endpoint_host(ep)
            if proto.startswith("unixsock") or not port.isdigit():
                continue
            transport = "udp" if proto in _UDP else "tcp"
            out.append(_Listener(f"{dev.at(f'zenoh.listen[{i}]')} {ep}", transport, host, int(port), dev.device))
    for n in nodes:
        params = n.params
        if not (dataclasses.is_dataclass(params) and hasattr(params, "port") and hasattr(params, "host")):
            continue
        port, host = params.port, params.host
        if isinstance(port, int) and port > 0 and isinstance(host, str):
            out.append(_Listener(f"{n.at('port')} ({host}:{port})", "tcp", host, port, n.dev.device))
    return out


def _ports(devices: Sequence[DeviceFile], nodes: list[_Placed], one_host: bool) -> Iterable[Finding]:
    listeners = _listeners(devices, nodes)
    for i, a in enumerate(listeners):
        for b in listeners[i + 1 :]:
            if a.clashes(b, one_host):
                yield Finding(
                    ERROR,
                    f"{b.where}: port {b.port} is also listened on by {a.where}: the two cannot run on one "
                    "machine (the files of a set are checked as if they may; --separate-hosts: they never do)",
                )


# --------------------------------------------------------------------------- the workspace policy


def _policies(devices: Sequence[DeviceFile]) -> Iterable[Finding]:
    from sarw_edge.security.certs import CertDir
    from sarw_edge.security.policy import device_rules
    from sarw_edge.security.profile import load_policy

    for dev in devices:
        sec = dev.security
        if sec is None or not sec.acl:
            continue
        certs = CertDir(sec.certs)
        where = dev.at("security.certs")
        if not Path(certs.policy).is_file():
            yield Finding(
                NOTE,
                f"{where}: no {certs.policy} yet: make it with sarw-edge certs and every device file of the workspace",
            )
            continue
        try:
            policy = load_policy(certs)
        except SarwError as err:
            yield Finding(ERROR, f"{where}: {err.message}")
            continue
        have = policy.devices.get(dev.device)
        if policy.workspace != dev.workspace:
            yield Finding(
                ERROR,
                f"{where}: {certs.policy} is workspace {policy.workspace!r}'s, not {dev.workspace!r}'s",
            )
        elif have is None or have.as_dict() != device_rules(dev).as_dict():
            yield Finding(
                ERROR,
                f"{where}: {certs.policy} is stale: the rules of device {dev.device!r} differ "
                "from its file (re-run sarw-edge certs with every device file, then copy the folder to every "
                "device)",
            )
