"""``sarw-edge sim ...``: the simulated workspace.

::

    sarw-edge sim study --trials 10 --seed 0 --out runs/study [--record runs/study/mcap]
    sarw-edge sim figures --recordings runs/study/mcap --out runs/again   the figures from recordings alone
    sarw-edge sim sweep --trials 10 --out runs/sweep --report docs/study.md   one factor at a time
    sarw-edge sim game [--scenario paper-1h1r] [--seed 1]     one game, lockstep, printed
    sarw-edge sim scenarios                                   the built-in scenarios
    sarw-edge sim device --scenario compact-1h1r --out x.yaml  a device file that plays it live
    sarw-edge sim export paper-1h1r --out maps/               its room and game as a real robot's files
    sarw-edge sim scale ...                                   the scale harness (sarw_edge.apps.scale.cli)

The live game over real processes is ``sarw-edge up deploy/sim.yaml``.
Errors print ``error: ...`` and exit 2 (a user's mistake) or 1.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from sarw_edge.errors import SarwError
from sarw_edge.workspace.files import builtin_scenarios, is_builtin_name, load_scenario


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="sarw-edge sim", description="the simulated shared AR workspace")
    ap.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="log the nodes' warnings too (rejected input, e.g. a detection with the eyes too close under "
        "the simulated keypoint noise); they are counted either way",
    )
    sub = ap.add_subparsers(dest="command")
    st = sub.add_parser("study", help="the paper's study: Human vs Human+Robot groups, lockstep, simulated time")
    st.add_argument("--trials", type=int, default=10, help="trials per group (the paper: 10)")
    st.add_argument("--seed", type=int, default=0)
    st.add_argument(
        "--out", type=Path, default=Path("runs/study"), help="folder for results.json, events.jsonl, figures"
    )
    st.add_argument("--scenario", default="paper-1h1r", help="a built-in scenario or a YAML file (with a robot)")
    st.add_argument("--time-limit", type=float, default=900.0, help="seconds of simulated time per game")
    st.add_argument("--no-progress", action="store_true")
    st.add_argument("--no-figures", action="store_true", help="write no PNG (without matplotlib: the study extra)")
    st.add_argument(
        "--alignment",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="headsets report in their own worlds and the alignment node aligns them from the robot's sightings "
        "(default); --no-alignment: headsets report in map, as if perfectly aligned",
    )
    st.add_argument(
        "--robot-model",
        default="paper",
        help="the robot model (sarw_edge/apps/study/models.py): paper (default: measured traits, hand-over), "
        "ideal (an idealised robot: the base's limits, no delays, the robot delivers to the table), paper-table, "
        "paper-rule, paper-ideal-traits",
    )
    st.add_argument(
        "--robot-max-speed",
        type=float,
        default=0.0,
        help="cap the robot's speed (m/s; 0: the TurtleBot2's 0.7) for a sensitivity run",
    )
    st.add_argument("--record", type=Path, default=None, metavar="DIR", help="one MCAP recording per trial in DIR")
    fg = sub.add_parser("figures", help="the study's table and figures again, from its recordings alone")
    fg.add_argument("--recordings", type=Path, required=True, metavar="DIR", help="a study's --record folder")
    fg.add_argument("--out", type=Path, default=Path("runs/figures"), help="folder for the figures")
    sw = sub.add_parser("sweep", help="what the robot's benefit depends on: one factor at a time, in parallel")
    sw.add_argument("--trials", type=int, default=10, help="games per cell (N >= 10 for the report)")
    sw.add_argument("--seed", type=int, default=0)
    sw.add_argument("--out", type=Path, default=Path("runs/sweep"), help="cache (resumable) and sweep.json")
    sw.add_argument("--workers", type=int, default=0, help="processes (0: every core)")
    sw.add_argument("--factor", action="append", default=None, help="only this factor (repeatable)")
    sw.add_argument("--time-limit", type=float, default=900.0)
    sw.add_argument("--report", type=Path, default=None, help="write the report here (figures beside it in study/)")
    sw.add_argument("--no-progress", action="store_true")
    sw.add_argument("--cached-only", action="store_true", help="play nothing: report what the cache holds")
    gm = sub.add_parser("game", help="play one game under the lockstep driver and print it")
    gm.add_argument("--scenario", default="paper-1h1r")
    gm.add_argument("--seed", type=int, default=1)
    gm.add_argument("--time-limit", type=float, default=900.0)
    gm.add_argument("--json", action="store_true", help="print the trial's events as JSON lines")
    gm.add_argument(
        "--alignment", action=argparse.BooleanOptionalAction, default=True, help="run the alignment node (default)"
    )
    sub.add_parser("scenarios", help="list the built-in scenarios")
    dv = sub.add_parser("device", help="write a device file that plays a scenario live (sarw-edge up FILE)")
    dv.add_argument("--scenario", default="paper-1h1r")
    dv.add_argument("--out", type=Path, default=None, help="the YAML file (default: stdout)")
    dv.add_argument("--listen", default="tcp/127.0.0.1:7447")
    dv.add_argument("--workspace", default="sim")
    ex = sub.add_parser(
        "export",
        help="write a scenario's room as a ROS map_server map (YAML + PGM) and a mesh (PLY), and its game as a "
        "game file: the files a robot's device file names",
    )
    ex.add_argument("scenario", help="a built-in scenario or a YAML file")
    ex.add_argument("--out", type=Path, required=True, help="the folder to write into (created)")
    ex.add_argument("--resolution", type=float, default=0.05, help="map cell size in metres (default 0.05)")
    sc = sub.add_parser("scale", help="the scale harness: many humans, robots, holograms; cost curves", add_help=False)
    sc.add_argument("args", nargs=argparse.REMAINDER)
    return ap


def _export(ns: argparse.Namespace) -> int:
    import yaml

    from sarw_edge.kinds.robot_agent import RobotAgentParams
    from sarw_edge.workspace.files import game_document, scenario_map, write_map_server
    from sarw_edge.workspace.world import room_mesh

    if not ns.resolution > 0:
        print(f"error: --resolution: expected > 0, got {ns.resolution}", file=sys.stderr)
        return 2
    sc = load_scenario(ns.scenario)
    out: Path = ns.out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        print(f"error: --out: {str(out)!r}: cannot create: {err.strerror}", file=sys.stderr)
        return 2
    grid = scenario_map(sc).grid(ns.resolution, RobotAgentParams().z_band)
    write_map_server(grid, out / f"{sc.name}.yaml")
    room_mesh(sc).export(out / f"{sc.name}.ply")
    game = out / f"{sc.name}-game.yaml"
    game.write_text(
        f"# the game of scenario {sc.name}\n"
        + yaml.safe_dump(game_document(sc.game), sort_keys=False, default_flow_style=None)
    )
    for name in (f"{sc.name}.yaml", f"{sc.name}.pgm", f"{sc.name}.ply", game.name):
        print(out / name)
    return 0


def _study(ns: argparse.Namespace) -> int:
    from sarw_edge.apps.study.models import robot_model
    from sarw_edge.apps.study.study import STUDY_FILES, StudyConfig, run_study, stderr, table

    if ns.trials < 1:
        print("error: --trials: expected at least 1", file=sys.stderr)
        return 2
    agent = {"max_speed": ns.robot_max_speed} if ns.robot_max_speed > 0 else {}
    cfg = StudyConfig(
        trials=ns.trials,
        seed=ns.seed,
        scenario=ns.scenario,
        time_limit_s=ns.time_limit,
        alignment=ns.alignment,
        agent_params=agent,
        figures=not ns.no_figures,
        record_dir=ns.record,
        robot_model=ns.robot_model,
    )
    robot_model(ns.robot_model)  # an unknown model is a user's mistake, before any game runs
    results = run_study(cfg, ns.out, None if ns.no_progress else stderr())
    print(table(results))
    written = ", ".join(sorted(p.name for p in ns.out.iterdir() if p.name in STUDY_FILES))
    print(f"wrote {written} in {ns.out}")
    return 0


def _figures(ns: argparse.Namespace) -> int:
    from sarw_edge.apps.study.replayed import figures_from_recordings
    from sarw_edge.apps.study.study import table

    results, paths = figures_from_recordings(ns.recordings, ns.out)
    print(table(results))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _sweep(ns: argparse.Namespace) -> int:
    from sarw_edge.apps.study.report import report, write_figures
    from sarw_edge.apps.study.sweep import FACTORS, SweepConfig, run_sweep, stderr

    if ns.trials < 1:
        print("error: --trials: expected at least 1", file=sys.stderr)
        return 2
    unknown = [f for f in ns.factor or [] if f not in FACTORS]
    if unknown:
        print(f"error: --factor: expected one of {sorted(FACTORS)}, got {unknown}", file=sys.stderr)
        return 2
    if ns.workers < 0:
        print("error: --workers: expected >= 0", file=sys.stderr)
        return 2
    cfg = SweepConfig(ns.trials, ns.seed, ns.out, ns.workers, ns.time_limit, ns.factor, cached_only=ns.cached_only)
    sweep = run_sweep(cfg, None if ns.no_progress else stderr)
    ns.out.mkdir(parents=True, exist_ok=True)
    (ns.out / "sweep.json").write_text(json.dumps(sweep, indent=1, sort_keys=True) + "\n")
    print(f"{sweep['played']} games played, {sum(len(v) for v in sweep['records'].values())} in {ns.out}/sweep.json")
    if ns.report is not None:
        fig_dir = ns.report.parent / "study"
        figures = write_figures(sweep, fig_dir, ns.time_limit)
        command = f"sarw-edge sim sweep --trials {ns.trials} --seed {ns.seed} --time-limit {ns.time_limit:g} --report {ns.report}"
        ns.report.write_text(report(sweep, figures, "study", ns.time_limit, command))
        print(f"wrote {ns.report} and {len(figures)} figures in {fig_dir}")
    return 0


def _game(ns: argparse.Namespace) -> int:
    from sarw_edge.apps.study.study import run_game

    sc = load_scenario(ns.scenario)
    tr = run_game(sc, ns.scenario, ns.seed, time_limit_s=ns.time_limit, alignment=ns.alignment)
    for e in tr.events:
        if ns.json:
            print(json.dumps(e, sort_keys=True))
        elif e["kind"] == "collected":
            print(f"[{e['t']:7.1f} s] {e['hologram_id']} collected by {e['agent_id']}")
        elif e["kind"] == "end":
            print(f"[{e['t']:7.1f} s] game over: {e['detail']}")
    if not ns.json:
        print(f"{sc.name}: {tr.reason} in {tr.time_s:.1f} s (seed {ns.seed}); claim conflicts {tr.conflicts}")
    return 0 if tr.reason == "complete" else 1


def _device(ns: argparse.Namespace) -> int:
    import yaml

    from sarw_edge.apps.study.layout import device_file

    sc = load_scenario(ns.scenario)
    # a device file's paths are relative to the device file: a scenario file is named by its absolute path
    ref = ns.scenario if is_builtin_name(ns.scenario) else str(Path(ns.scenario).resolve())
    text = f"# sarw-edge up this file: one live game of {sc.name} ({sc.description})\n" + yaml.safe_dump(
        device_file(sc, ref, listen=ns.listen, workspace=ns.workspace), sort_keys=False
    )
    if ns.out is None:
        print(text, end="")
    else:
        ns.out.write_text(text)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["scale"]:  # its own parser, its own --help
        from sarw_edge.apps.scale.cli import main as scale_main

        logging.basicConfig(level=logging.ERROR, format="%(levelname)s %(name)s: %(message)s")
        return scale_main(args[1:])
    ns = _parser().parse_args(args)
    logging.basicConfig(
        level=logging.WARNING if ns.verbose else logging.ERROR, format="%(levelname)s %(name)s: %(message)s"
    )
    try:
        if ns.command == "study":
            return _study(ns)
        if ns.command == "game":
            return _game(ns)
        if ns.command == "sweep":
            return _sweep(ns)
        if ns.command == "figures":
            return _figures(ns)
        if ns.command == "device":
            return _device(ns)
        if ns.command == "export":
            return _export(ns)
        if ns.command == "scenarios":
            for name in builtin_scenarios():
                print(f"{name}: {load_scenario(name).description}")
            return 0
    except SarwError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    _parser().print_help()
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
