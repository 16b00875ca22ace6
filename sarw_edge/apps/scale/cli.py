"""``sarw-edge sim scale ...``: the scale harness.

::

    sarw-edge sim scale run --humans 4 --robots 4 --holograms 50 [--live] [--seconds 10] [--json]
    sarw-edge sim scale run --profile coordinator --holograms 1000 --robots 8 --live
    sarw-edge sim scale sweep --out runs/scale --doc docs/scale.md [--bench] [--only humans,robots] [--modes lockstep,live]
                              [--baseline-tree DIR]                 before/after curves against that checkout
    sarw-edge sim scale doc --from runs/scale --doc docs/scale.md      redraw the note from saved results
    sarw-edge sim scale bench --from runs/scale                        scale_* benchmark lines

Errors print ``error: ...`` and exit 2 (a user's mistake) or 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from sarw_edge.errors import ConfigError, SarwError

if TYPE_CHECKING:
    from sarw_edge.apps.scale.report import Sweep


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="sarw-edge sim scale", description="the scale harness and its cost curves")
    sub = ap.add_subparsers(dest="command")
    rn = sub.add_parser("run", help="run one configuration and print its figures")
    rn.add_argument("--humans", type=int, default=2)
    rn.add_argument("--robots", type=int, default=2)
    rn.add_argument("--holograms", type=int, default=20)
    rn.add_argument("--profile", choices=["full", "coordinator"], default="full")
    rn.add_argument("--seconds", type=float, default=10.0, help="measured time (simulated, or wall-clock with --live)")
    rn.add_argument("--warmup", type=float, default=3.0)
    rn.add_argument("--workers", type=int, default=0, help="VPT workers (0: one per core)")
    rn.add_argument("--seed", type=int, default=0)
    rn.add_argument("--live", action="store_true", help="real processes over zenoh (default: lockstep)")
    rn.add_argument(
        "--out", type=Path, default=Path("runs/scale/work"), help="folder for the scenario and device files"
    )
    rn.add_argument("--json", action="store_true", help="the figures as one JSON object")
    sw = sub.add_parser("sweep", help="run the sweeps and write the note")
    sw.add_argument("--out", type=Path, default=Path("runs/scale"))
    sw.add_argument("--doc", type=Path, default=Path("docs/scale.md"))
    sw.add_argument(
        "--only", default="", help="comma-separated sweeps (humans, robots, holograms, coordinator, deployment)"
    )
    sw.add_argument("--modes", default="lockstep,live")
    sw.add_argument("--seconds", type=float, default=10.0)
    sw.add_argument(
        "--warmup", type=float, default=8.0, help="seconds before measuring (robots reach their first hologram)"
    )
    sw.add_argument(
        "--baseline-tree",
        type=Path,
        default=None,
        help="a checkout of an earlier commit: its lockstep runs of the same configurations are the before curves",
    )
    sw.add_argument("--resume", action="store_true", help="keep OUT/results.jsonl and run only what it lacks")
    sw.add_argument("--bench", action="store_true", help="also run the bus and gateway benchmarks (tools/bench)")
    dc = sub.add_parser("doc", help="write the note from saved results")
    dc.add_argument("--from", dest="src", type=Path, default=Path("runs/scale"))
    dc.add_argument("--doc", type=Path, default=Path("docs/scale.md"))
    bn = sub.add_parser("bench", help="scale_* benchmark lines (JSON) from saved results")
    bn.add_argument("--from", dest="src", type=Path, default=Path("runs/scale"))
    return ap


def _run(ns: argparse.Namespace) -> int:
    from sarw_edge.apps.scale.config import Profile, ScaleConfig
    from sarw_edge.apps.scale.figures import figures
    from sarw_edge.apps.scale.report import one_line

    cfg = ScaleConfig(
        humans=ns.humans,
        robots=ns.robots,
        holograms=ns.holograms,
        profile=Profile(ns.profile),
        seconds=ns.seconds,
        warmup_s=ns.warmup,
        workers=ns.workers,
        seed=ns.seed,
    )
    if ns.live:
        from sarw_edge.apps.scale.live_run import run_live

        cap = run_live(cfg, ns.out)
    else:
        from sarw_edge.apps.scale.lockstep_run import run_lockstep

        cap = run_lockstep(cfg, ns.out)[0]
    f = figures(cap)
    if ns.json:
        print(json.dumps(f, sort_keys=True))
    else:
        print(f"{f['label']} {f['mode']}: {one_line(f)}")
        print(f"  cpu % by kind: {f['cpu_pct_by_kind']}")
        print(f"  checks: {f['checks']}" + (f"; errors: {f['errors']}" if f["errors"] else ""))
    return 0


def _chosen(only: str) -> list[Sweep]:
    from sarw_edge.apps.scale.report import sweeps

    every = sweeps()
    if not only:
        return list(every)
    names = [n.strip() for n in only.split(",") if n.strip()]
    known = {s.name for s in every}
    for n in names:
        if n not in known:
            raise ConfigError(f"--only: unknown sweep {n!r} (known: {', '.join(sorted(known))})", field="only")
    return [s for s in every if s.name in names]


def _sweep(ns: argparse.Namespace, argv: Sequence[str]) -> int:
    from sarw_edge.apps.scale.report import load_results, run_benches, run_sweeps, sweeps, write_doc

    modes = [m.strip() for m in ns.modes.split(",") if m.strip()]
    for m in modes:
        if m not in ("lockstep", "live"):
            raise ConfigError(f"--modes: expected lockstep and/or live, got {m!r}", field="modes")
    names = {s.name for s in _chosen(ns.only)}
    chosen = [s for s in sweeps(ns.seconds, ns.warmup) if s.name in names]
    results = run_sweeps(chosen, modes, ns.out, baseline_tree=ns.baseline_tree, resume=ns.resume, progress=_err)
    bench = run_benches(ns.out, _err) if ns.bench else load_results(ns.out / "bench.jsonl")
    write_doc(results, ns.doc, "sarw-edge sim scale " + " ".join(argv), bench)
    print(f"wrote {ns.out}/results.jsonl, {ns.doc} and its data, {ns.doc.parent / 'scale' / 'results.jsonl'}")
    return 0


def _err(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    ns = parser().parse_args(args)
    try:
        if ns.command == "run":
            return _run(ns)
        if ns.command == "sweep":
            return _sweep(ns, args)
        if ns.command in ("doc", "bench"):
            from sarw_edge.apps.scale.report import bench_lines, load_results, write_doc

            results = load_results(ns.src / "results.jsonl")
            if not results:
                raise ConfigError(f"--from: no results in {ns.src / 'results.jsonl'}", field="from")
            if ns.command == "doc":
                bench = load_results(ns.src / "bench.jsonl")
                # the command that wrote it: a redraw from saved results, not a sweep
                write_doc(results, ns.doc, f"sarw-edge sim scale doc --from {ns.src} --doc {ns.doc}", bench)
                print(f"wrote {ns.doc}")
            else:
                for line in bench_lines(results):
                    print(json.dumps(line))
            return 0
    except SarwError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2 if isinstance(err, ConfigError) else 1
    parser().print_help()
    return 2
