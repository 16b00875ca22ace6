"""The paper's pilot study (section IV-C), simulated: a Human group and a
Human+Robot group of N trials each, between subjects (every trial draws its
own participant), under the lockstep driver with a simulated clock.

Each trial runs the same node classes as a live workspace
(:func:`sarw_edge.apps.study.layout.game_nodes`): the coordinator, the VPT worker,
the simulated headset, human and robot, the robot agent and the referee, on
an in-memory bus. The gateway and the augmentation nodes stay out (the
robot's decisions do not use them). The headsets publish their head pose in
their own worlds, offset from ``map``, and the alignment node aligns them
from the robot's sightings of the human's head, as live; ``alignment=False``
(``--no-alignment``) has them publish in ``map`` instead, as if perfectly
aligned.

Seeds: trial ``i`` of group ``g`` runs under ``seed_of(seed, g, i)``, so the
same ``seed`` gives the same study and the two groups never share a
participant.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from sarw_edge import __version__
from sarw_edge.apps.study.layout import STUDY_RATES, Rates, game_nodes
from sarw_edge.apps.study.models import DEFAULT_MODEL, RobotModel, draw_traits, node_params, robot_model
from sarw_edge.kinds import node_class
from sarw_edge.node.base import Node
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol.frames import (
    GameEvent,
    HologramMove,
    HologramStates,
    OwnershipGrant,
    OwnershipOffer,
    OwnershipRelease,
    VptObjects,
)
from sarw_edge.sim.traits import RobotTraits
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.scenario import Scenario

GROUPS = ("human", "human_robot")
#: the paper's figures (section IV-C), beside ours in the table and the box plot
PAPER: dict[str, Any] = {
    "human": {"mean_s": 202, "median_s": 206},
    "human_robot": {"mean_s": 135, "median_s": 134},
    "n": 10,
}


def seed_of(seed: int, group: str, trial: int) -> int:
    """A trial's seed: stable across runs and platforms."""
    h = hashlib.sha256(f"{seed}/{group}/{trial}".encode()).digest()
    return int.from_bytes(h[:4], "little")


class Recorder(Node[Any]):
    """Listens to the game: events, ownership, moves and the first VPT
    frame of each human (the robot's estimate at the start, Fig. 5b)."""

    KIND = "study-recorder"

    def start(self) -> None:
        self.records: list[dict[str, Any]] = []
        self.first_vpt: dict[str, VptObjects] = {}
        self.owners: dict[str, str] = {}
        self.offers: dict[str, str] = {}
        self.conflicts = 0
        self.foreign_moves = 0
        self.start_t: float | None = None
        self.subscribe(self.pattern("game.events"), GameEvent, self.on_game)
        self.subscribe(self.pattern("coord.ownership"), None, self.on_ownership)
        self.subscribe(self.pattern("hologram.move"), HologramMove, self.on_move)
        self.subscribe(self.pattern("human.vpt.objects"), VptObjects, self.on_vpt)
        self.subscribe(self.pattern("holograms.state"), HologramStates, self.on_states)

    def _t(self) -> float:
        return self.clock.now() - (self.start_t if self.start_t is not None else 0.0)

    def on_game(self, key: str, ev: GameEvent) -> None:
        if ev.kind == "start":
            self.start_t = self.clock.now()
        self.records.append(
            {
                "t": round(self._t(), 3),
                "kind": ev.kind,
                "hologram_id": ev.hologram_id,
                "agent_id": ev.agent_id,
                "detail": ev.detail,
                "value": ev.value,
            }
        )

    def on_ownership(self, key: str, frame: Any) -> None:
        if isinstance(frame, OwnershipOffer):
            self.offers[frame.hologram_id] = frame.to_agent
            self.records.append(
                {
                    "t": round(self._t(), 3),
                    "kind": "offer" if frame.to_agent else "offer_withdrawn",
                    "hologram_id": frame.hologram_id,
                    "agent_id": frame.agent_id,
                    "detail": frame.to_agent,
                }
            )
        elif isinstance(frame, OwnershipGrant):
            old = self.owners.get(frame.hologram_id, "")
            handed = bool(old) and self.offers.get(frame.hologram_id) == frame.agent_id
            if old and old != frame.agent_id and not handed:
                self.conflicts += 1
            self.offers.pop(frame.hologram_id, None)
            self.owners[frame.hologram_id] = frame.agent_id
            rec = {
                "t": round(self._t(), 3),
                "kind": "grant",
                "hologram_id": frame.hologram_id,
                "agent_id": frame.agent_id,
            }
            if handed:
                rec["detail"] = f"transferred from {old}"
            self.records.append(rec)
        elif isinstance(frame, OwnershipRelease):
            self.owners.pop(frame.hologram_id, None)
            self.offers.pop(frame.hologram_id, None)
            self.records.append(
                {
                    "t": round(self._t(), 3),
                    "kind": "release",
                    "hologram_id": frame.hologram_id,
                    "agent_id": frame.agent_id,
                    "detail": frame.reason,
                }
            )

    def on_states(self, key: str, frame: HologramStates) -> None:
        for s in frame.states:
            if s.owner:
                self.owners[s.hologram_id] = s.owner
            else:
                self.owners.pop(s.hologram_id, None)

    def on_move(self, key: str, frame: HologramMove) -> None:
        if self.owners.get(frame.hologram_id) != frame.agent_id:
            self.foreign_moves += 1

    def on_vpt(self, key: str, frame: VptObjects) -> None:
        self.first_vpt.setdefault(frame.human_id, frame)


@dataclass
class Trial:
    group: str
    index: int
    seed: int
    time_s: float
    reason: str
    events: list[dict[str, Any]]
    traces: dict[str, list[tuple[float, float, float]]] = field(default_factory=dict)
    first_vpt: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    traits: dict[str, dict[str, float]] = field(default_factory=dict)
    collected_by: dict[str, str] = field(default_factory=dict)
    conflicts: int = 0
    foreign_moves: int = 0
    sim_steps: int = 0
    agent_counters: dict[str, dict[str, float]] = field(default_factory=dict)
    #: robot id -> the true base at every step: (t, x, y, yaw, v, w); not written to trials.json
    motion: dict[str, list[tuple[float, float, float, float, float, float]]] = field(default_factory=dict)


def run_game(
    scenario: Scenario,
    scenario_ref: str,
    seed: int,
    rates: Rates = STUDY_RATES,
    time_limit_s: float = 900.0,
    group: str = "",
    index: int = 0,
    alignment: bool = False,
    agent_params: dict[str, Any] | None = None,
    referee_params: dict[str, Any] | None = None,
    record: Path | None = None,
    model: str = DEFAULT_MODEL,
    robot_speed: float = 0.0,
    headset: str = "",
) -> Trial:
    """Play one game under the lockstep driver; return its record. With
    ``alignment`` the headsets report in their own worlds and the alignment
    node aligns them from the robot's sightings (slower). With ``record``, a
    ``record`` node writes the game into that MCAP file (added last, so the
    game's nodes keep their seeds: the game is the same). ``model``: the robot
    model (:mod:`sarw_edge.apps.study.models`), its traits drawn from ``seed``;
    ``robot_speed`` > 0 fixes the robots' top speed; ``headset`` the humans'."""
    rm = robot_model(model)
    robot_traits = {r.id: draw_traits(rm, seed, i, robot_speed) for i, r in enumerate(scenario.robots)}
    robot_params, human_params = _model_params(rm, robot_traits, seed)
    specs = game_nodes(
        scenario,
        scenario_ref,
        rates,
        aligned_headsets=not alignment,
        time_limit_s=time_limit_s,
        agent_params=agent_params,
        robot_params=robot_params,
        human_params=human_params,
        headset=headset,
        referee_params=referee_params,
    )
    ls = Lockstep(workspace="study", seed=seed, health=False)
    try:
        rec = ls.add(Recorder, "recorder")
        nodes: dict[str, Node[Any]] = {spec.id: ls.add(node_class(spec.kind), spec.id, spec.params) for spec in specs}
        if record is not None:
            meta = {"group": group, "trial": str(index), "seed": str(seed), "scenario": scenario_ref}
            ls.add(node_class("record"), "mcap", {"output": str(record), "metadata": meta})
        steps = _play(ls, nodes["referee"], time_limit_s)
        result = getattr(nodes["referee"], "result", None)
        traits = _node_traits(nodes)
        if rm.traits != "ideal" or robot_speed > 0:
            for rid, rt in robot_traits.items():
                traits[f"base-{rid}"] = {k: float(v) for k, v in vars(rt).items()}
        return Trial(
            group=group,
            index=index,
            seed=seed,
            time_s=float(result.t) if result is not None else math.inf,
            reason=str(result.reason) if result is not None else "stalled",
            events=rec.records,
            traces=_traces(nodes),
            first_vpt=_first_vpt(rec),
            traits=traits,
            collected_by={e["hologram_id"]: e["agent_id"] for e in rec.records if e["kind"] == "collected"},
            conflicts=rec.conflicts,
            foreign_moves=rec.foreign_moves,
            sim_steps=steps,
            agent_counters={nid: dict(n.counters) for nid, n in nodes.items() if n.KIND == "robot-agent"},
            motion={nid: list(getattr(n, "motion_log", [])) for nid, n in nodes.items() if n.KIND == "sim-robot"},
        )
    finally:
        ls.close()


def _model_params(
    rm: RobotModel, robot_traits: dict[str, RobotTraits], seed: int
) -> tuple[dict[str, tuple[dict[str, Any], dict[str, Any]]], dict[str, Any]]:
    """The robot model's (agent, base) parameters of each robot, and the
    humans' (a game without robots: those of a robot drawn from ``seed``)."""
    robot_params: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {}
    human_params: dict[str, Any] = {}
    for rid, rtraits in robot_traits.items():
        a, b, human_params = node_params(rm, rtraits)
        robot_params[rid] = (a, b)
    if not robot_traits:
        human_params = node_params(rm, draw_traits(rm, seed, 0))[2]
    return robot_params, human_params


def _play(ls: Lockstep, referee: Node[Any], time_limit_s: float) -> int:
    """Step until the referee has a result (or a minute past the time limit,
    a stalled game); return the steps."""
    steps = 0
    while getattr(referee, "result", None) is None:
        ls.step()
        steps += 1
        if ls.clock.now() > time_limit_s + 60.0:
            break
    return steps


def _traces(nodes: dict[str, Node[Any]]) -> dict[str, list[tuple[float, float, float]]]:
    """Every other point of each node's ``trace`` (the simulated humans' and robots' paths: t, x, y)."""
    out: dict[str, list[tuple[float, float, float]]] = {}
    for nid, n in nodes.items():
        tr = getattr(n, "trace", None)
        if tr:
            out[nid] = [(round(a, 2), round(b, 3), round(c, 3)) for a, b, c in tr[::2]]
    return out


def _node_traits(nodes: dict[str, Node[Any]]) -> dict[str, dict[str, float]]:
    """Each node's ``traits`` (the simulated humans' drawn traits)."""
    return {
        nid: {k: float(v) for k, v in vars(tt).items()}
        for nid, n in nodes.items()
        if (tt := getattr(n, "traits", None)) is not None
    }


def _first_vpt(rec: Recorder) -> dict[str, list[dict[str, Any]]]:
    """Each human's first VPT objects (the robot's estimate at the start, Fig. 5b)."""
    return {
        hid: [
            {
                "hologram_id": o.hologram_id,
                "cost": o.cost,
                "occluded": o.occluded,
                "in_fov": o.in_fov,
                "visible_fraction": o.visible_fraction,
            }
            for o in f.objects
        ]
        for hid, f in rec.first_vpt.items()
    }


def clock_decimals(rates: Rates) -> int:
    """The decimals of a second the simulated clock resolves: its instants are
    the nodes' ticks, so the fastest node's period (0.1 s in the study: 1)."""
    fastest = max(v for k, v in vars(rates).items() if k.endswith("_hz") and v > 0)
    return max(0, math.ceil(-math.log10(1.0 / fastest) - 1e-9))


def _sig(x: float, digits: int = 3) -> float:
    return float(f"{x:.{digits}g}") if math.isfinite(x) else x


@dataclass(frozen=True)
class GroupStats:
    n: int
    times_s: list[float]
    mean_s: float
    median_s: float
    std_s: float

    @classmethod
    def of(cls, times: list[float], decimals: int = 3) -> GroupStats:
        """Times to ``decimals`` (what was measured), their statistics to one more."""
        a = np.asarray(times, dtype=np.float64)
        d = decimals + 1
        return cls(
            len(a),
            [round(float(x), decimals) for x in a],
            round(float(a.mean()), d) if len(a) else math.nan,
            round(float(np.median(a)), d) if len(a) else math.nan,
            round(float(a.std(ddof=1)), d) if len(a) > 1 else math.nan,
        )


def welch(a: list[float], b: list[float]) -> tuple[float, float, float]:
    """Two-sided Welch t-test -> (t, df, p): scipy's ``ttest_ind(equal_var=False)``,
    whose ``df`` is Welch-Satterthwaite's. NaNs with fewer than two per group,
    and a NaN ``df`` where neither group varies (scipy says 1 there)."""
    from scipy import stats

    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if len(x) < 2 or len(y) < 2:
        return (math.nan, math.nan, math.nan)
    with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # scipy's note on identical samples
        res = stats.ttest_ind(x, y, equal_var=False)
    t = float(res.statistic)
    return (t, float(res.df) if math.isfinite(t) else math.nan, float(res.pvalue))


@dataclass(frozen=True)
class StudyConfig:
    trials: int = 10
    seed: int = 0
    scenario: str = "paper-1h1r"
    time_limit_s: float = 900.0
    rates: Rates = STUDY_RATES
    alignment: bool = True
    #: overrides of the robot agents' parameters (e.g. ``{"max_speed": 0.3}``)
    agent_params: dict[str, Any] = field(default_factory=dict)
    robot_model: str = DEFAULT_MODEL
    #: draw the figures (matplotlib: the ``study`` extra)
    figures: bool = True
    #: a folder for one MCAP recording per trial (``<group>_<trial>.mcap``)
    record_dir: Path | None = None


def trial_file(group: str, index: int) -> str:
    """The recording of a trial in a study's record folder."""
    return f"{group}_{index:03d}.mcap"


#: how the study reports progress: ``(games done, games in all, what runs now)``
Progress = Callable[[int, int, str], None]


def progress_bar(done: int, total: int, label: str, width: int = 30) -> str:
    k = round(width * done / max(total, 1))
    return f"\r[{'#' * k}{'.' * (width - k)}] {done}/{total} {label}"


def progress_to(stream: TextIO) -> Progress:
    """Progress on ``stream``: a bar redrawn in place on a terminal, one plain
    line per game otherwise (a log file or a pipe gets no ``\\r``)."""
    tty = stream.isatty()

    def report(done: int, total: int, label: str) -> None:
        if tty:
            stream.write(progress_bar(done, total, label) + ("\n" if done == total else ""))
        else:
            stream.write(f"[{done}/{total}] {label}\n")
        stream.flush()

    return report


#: every file a study writes in its folder (docs/cli.md lists them)
STUDY_FILES = ("results.json", "events.jsonl", "trials.json", "fig5b_costs.png", "fig7_times.png", "fig6_map.png")


def run_study(
    cfg: StudyConfig,
    out: Path | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Run both groups; write ``results.json``, ``events.jsonl`` and the
    figures under ``out`` when given; return the results."""
    if out is not None and cfg.figures:
        from sarw_edge.apps.study.figures import pyplot

        pyplot()  # no matplotlib: say so now, not after the games
    sc_robot = load_scenario(cfg.scenario)
    if not sc_robot.robots:
        from sarw_edge.errors import ConfigError

        raise ConfigError(f"scenario {cfg.scenario!r}: the Human+Robot group needs a robot", field="scenario")
    sc_human = sc_robot.without_robots()
    total = 2 * cfg.trials
    trials: list[Trial] = []
    if cfg.record_dir is not None:
        cfg.record_dir.mkdir(parents=True, exist_ok=True)
    log_file = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        log_file = (out / "events.jsonl").open("w")
    try:
        for i in range(cfg.trials):
            for group, sc in (("human", sc_human), ("human_robot", sc_robot)):
                if progress:
                    progress(len(trials), total, f"{group} trial {i + 1}")
                tr = run_game(
                    sc,
                    cfg.scenario,
                    seed=seed_of(cfg.seed, group, i),
                    rates=cfg.rates,
                    time_limit_s=cfg.time_limit_s,
                    group=group,
                    index=i,
                    alignment=cfg.alignment,
                    agent_params=cfg.agent_params or None,
                    record=cfg.record_dir / trial_file(group, i) if cfg.record_dir is not None else None,
                    model=cfg.robot_model,
                )
                trials.append(tr)
                if log_file is not None:
                    for e in tr.events:
                        log_file.write(
                            json.dumps({"group": group, "trial": i, "seed": tr.seed, **e}, sort_keys=True) + "\n"
                        )
        if progress:
            progress(total, total, "done")
    finally:
        if log_file is not None:
            log_file.close()
    dec = clock_decimals(cfg.rates)
    groups = {g: GroupStats.of([t.time_s for t in trials if t.group == g], dec) for g in GROUPS}
    robot_ids = {r.id for r in sc_robot.robots}
    t, df, p = welch(groups["human"].times_s, groups["human_robot"].times_s)
    results: dict[str, Any] = {
        "groups": {g: vars(s) for g, s in groups.items()},
        "welch_t": round(t, 3),
        "welch_df": round(df, 3),
        "p_value": _sig(p),
        "seed": cfg.seed,
        "version": __version__,
        "scenario": cfg.scenario,
        "trials_per_group": cfg.trials,
        "incomplete": [f"{t.group}/{t.index}: {t.reason}" for t in trials if t.reason != "complete"],
        "claim_conflicts": sum(t.conflicts for t in trials),
        "moves_by_non_holders": sum(t.foreign_moves for t in trials),
        "collected_by_robot": {
            str(t.index): sorted(h for h, a in t.collected_by.items() if a in robot_ids)
            for t in trials
            if t.group == "human_robot"
        },
        "paper": PAPER,
        "rates_hz": vars(cfg.rates),
        "alignment_node": cfg.alignment,
        "agent_params": dict(cfg.agent_params),
        "robot_model": cfg.robot_model,
        "handed_over_by_robot": {
            str(t.index): sorted(
                e["hologram_id"]
                for e in t.events
                if e["kind"] == "grant" and e.get("detail", "").startswith("transferred")
            )
            for t in trials
            if t.group == "human_robot"
        },
    }
    if out is not None:
        (out / "results.json").write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
        (out / "trials.json").write_text(
            json.dumps(
                [{k: v for k, v in vars(t).items() if k not in ("events", "motion")} for t in trials], sort_keys=True
            )
            + "\n"
        )
        if cfg.figures:
            from sarw_edge.apps.study.figures import write_figures

            write_figures(out, sc_robot, trials, results)
    return results


def table(results: dict[str, Any]) -> str:
    """The study's table, as text."""
    lines = [f"{'group':<12} {'n':>3} {'mean s':>8} {'median s':>9} {'std s':>7}   paper mean / median"]
    paper = results["paper"]
    for g in GROUPS:
        s = results["groups"][g]
        pm = paper[g]
        lines.append(
            f"{g:<12} {s['n']:>3} {s['mean_s']:>8.1f} {s['median_s']:>9.1f} {s['std_s']:>7.1f}   {pm['mean_s']} / {pm['median_s']}"
        )
    lines.append(
        f"Welch t = {results['welch_t']:.2f}, df = {results['welch_df']:.1f}, two-sided p = {results['p_value']:.3g}"
    )
    if results["incomplete"]:
        lines.append(f"incomplete trials: {', '.join(results['incomplete'])}")
    return "\n".join(lines)


def stderr() -> Progress:
    """Progress on this process's stderr."""
    return progress_to(sys.stderr)
