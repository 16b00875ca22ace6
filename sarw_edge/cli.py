"""The ``sarw-edge`` command.

::

    sarw-edge check FILE...              validate device files (alone and as one lab set), print their rules
    sarw-edge certs FILE...              the workspace CA, device certificates, the signed access policy
    sarw-edge up FILE [--for S]          run a device: its router and one process per node
    sarw-edge node KIND --id ID ...      run one node in the foreground
    sarw-edge status [--json]            live devices and nodes of a workspace
    sarw-edge inspect KEYEXPR [--rate]   print frames as canonical JSON, or their rate
    sarw-edge record [KEYEXPR ...] -o F  record a workspace into an MCAP file (``record info F``: summarise)
    sarw-edge replay FILE [--rate R]     publish a recording again, answering its recorded queries
    sarw-edge view [--port 8765]         a live Foxglove WebSocket server on a workspace
    sarw-edge kinds                      the node kinds this build has
    sarw-edge version
    sarw-edge sim ...                    the simulated workspace (sarw_edge.apps.study.cli)

Session commands take the zenoh examples' flags (``--mode``, ``--connect``,
``--listen``, ``--config``, ``--cfg KEY:VALUE``, ``--no-multicast-scouting``).
A user's mistake prints ``error: ...`` and exits 2 (configuration: a device
file, a parameter, a certificate, key or policy that does not fit) or 1.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import os
import sys
from collections.abc import Sequence
from typing import Any

from sarw_edge.errors import ConfigError, SarwError, SecurityError

EXIT_ERROR = 1
EXIT_CONFIG = 2


def add_zenoh_flags(p: argparse.ArgumentParser, tls: bool = True) -> None:
    g = p.add_argument_group("zenoh session")
    g.add_argument("-m", "--mode", choices=("peer", "client", "router"), help="the session mode")
    g.add_argument("-e", "--connect", action="append", metavar="ENDPOINT", help="an endpoint to connect to")
    g.add_argument("-l", "--listen", action="append", metavar="ENDPOINT", help="an endpoint to listen on")
    g.add_argument("-c", "--config", metavar="FILE", help="a zenoh JSON5 config file")
    g.add_argument(
        "--cfg", action="append", default=[], metavar="KEY:VALUE", help="a config value (JSON5), e.g. mode:'client'"
    )
    g.add_argument("--no-multicast-scouting", action="store_true", help="disable multicast scouting")
    if not tls:  # a device's own certificate comes from its file's security section
        return
    g.add_argument(
        "--tls",
        metavar="DIR",
        help="join over TLS with a certificate of DIR (made by `sarw-edge certs`): the inspection one by default",
    )
    g.add_argument("--identity", default="inspect", metavar="NAME", help="which certificate of --tls DIR")


def zenoh_settings(ns: argparse.Namespace) -> Any:
    from sarw_edge.bus.zenoh_bus import settings_from_flags

    cfg = list(ns.cfg)
    if getattr(ns, "tls", None):
        from sarw_edge.security.profile import tool_cfg

        cfg = [*tool_cfg(ns.tls, ns.identity), *cfg]
    return settings_from_flags(
        mode=ns.mode,
        connect=ns.connect,
        listen=ns.listen,
        config=ns.config,
        cfg=cfg,
        no_multicast_scouting=ns.no_multicast_scouting,
    )


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sarw-edge", description="A Zenoh edge runtime for a shared AR workspace.")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    c = sub.add_parser(
        "check", help="validate device files without starting them (each alone, then as one set); show access rules"
    )
    c.add_argument("files", nargs="+", metavar="FILE", help="device files; several: checked together as one lab set")
    c.add_argument(
        "--separate-hosts",
        action="store_true",
        help="the files run on separate machines (ports are then compared within a device only)",
    )

    ce = sub.add_parser("certs", help="make the workspace CA, a certificate per device and the signed access policy")
    ce.add_argument("files", nargs="+", metavar="FILE", help="every device file of the workspace")
    ce.add_argument("--out", metavar="DIR", help="where (default: the files' security.certs)")
    ce.add_argument("--days", type=int, default=365, help="validity of the certificates (default 365)")
    ce.add_argument("--new-ca", action="store_true", help="replace the workspace CA (revokes every certificate)")
    ce.add_argument("--new-tokens", action="store_true", help="replace the gateways' headset tokens")
    ce.add_argument(
        "--inspect", action="append", metavar="NAME", help="inspection certificate names (default: inspect)"
    )

    u = sub.add_parser("up", help="run a device: its router session and one process per node")
    u.add_argument("file")
    u.add_argument("--for", dest="duration", type=float, metavar="SECONDS", help="stop cleanly after SECONDS")
    u.add_argument("--grace", type=float, default=3.0, metavar="SECONDS", help="SIGTERM -> SIGKILL grace period")
    add_zenoh_flags(u, tls=False)

    n = sub.add_parser("node", help="run one node in the foreground")
    n.add_argument("kind")
    n.add_argument("--id", required=True, dest="node_id")
    n.add_argument("--workspace", "-w", default="default")
    n.add_argument("--device", default="dev")
    n.add_argument(
        "--params", default="{}", metavar="JSON", help="the node's parameters as a JSON object, or @FILE holding one"
    )
    n.add_argument("--seed", type=int, default=0)
    n.add_argument("--health-hz", type=float, default=1.0, help="health frames per second")
    add_zenoh_flags(n)

    s = sub.add_parser("status", help="list live devices and nodes (like `ros2 node list`)")
    s.add_argument("--json", action="store_true", help="one JSON document")
    s.add_argument(
        "--workspace", "-w", default=None, help="the workspace (default: the only live one; several: they are listed)"
    )
    s.add_argument("--wait", type=float, default=1.5, metavar="SECONDS", help="how long to gather health frames")
    add_zenoh_flags(s)

    i = sub.add_parser("inspect", help="print frames (like `ros2 topic echo`), or their rate (`hz`)")
    i.add_argument("keyexpr")
    i.add_argument("--count", "-n", type=int, default=0, help="stop after N frames (0: never)")
    i.add_argument("--rate", action="store_true", help="print the rate per key once a second")
    i.add_argument("--raw", action="store_true", help="print key, encoding and payload size, do not decode")
    i.add_argument("--for", dest="duration", type=float, metavar="SECONDS", help="stop after SECONDS")
    add_zenoh_flags(i)

    from sarw_edge.runtime.record_cli import add_record_args, add_replay_args, add_view_args

    rec = sub.add_parser("record", help="record a workspace into MCAP (`record info FILE` summarises one)")
    add_record_args(rec)
    add_zenoh_flags(rec)
    rp = sub.add_parser("replay", help="publish a recording again, with its timing, answering its recorded queries")
    add_replay_args(rp)
    add_zenoh_flags(rp)
    vw = sub.add_parser("view", help="a live Foxglove WebSocket server on a workspace")
    add_view_args(vw)
    add_zenoh_flags(vw)

    sub.add_parser("kinds", help="list the node kinds")
    sub.add_parser("version", help="print the version")
    sm = sub.add_parser("sim", help="the simulated workspace", add_help=False)
    sm.add_argument("args", nargs=argparse.REMAINDER)
    return p


def _logging(verbose: int) -> None:
    from sarw_edge.runtime.node_proc import LOG_FORMAT

    level = logging.WARNING if verbose == 0 else logging.INFO if verbose == 1 else logging.DEBUG
    logging.basicConfig(level=level, format=LOG_FORMAT, stream=sys.stderr)


def _run(ns: argparse.Namespace) -> int:
    cmd = ns.command
    if cmd == "version":
        from sarw_edge import __version__

        print(f"sarw-edge {__version__}")
        return 0
    if cmd == "kinds":
        from sarw_edge.kinds import kinds

        for k in kinds():
            print(k)
        return 0
    if cmd == "node":
        from sarw_edge.runtime.node_proc import NodeSpecArgs, run_node_process

        _logging(max(ns.verbose, 1))
        spec = NodeSpecArgs(ns.kind, ns.node_id, ns.workspace, ns.device, ns.params, ns.seed, ns.health_hz)
        from sarw_edge.runtime.inspect import client_settings

        return run_node_process(spec, client_settings(zenoh_settings(ns)))
    if cmd == "check":
        return _check(ns.files, one_host=not ns.separate_hosts)
    if cmd == "certs":
        from sarw_edge.security.issue import make_certs

        report = make_certs(ns.files, ns.out, ns.days, ns.new_ca, tuple(ns.inspect or ["inspect"]), ns.new_tokens)
        print(report.text())
        return 0
    if cmd == "up":
        from sarw_edge.runtime.device import load_device
        from sarw_edge.runtime.supervisor import Supervisor

        _logging(max(ns.verbose, 1))
        dev = load_device(ns.file)
        return Supervisor(dev, overrides=zenoh_settings(ns), grace=ns.grace, verbose=ns.verbose).run(ns.duration)
    if cmd == "status":
        from sarw_edge.runtime.inspect import status

        _logging(ns.verbose)
        return status(ns.workspace, zenoh_settings(ns), as_json=ns.json, wait=ns.wait)
    if cmd == "inspect":
        from sarw_edge.runtime.inspect import inspect

        _logging(ns.verbose)
        return inspect(ns.keyexpr, zenoh_settings(ns), count=ns.count, rate=ns.rate, raw=ns.raw, duration=ns.duration)
    if cmd in ("record", "replay", "view"):
        from sarw_edge.runtime import record_cli as rcli
        from sarw_edge.runtime.inspect import client_settings

        _logging(ns.verbose)
        settings = client_settings(zenoh_settings(ns))
        if cmd == "record":
            return rcli.record(ns, settings)
        if cmd == "replay":
            return rcli.replay(ns, settings)
        return rcli.view(ns, settings)
    raise AssertionError(cmd)


def _check(files: list[str], *, one_host: bool) -> int:
    from sarw_edge.runtime.device import load_device
    from sarw_edge.runtime.device_set import ERROR, check_set
    from sarw_edge.security.policy import describe, device_rules

    devices = [load_device(f) for f in files]
    for dev in devices:
        print(dev.summary())
        if dev.role is not None:
            print(describe(device_rules(dev)))
    findings = check_set(devices, one_host=one_host)
    for f in findings:
        print(f, file=sys.stderr if f.level == ERROR else sys.stdout)
    return EXIT_CONFIG if any(f.level == ERROR for f in findings) else 0


def _sim(argv: list[str]) -> int:
    try:
        mod = importlib.import_module("sarw_edge.apps.study.cli")
    except ModuleNotFoundError as err:
        if err.name in ("sarw_edge.apps", "sarw_edge.apps.study", "sarw_edge.apps.study.cli"):
            print("error: the simulator (sarw_edge.apps.study.cli) is not part of this build", file=sys.stderr)
            return EXIT_ERROR
        raise
    main_fn = getattr(mod, "main", None)
    if main_fn is None:
        print("error: sarw_edge.apps.study.cli has no main(argv)", file=sys.stderr)
        return EXIT_ERROR
    return int(main_fn(argv) or 0)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    # `sim` forwards everything after it untouched (its own --help included)
    head = [a for a in args if not a.startswith("-")][:1]
    if head == ["sim"]:
        return _sim(args[args.index("sim") + 1 :])
    rest = args[args.index(head[0]) + 1 :] if head else []
    if head == ["record"] and rest[:1] == ["info"]:
        from sarw_edge.runtime.record_cli import info_main

        return info_main(rest[1:])
    parser = _parser()
    ns = parser.parse_args(args)
    if ns.command is None:
        parser.print_help()
        return EXIT_CONFIG
    try:
        return _run(ns)
    except (ConfigError, SecurityError) as err:  # a file to fix: it would fail the same way again
        print(f"error: {err}", file=sys.stderr)
        return EXIT_CONFIG
    except SarwError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        return 0
    except BrokenPipeError:
        # `sarw-edge inspect ... | head`: the reader left; say nothing more
        with contextlib.suppress(OSError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
