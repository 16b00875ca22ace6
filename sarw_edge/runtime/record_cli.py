"""``sarw-edge record``, ``record info``, ``replay`` and ``view``.

::

    sarw-edge record [-o FILE] [-w WS] [KEYEXPR ...] [--compression zstd|lz4|none]
                     [--split-size MB] [--split-time S] [--no-derived] [--for S]
    sarw-edge record info FILE [FILE ...] [--json]
    sarw-edge replay FILE [FILE ...] [--rate R | --fast] [--loop] [--keys KEYEXPR]
                     [--exclude KEYEXPR] [--workspace WS] [--for S]
    sarw-edge view [-w WS] [--host H] [--port P]

``record`` and ``view`` run their node kind alone (``record``, ``view``) on
a Zenoh session, as ``sarw-edge node`` would, until Ctrl-C (or ``--for``).
A damaged recording prints what was readable, then ``error: FILE: offset N:
...``, exit 1.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import signal
import sys
import threading
import time
from dataclasses import asdict, replace
from types import FrameType
from typing import Any

from sarw_edge.errors import ConfigError, RecordingError

EXIT_ERROR = 1


def add_record_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("keyexprs", nargs="*", metavar="KEYEXPR", help="key expressions to record (default: sarw/WS/**)")
    p.add_argument("-o", "--output", help="the MCAP file (default: sarw_WS_YYYYmmdd_HHMMSS.mcap)")
    p.add_argument("--workspace", "-w", default="default")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    p.add_argument("--chunk-kb", type=int, default=1024, help="chunk size before compression (KiB)")
    p.add_argument("--split-size", type=float, default=0.0, metavar="MB", help="start a new file past MB megabytes")
    p.add_argument("--split-time", type=float, default=0.0, metavar="S", help="start a new file every S seconds")
    p.add_argument("--no-derived", action="store_true", help="only the frames: no Foxglove channels")
    p.add_argument("--for", dest="duration", type=float, metavar="SECONDS", help="stop after SECONDS")
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")


def add_replay_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="+", metavar="FILE", help="recordings (split files in order)")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (2: twice as fast)")
    p.add_argument("--fast", action="store_true", help="as fast as possible (--rate 0)")
    p.add_argument("--loop", action="store_true", help="start over at the end")
    p.add_argument("--keys", action="append", default=[], metavar="KEYEXPR", help="send only these (repeatable)")
    p.add_argument("--exclude", action="append", default=[], metavar="KEYEXPR", help="do not send these (repeatable)")
    p.add_argument("--presence", action="store_true", help="also the recorded node presence frames")
    p.add_argument("--workspace", "-w", default=None, help="replay into this workspace (keys renamed)")
    p.add_argument("--for", dest="duration", type=float, metavar="SECONDS", help="stop after SECONDS")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_view_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workspace", "-w", default="default")
    p.add_argument("--host", default="127.0.0.1", help="the address to listen on (default: loopback only)")
    p.add_argument("--port", type=int, default=8765)
    p.add_argument("--cloud-max-points", type=int, default=20000, help="thin augmented clouds (0: all points)")
    p.add_argument("--for", dest="duration", type=float, metavar="SECONDS", help="stop after SECONDS")


def _run_node(kind: str, node_id: str, ns: argparse.Namespace, params: dict[str, Any], settings: Any) -> Any:
    """Run one node of ``kind`` in the foreground until a signal, ``--for``
    or the node finishing; returns the node (closed)."""
    from sarw_edge.bus.zenoh_bus import open_bus
    from sarw_edge.node.process import run_node
    from sarw_edge.runtime.node_proc import NodeSpecArgs, build_node

    stop = threading.Event()

    def on_signal(_s: int, _f: FrameType | None) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    bus = open_bus(ns.workspace, settings)
    try:
        node = build_node(NodeSpecArgs(kind, node_id, ns.workspace, "cli", params), bus)

        def watch() -> None:
            end = time.monotonic() + ns.duration if ns.duration else float("inf")
            while not stop.wait(0.05):
                if getattr(node, "finished", False) or time.monotonic() >= end:
                    stop.set()

        threading.Thread(target=watch, daemon=True).start()
        run_node(node, stop, freeze_gc=True)
        return node
    finally:
        bus.close()
        for s, h in old.items():
            signal.signal(s, h)


def record(ns: argparse.Namespace, settings: Any) -> int:
    ws = ns.workspace
    out = ns.output or f"sarw_{ws}_{time.strftime('%Y%m%d_%H%M%S')}.mcap"
    params = {
        "output": out,
        "keys": list(ns.keyexprs),
        "compression": ns.compression,
        "chunk_kb": ns.chunk_kb,
        "split_mb": ns.split_size,
        "split_s": ns.split_time,
        "derived": not ns.no_derived,
        "progress": not ns.no_progress and sys.stderr.isatty(),
    }
    node = _run_node("record", "record", ns, params, settings)
    st = node.recorder.sink.stats
    files = ", ".join(str(p) for p in node.recorder.sink.paths) or out
    causes = ", ".join(f"{c} {n}" for c, n in sorted(st.unwritten.items()))
    print(
        f"recorded {st.frames} frames ({st.payload_bytes / 1e6:.1f} MB), {st.answers} query answers, "
        f"{st.derived} derived messages into {files} ({st.bytes_written / 1e6:.1f} MB); "
        f"{st.unwritten_total} frames received and not written" + (f" ({causes})" if causes else ""),
        file=sys.stderr,
    )
    if node.failed is not None:
        print(f"error: recording stopped: {node.failed}", file=sys.stderr)
        return EXIT_ERROR
    return 0


def info(files: list[str], as_json: bool) -> int:
    from sarw_edge.recording.reader import Recording, format_info

    code = 0
    docs = []
    for f in files:
        rec = Recording(f)
        inf = rec.info()
        if as_json:
            doc = {
                "file": str(inf.path),
                "size": inf.size,
                "clean": inf.clean,
                "duration_s": inf.duration_s,
                "messages": inf.messages,
                "chunks": inf.chunks,
                "compression": sorted(inf.compression),
                "metadata": inf.metadata,
                "channels": [asdict(c) for c in inf.channels.values()],
                "damage": [{"offset": d.offset, "what": d.what} for d in inf.damage],
                # frames received and not written, per cause (null: the file was not finished)
                "unwritten": inf.unwritten,
            }
            docs.append(doc)
        else:
            print(format_info(inf))
        for d in inf.damage:
            print(f"error: {inf.path}: offset {d.offset}: {d.what}", file=sys.stderr)
            code = EXIT_ERROR
    if as_json:
        print(json.dumps(docs if len(docs) > 1 else docs[0], sort_keys=True))
    return code


def blocking_publications(settings: Any, workspace: str) -> Any:
    """``settings`` with the replay's publications on ``workspace`` under
    Zenoh's ``block`` congestion control (``qos/publication``): a link that
    cannot take a frame now delays the replay, where the default (``drop``)
    would lose the frame. It replaces a config file's ``qos/publication``; a
    ``--cfg qos/publication:...`` wins over it."""
    from sarw_edge.protocol import keys

    rule = {"key_exprs": [keys.workspace_pattern(workspace)], "config": {"congestion_control": "block"}}
    return replace(settings, cfg=(f"qos/publication:{json.dumps([rule])}", *settings.cfg))


def replay(ns: argparse.Namespace, settings: Any) -> int:
    from sarw_edge.bus.zenoh_bus import open_bus
    from sarw_edge.recording.replay import Player, ReplayOptions, play_live

    opts = ReplayOptions(
        rate=0.0 if ns.fast else ns.rate,
        loop=ns.loop,
        keys=tuple(ns.keys),
        exclude=tuple(ns.exclude),
        presence=ns.presence,
        workspace=ns.workspace or "",
    )
    player = Player(ns.files, opts)
    stop = threading.Event()

    def on_signal(_s: int, _f: FrameType | None) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    if ns.duration:
        timer = threading.Timer(ns.duration, stop.set)
        timer.daemon = True
        timer.start()
    ws = player.target_workspace or "replay"
    bus = open_bus(ws, blocking_publications(settings, ws))
    show = None if ns.no_progress or not sys.stderr.isatty() else _stderr
    try:
        stats = play_live(bus, player, stop, show)
    finally:
        bus.close()
        for s, h in old.items():
            signal.signal(s, h)
    skipped = sum(stats.skipped.values())
    causes = ", ".join(f"{c} {n}" for c, n in sorted(stats.skipped.items()))
    print(
        f"replayed {stats.sent} frames of {player.frames} in {player.duration_s:.1f} s recorded"
        + (f", {stats.loops} loop(s)" if stats.loops else "")
        + f"; answered {stats.answered} queries; skipped {skipped} invalid"
        + (f" ({causes})" if causes else ""),
        file=sys.stderr,
    )
    if stats.lateness_s:
        late = sorted(stats.lateness_s)
        p50, p99 = late[len(late) // 2], late[int(0.99 * (len(late) - 1))]
        print(
            f"timing: frames sent {p50 * 1e3:.1f} ms (median), {p99 * 1e3:.1f} ms (p99) after their schedule",
            file=sys.stderr,
        )
    for path, d in stats.damage:
        print(f"error: {path}: offset {d.offset}: {d.what}", file=sys.stderr)
    return EXIT_ERROR if stats.damage else 0


def view(ns: argparse.Namespace, settings: Any) -> int:
    params = {"host": ns.host, "port": ns.port, "cloud_max_points": ns.cloud_max_points}
    print(f"Foxglove: open ws://{ns.host}:{ns.port} (Ctrl-C stops)", file=sys.stderr, flush=True)
    _run_node("view", "view", ns, params, settings)
    return 0


def _stderr(text: str) -> None:
    sys.stderr.write(text)
    sys.stderr.flush()


def info_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="sarw-edge record info", description="summarise recordings")
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument("--json", action="store_true", help="one JSON document")
    ns = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    try:
        return info(ns.files, ns.json)
    except (RecordingError, ConfigError) as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_ERROR
    except BrokenPipeError:
        with contextlib.suppress(OSError):
            sys.stdout.close()
        return 0
