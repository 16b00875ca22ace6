"""``sarw-edge status`` and ``sarw-edge inspect``: what lives and what flows.

``status`` joins the liveliness tokens ``sarw/<ws>/live/<device>/<node>/<incarnation>``
with the latest :class:`~sarw_edge.protocol.frames.NodeHealth` of each node
(``ros2 node list`` with more to say). ``inspect`` prints every frame on a key
expression as canonical JSON, one a line (``ros2 topic echo``), or the rate
per key once a second (``ros2 topic hz``). A bad frame is an ``error:`` line
on stderr, never a traceback.

Without ``--connect`` or ``--config`` both join the default device endpoint
``tcp/127.0.0.1:7447`` as a client.

On the loopback of a device with access rules, the router lets through what
the device's rules let it see (its own nodes, and of other devices what it
receives) and says which that is (:class:`DeviceView`, the router's admin
space entry). ``status`` then asks that device's supervisor for its report,
marks the health of a node it cannot see as unknown (``null``), never as
missing, and names under ``not_visible`` what it cannot see; ``inspect``
says on stderr when its key expression reaches beyond it. The inspection
certificate (``--tls``) sees the whole workspace from any host.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from types import FrameType
from typing import Any

from sarw_edge.bus.base import ReplyHandler
from sarw_edge.bus.zenoh_bus import ZenohBus, ZenohSettings, open_bus
from sarw_edge.errors import ProtocolError
from sarw_edge.protocol import keys
from sarw_edge.protocol.codec import to_json
from sarw_edge.protocol.frames import DeviceReport, Frame, NodeHealth
from sarw_edge.protocol.sample import decode_sample

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: what ``status`` and ``inspect`` say of what a device's loopback cannot see, and where to see it
NOT_VISIBLE = "not visible from this device's rules"
USE_TLS = "use --tls with the inspection certificate"


def client_settings(settings: ZenohSettings | None) -> ZenohSettings:
    """``settings`` with the defaults of a tool: client mode, the default endpoint."""
    s = settings or ZenohSettings()
    if s.config_file is None:
        if s.connect is None:
            s = replace(s, connect=(DEFAULT_ENDPOINT,))
        if s.mode is None:
            s = replace(s, mode="client")
    return s


@dataclass(frozen=True)
class DeviceView:
    """What the router of a device with access rules lets a process on its
    loopback see (:func:`sarw_edge.security.profile.device_view`): ``sees``
    the keys whose puts reach it, ``watches`` the liveliness tokens,
    ``asks`` the keys it may query; ``devices`` every device of the policy."""

    workspace: str
    device: str
    role: str
    relay: bool
    devices: tuple[str, ...]
    sees: tuple[str, ...]
    watches: tuple[str, ...]
    asks: tuple[str, ...]

    @staticmethod
    def from_dict(data: Any) -> DeviceView | None:
        """The view of a router's metadata entry; None when it is no view."""
        if not isinstance(data, dict):
            return None
        try:
            lists = {k: tuple(str(x) for x in data[k]) for k in ("devices", "sees", "watches", "asks")}
            return DeviceView(
                str(data["workspace"]), str(data["device"]), str(data["role"]), data["relay"] is True, **lists
            )
        except (KeyError, TypeError):
            return None

    def sees_key(self, key: str) -> bool:
        return any(keys.includes(k, key) for k in self.sees)

    def health_visible(self, device: str, node: str) -> bool:
        return self.sees_key(keys.key(self.workspace, "health", device_id=device, node_id=node))

    def nodes_visible(self, device: str) -> bool:
        live = keys.pattern(self.workspace, "live", device_id=device)
        return device == self.device or any(keys.includes(k, live) for k in self.watches)

    def report_visible(self, device: str) -> bool:
        report = keys.key(self.workspace, "device.report", device_id=device)
        return any(keys.includes(k, report) for k in self.asks)


def router_view(bus: ZenohBus, timeout: float = 1.0) -> DeviceView | None:
    """The view of the router this session joined, when it is a device's
    with access rules and the session came over its loopback (the only place
    its rules let the question in); None elsewhere."""
    from sarw_edge.security.profile import ADMIN_ROUTER, VIEW_KEY

    try:
        replies = list(bus.session.get(ADMIN_ROUTER, timeout=timeout))
    except Exception:  # zenoh's errors have no common base; no view is the answer
        return None
    for r in replies:
        if r.ok is None:
            continue
        try:
            meta = json.loads(r.ok.payload.to_bytes())
        except ValueError:
            continue
        got = meta.get("metadata") if isinstance(meta, dict) else None
        view = DeviceView.from_dict(got.get(VIEW_KEY) if isinstance(got, dict) else None)
        if view is not None:
            return view
    return None


@dataclass
class LiveNode:
    device: str
    node: str
    incarnation: str
    health: NodeHealth | None = None
    #: whether its health frames may reach the router the tool joined
    visible: bool = True

    def as_dict(self) -> dict[str, Any]:
        h = self.health
        return {
            "device": self.device,
            "node": self.node,
            "incarnation": self.incarnation,
            "kind": h.kind if h else None,
            "state": h.state if h else None,
            "uptime_s": round(h.uptime_s, 3) if h else None,
            "rejected": dict(h.rejected) if h else {},
            "errors": dict(h.errors) if h else {},
            "last_error": h.last_error if h else "",
            "counters": dict(h.counters) if h else {},
            # unknown (None) where the device's rules keep its health away
            "health": True if h is not None else (False if self.visible else None),
        }


def gather(bus: ZenohBus, workspace: str, wait: float, view: DeviceView | None = None) -> list[LiveNode]:
    """The live nodes of ``workspace``, with health frames gathered for up to
    ``wait`` seconds (less once every live node has reported, or with a
    ``view``, every node whose health it sees); ``visible`` set by the view."""
    latest: dict[tuple[str, str], NodeHealth] = {}

    def on_health(_key: str, h: NodeHealth) -> None:
        latest[(h.device_id, h.node_id)] = h

    sub = bus.subscribe(keys.pattern(workspace, "health"), on_health, NodeHealth)
    try:
        live: list[LiveNode] = []
        for tok in bus.live_tokens(keys.pattern(workspace, "live"), timeout=min(2.0, max(wait, 0.5))):
            try:
                p = keys.parse(tok)
            except ProtocolError:
                continue
            dev, node = p.ids["device_id"], p.ids["node_id"]
            visible = view is None or view.health_visible(dev, node)
            live.append(LiveNode(dev, node, p.ids["incarnation"], visible=visible))
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            bus.inbox.drain(timeout=0.05)
            if live and all(
                (h := latest.get((n.device, n.node))) is not None and h.incarnation == n.incarnation
                for n in live
                if n.visible
            ):
                break
        bus.inbox.drain()
    finally:
        sub.undeclare()
    for n in live:
        h = latest.get((n.device, n.node))
        if h is not None and h.incarnation == n.incarnation:
            n.health = h
    return sorted(live, key=lambda n: (n.device, n.node, n.incarnation))


def reports(
    bus: ZenohBus, workspace: str, timeout: float = 2.0, devices: Sequence[str] = (), view: DeviceView | None = None
) -> list[DeviceReport]:
    """Every device supervisor's report of its nodes (their incarnations,
    counts that outlived restarts, crash loops), sorted by device. Each of
    ``devices`` whose report the query on every device's did not bring is
    asked by name (a relay passes on a query for one device's report, which
    that device answers, not one for every device's); with a ``view``, only
    the devices it may ask are asked, by name."""
    got: dict[str, DeviceReport] = {}

    def keep(replies: Sequence[tuple[str, Frame]]) -> None:
        for _k, f in replies:
            if isinstance(f, DeviceReport):
                got.setdefault(f.device_id, f)

    if view is None:
        keep(bus.query(keys.pattern(workspace, "device.report"), timeout=timeout))
        ask = [d for d in dict.fromkeys(devices) if d not in got]
    else:
        ask = [d for d in dict.fromkeys([*view.devices, *devices]) if view.report_visible(d)]
    pending = set(ask)

    def done(device: str) -> ReplyHandler:
        def on_reply(replies: list[tuple[str, Frame]]) -> None:
            keep(replies)
            pending.discard(device)

        return on_reply

    for d in ask:  # at once, each to its own device
        bus.request(keys.key(workspace, "device.report", device_id=d), None, done(d), timeout=timeout)
    deadline = time.monotonic() + timeout + 0.5
    while pending and time.monotonic() < deadline:
        bus.inbox.drain(timeout=0.05)
    return [got[d] for d in sorted(got)]


def not_visible(view: DeviceView, nodes: Sequence[LiveNode], devices: Sequence[str]) -> dict[str, Any]:
    """What the loopback of ``view``'s device cannot see of the workspace:
    the devices whose nodes, the live nodes whose health, the devices whose
    supervisor's report its rules keep away."""
    every = sorted({*view.devices, *devices})
    return {
        "note": f"{NOT_VISIBLE}: {USE_TLS}",
        "nodes": [d for d in every if not view.nodes_visible(d)],
        "health": [f"{n.device}/{n.node}" for n in nodes if not n.visible],
        "supervised": [d for d in every if not view.report_visible(d)],
    }


def _table(rows: Sequence[tuple[str, ...]]) -> None:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())


def _counts(d: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(d.items())) or "-"


def _print_history(devs: list[DeviceReport]) -> None:
    """Per node across its restarts: state, restarts, totals, then each incarnation."""
    print("\nsupervised (counts outlive restarts; totals over every incarnation):")
    for dev in devs:
        for n in dev.nodes:
            state = n.state
            if n.state == "crash-looping":
                state += f" ({n.quick_exits} quick exits in a row; last error: {n.last_error or '?'})"
            elif n.state == "config-error":
                state += f" (stopped, not restarted: exit code 2; last error: {n.last_error or '?'})"
            elif n.state == "restarting":
                state += f" (in {n.restart_in_s:.1f} s)"
            print(
                f"  {dev.device_id}/{n.node_id} ({n.kind}): {state}; restarts {n.restarts}; "
                f"rejected {sum(n.rejected.values())}, errors {sum(n.errors.values())}"
            )
            if len(n.incarnations) > 1 or n.errors or n.rejected:
                rows = [("    INCARNATION", "PID", "UPTIME", "ENDED", "REJECTED", "ERRORS", "LAST ERROR")]
                for i in n.incarnations:
                    rows.append(
                        (
                            f"    {i.incarnation}",
                            str(i.pid or "-"),
                            f"{i.uptime_s:.0f}s",
                            i.exit or "running",
                            _counts(i.rejected),
                            _counts(i.errors),
                            i.last_error[:100] or "-",
                        )
                    )
                _table(rows)


def live_workspaces(bus: ZenohBus, wait: float) -> dict[str, list[tuple[str, str]]]:
    """Every workspace with a live node: workspace -> its (device, node)s."""
    out: dict[str, list[tuple[str, str]]] = {}
    for tok in bus.live_tokens(f"{keys.ROOT}/*/live/**", timeout=min(2.0, max(wait, 0.5))):
        try:
            p = keys.parse(tok)
        except ProtocolError:
            continue
        if p.stream == "live":
            out.setdefault(p.workspace, []).append((p.ids["device_id"], p.ids["node_id"]))
    return dict(sorted(out.items()))


def status(workspace: str | None, settings: ZenohSettings | None, as_json: bool = False, wait: float = 1.5) -> int:
    """The live devices and nodes of ``workspace``; without one, of the only
    live workspace, or the list of those live (and how to pick one)."""
    if workspace is not None:
        keys.check_id(workspace, "workspace")
    s = client_settings(settings)
    bus = open_bus(workspace or "status", s)
    try:
        view = router_view(bus)
        if view is not None and workspace is None:
            workspace = view.workspace  # a device's rules admit its own workspace only
        elif view is not None and view.workspace != workspace:
            view = None
        seen: dict[str, list[tuple[str, str]]] = {}
        if workspace is None:
            seen = live_workspaces(bus, wait)
            if len(seen) == 1:
                workspace = next(iter(seen))
        nodes = gather(bus, workspace, wait, view) if workspace is not None else []
        timeout = min(2.0, max(wait, 0.5))
        live_devices = sorted({n.device for n in nodes})
        devs = reports(bus, workspace, timeout, live_devices, view) if workspace is not None else []
    finally:
        bus.close()
    if workspace is None:
        return _workspaces(seen, s, as_json)
    devices = sorted({*live_devices, *(d.device_id for d in devs)})
    hidden = not_visible(view, nodes, devices) if view is not None else None
    if as_json:
        doc: dict[str, Any] = {
            "workspace": workspace,
            "devices": devices,
            "nodes": [n.as_dict() for n in nodes],
            "supervised": [json.loads(to_json(d)) for d in devs],
        }
        if view is not None:
            doc["seen_from"] = {"device": view.device, "role": view.role, "relay": view.relay}
            doc["not_visible"] = hidden
        print(json.dumps(doc, sort_keys=True))
        return 0
    print(f"workspace {workspace}: {len(devices)} device(s), {len(nodes)} node(s)")
    if nodes:
        rows = [("DEVICE", "NODE", "KIND", "INCARNATION", "STATE", "UPTIME", "REJECTED", "ERRORS")]
        for n in nodes:
            d = n.as_dict()
            rej = sum(d["rejected"].values())
            err = sum(d["errors"].values())
            up = f"{d['uptime_s']:.0f}s" if d["uptime_s"] is not None else "-"
            state = d["state"] or ("?" if n.visible else "not visible")
            rows.append((n.device, n.node, d["kind"] or "?", n.incarnation, state, up, str(rej), str(err)))
        _table(rows)
    if devs:
        _print_history(devs)
    if view is not None and hidden is not None:
        _print_hidden(view, hidden)
    return 0


def _print_hidden(view: DeviceView, hidden: dict[str, Any]) -> None:
    """What the device's loopback cannot see, under the tables."""
    what = [
        ("the nodes of", hidden["nodes"]),
        ("the health of", hidden["health"]),
        ("the supervisor's report of", hidden["supervised"]),
    ]
    lines = [f"  {label} {', '.join(names)}" for label, names in what if names]
    if lines:
        print(f"\n{NOT_VISIBLE} (device {view.device}, role {view.role}, whose loopback this is; {USE_TLS}):")
        print("\n".join(lines))


def _workspaces(seen: dict[str, list[tuple[str, str]]], s: ZenohSettings, as_json: bool) -> int:
    """No workspace named and not exactly one live: say which are, and how to pick."""
    rows = [{"workspace": ws, "devices": len({d for d, _ in nodes}), "nodes": len(nodes)} for ws, nodes in seen.items()]
    if as_json:
        print(json.dumps({"workspace": None, "workspaces": rows}, sort_keys=True))
        return 0
    where = ", ".join(s.connect or ()) or (s.config_file or "the configured endpoints")
    if not rows:
        print(f"no live workspace seen via {where}: start a device (sarw-edge up FILE) or name one with -w WORKSPACE")
        return 0
    print(f"{len(rows)} live workspaces via {where}; pick one with -w WORKSPACE:")
    for r in rows:
        print(f"  {r['workspace']}: {r['devices']} device(s), {r['nodes']} node(s)")
    return 0


def _note_unseen(view: DeviceView, keyexpr: str) -> None:
    """Say on stderr when ``keyexpr`` reaches beyond what the device's router sees."""
    try:
        if any(keys.includes(k, keyexpr) for k in view.sees):
            return
        part = [k for k in view.sees if keys.intersects(k, keyexpr)]
    except Exception:  # a key expression the router refuses: the session says why
        return
    where = f"device {view.device}'s loopback (role {view.role})"
    if not part:
        print(f"note: nothing of {keyexpr} reaches {where}: {NOT_VISIBLE}; {USE_TLS}", file=sys.stderr, flush=True)
        return
    shown = ", ".join(part[:8]) + (f" and {len(part) - 8} more" if len(part) > 8 else "")
    print(
        f"note: of {keyexpr}, only {shown} reach {where}; the rest is {NOT_VISIBLE}; {USE_TLS}",
        file=sys.stderr,
        flush=True,
    )


class _Stopper:
    def __init__(self) -> None:
        self.event = threading.Event()
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _Stopper:
        def on_signal(_s: int, _f: FrameType | None) -> None:
            self.event.set()

        self._old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc: object) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


def inspect(
    keyexpr: str,
    settings: ZenohSettings | None,
    count: int = 0,
    rate: bool = False,
    raw: bool = False,
    duration: float | None = None,
) -> int:
    """Print the frames on ``keyexpr`` until ``count`` frames, ``duration``
    seconds, or a signal."""
    seen = 0
    window: dict[str, int] = {}

    def out(line: str) -> None:
        print(line, flush=True)

    def on_sample(key: str, data: bytes, enc: str | None) -> None:
        nonlocal seen
        if count and seen >= count:
            return
        if rate:
            window[key] = window.get(key, 0) + 1
        elif raw:
            out(f"{key} {enc or '-'} {len(data)} bytes")
        else:
            try:
                frame: Frame = decode_sample(key, data)
            except ProtocolError as err:  # a bad frame is reported, not counted
                print(f"error: {key}: [{err.cause}] {err}", file=sys.stderr, flush=True)
                return
            out(to_json(frame))
        seen += 1

    bus = open_bus("inspect", client_settings(settings))
    try:
        view = router_view(bus)
        if view is not None:
            _note_unseen(view, keyexpr)
        with _Stopper() as stop:
            bus.subscribe_raw(keyexpr, on_sample)
            start = last = time.monotonic()
            while not stop.event.is_set():
                bus.inbox.drain(timeout=0.05)
                now = time.monotonic()
                if rate and now - last >= 1.0:
                    span = now - last
                    # a stamp line between blocks: each second's rates stand apart
                    out(f"--- {time.strftime('%H:%M:%S')} ({span:.2f} s, {len(window)} key(s))")
                    for k in sorted(window):
                        out(f"{k}: {window[k] / span:.1f} Hz ({window[k]} in {span:.2f} s)")
                    window.clear()
                    last = now
                if count and seen >= count:
                    break
                if duration is not None and now - start >= duration:
                    break
    except BrokenPipeError:
        pass
    finally:
        bus.close()
    return 0
