"""One node in the foreground: ``sarw-edge node KIND --id ID ...``.

The process driver (docs/architecture.md, the two drivers): a wall clock, a Zenoh bus, the node's inbox
and ticks served by :func:`sarw_edge.node.process.run_node` until SIGINT or
SIGTERM, or until the node sets ``finished = True`` (its way of saying its work
is done: the process then exits 0). Exit codes: 0 stopped or finished, 1 the
node crashed or the bus failed, 2 a configuration mistake (kind, params).
"""

from __future__ import annotations

import json
import logging
import os
import signal
import sys
import threading
import traceback
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

from sarw_edge.errors import BusError, ConfigError, FatalError, SarwError
from sarw_edge.kinds import node_class
from sarw_edge.node.base import Node, NodeContext
from sarw_edge.node.clock import WallClock
from sarw_edge.node.params import parse_params
from sarw_edge.node.process import run_node
from sarw_edge.protocol import keys

EXIT_OK = 0
EXIT_CRASH = 1
EXIT_CONFIG = 2

LOG_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


@dataclass(frozen=True)
class NodeSpecArgs:
    """What ``sarw-edge node`` needs besides the zenoh settings."""

    kind: str
    node_id: str
    workspace: str = "default"
    device_id: str = "dev"
    params: Any = None  # a mapping, or JSON text
    seed: int = 0
    health_hz: float = 1.0


def load_params(cls: type[Node[Any]], params: Any, where: str) -> Any:
    """Parse ``params`` (a mapping, JSON text, ``@FILE`` naming a file of JSON
    text, or ``None``) strictly into ``cls.Params``."""
    if isinstance(params, str) and params.startswith("@"):
        try:
            params = Path(params[1:]).read_text()
        except OSError as err:
            raise ConfigError(f"{where}: cannot read {params[1:]!r}: {err.strerror}", field=where) from None
        except ValueError as err:  # a NUL in the path, a file that is no text
            raise ConfigError(f"{where}: cannot read {params[1:]!r}: {err}", field=where) from None
    if isinstance(params, str):
        try:
            params = json.loads(params) if params.strip() else {}
        except ValueError as err:
            raise ConfigError(f"{where}: not JSON: {err}", field=where) from None
    return parse_params(cls.Params, params or {}, where)


def build_node(args: NodeSpecArgs, bus: Any) -> Node[Any]:
    """Make the node of ``args`` on ``bus`` with a wall clock."""
    keys.check_id(args.workspace, "workspace")
    keys.check_id(args.device_id, "device")
    keys.check_id(args.node_id, "id")
    cls = node_class(args.kind)
    params = load_params(cls, args.params, f"{args.node_id}.params")
    ctx = NodeContext(
        workspace=args.workspace,
        device_id=args.device_id,
        node_id=args.node_id,
        kind=cls.KIND,
        bus=bus,
        clock=WallClock(),
        seed=args.seed,
        log=logging.getLogger(f"sarw_edge.{args.device_id}.{args.node_id}"),
        health_hz=args.health_hz,
    )
    return cls(ctx, params)


#: set by ``sarw-edge up`` in its children: a node whose supervisor vanished stops
ENV_SUPERVISOR = "SARW_SUPERVISOR_PID"


def _watch(node: Node[Any], stop: threading.Event) -> None:
    """Stop when the node sets ``finished``, or when the supervisor that
    started this process is gone (it was killed: no one else would stop us)."""
    parent = os.environ.get(ENV_SUPERVISOR, "")
    log = logging.getLogger("sarw_edge.node")
    while not stop.wait(0.05):
        if getattr(node, "finished", False):
            stop.set()
        elif parent.isdigit() and os.getppid() != int(parent):
            log.warning("supervisor %s is gone: stopping", parent)
            stop.set()


def run_node_process(args: NodeSpecArgs, settings: Any) -> int:
    """Run one node until a signal or until it finishes; return the exit code."""
    from sarw_edge.bus.zenoh_bus import open_bus

    log = logging.getLogger("sarw_edge.node")
    try:
        for value, what in ((args.workspace, "--workspace"), (args.device_id, "--device"), (args.node_id, "--id")):
            try:
                keys.check_id(value, what)
            except SarwError as err:
                raise ConfigError(err.message, field=what) from None
        cls = node_class(args.kind)
        load_params(cls, args.params, f"{args.node_id}.params")  # fail before opening a session
        if args.health_hz <= 0:
            raise ConfigError(f"--health-hz: expected a number > 0, got {args.health_hz}", field="health_hz")
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_CONFIG
    stop = threading.Event()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        bus = open_bus(args.workspace, settings)
    except SarwError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_CONFIG if isinstance(err, ConfigError) else EXIT_CRASH
    try:
        node = build_node(args, bus)
        watcher = threading.Thread(target=_watch, args=(node, stop), daemon=True)
        watcher.start()
        log.info("%s %s/%s incarnation %s running", args.kind, args.device_id, args.node_id, node.ctx.incarnation)
        run_node(node, stop, freeze_gc=True)
        code = EXIT_OK
        if getattr(node, "finished", False):
            log.info("%s/%s finished", args.device_id, args.node_id)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        code = EXIT_CONFIG
    except BusError as err:
        print(f"error: {err}", file=sys.stderr)
        code = EXIT_CRASH
    except FatalError as err:
        print(f"error: node {args.node_id} ({args.kind}) stopped, its state cannot be trusted: {err}", file=sys.stderr)
        code = EXIT_CRASH
    except Exception as err:
        traceback.print_exc()
        print(f"error: node {args.node_id} ({args.kind}) crashed: {type(err).__name__}: {err}", file=sys.stderr)
        code = EXIT_CRASH
    finally:
        stop.set()
        bus.close()
        for s, h in old.items():
            signal.signal(s, h)
    return code
