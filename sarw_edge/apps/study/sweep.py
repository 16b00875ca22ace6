"""``sarw-edge sim sweep``: what the robot's benefit depends on, one factor at
a time around the default (not a full factorial).

A *cell* is one configuration of a game: the robot model, the robots' top
speed, the target rule, the headset, how many robots and humans, how many
holograms are occluded (the scenario comes from
:func:`sarw_edge.workspace.generate.variant`). The default cell is the
paper's game under the default model; each factor's levels change that one
thing (:func:`cells`). Each cell plays ``trials`` games, trial ``i`` under
``seed_of(seed, cell.key, i)`` (between subjects: no two cells share a
participant, as the paper's two groups did not).

Games run in parallel in worker processes (multiprocessing, ``spawn``: each
worker imports afresh, nothing inherited from a parent's state), with a
progress line on stderr. Every finished game is cached as
``<out>/cache/<cell key>/<trial>.json``, so a sweep cut short resumes where it
stopped, and a sweep with more trials only plays the new ones.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from sarw_edge.apps.study.models import DEFAULT_MODEL, MODELS
from sarw_edge.apps.study.study import progress_bar, seed_of
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.generate import PAPER_OCCLUDED, scenario_data, variant


@dataclass(frozen=True)
class Cell:
    """One configuration. ``factor``/``level`` say which one thing it changes
    from the default (``default``/``-`` for the default itself)."""

    factor: str = "default"
    level: str = "-"
    model: str = DEFAULT_MODEL
    robot_speed: float = 0.0
    rule: str = ""
    headset: str = "hololens1"
    robots: int = 1
    humans: int = 1
    occluded: int = PAPER_OCCLUDED

    @property
    def key(self) -> str:
        """A stable name for the configuration (not the factor: the same game
        reached from two factors is one cell)."""
        parts = [
            self.model,
            f"v{self.robot_speed:g}" if self.robot_speed else "vdraw",
            self.rule or "rule-model",
            self.headset,
            f"h{self.humans}",
            f"r{self.robots}",
            f"o{self.occluded}",
        ]
        return "_".join(parts)


DEFAULT = Cell()

#: factor -> its levels other than the default's (the issue's list)
FACTORS: dict[str, list[tuple[str, dict[str, Any]]]] = {
    "robot speed (m/s)": [(f"{v:g}", {"robot_speed": v}) for v in (0.3, 0.5, 0.7)],
    # the paper's text's rule is the model paper-rule (one cell for both)
    "rule": [("occluded-then-cost", {"model": "paper-rule"})],
    "headset": [("hololens2", {"headset": "hololens2"})],
    "robots": [(str(n), {"robots": n}) for n in (0, 2, 3)],
    "humans": [(str(n), {"humans": n}) for n in (2, 3)],
    "occluded holograms": [(str(n), {"occluded": n}) for n in (0, 1, 3)],
    "robot model": [(m, {"model": m}) for m in MODELS if m not in (DEFAULT_MODEL, "paper-rule")],
}

#: the default cell's level name per factor (for the figures and tables)
DEFAULT_LEVEL = {
    "robot speed (m/s)": "drawn (0.3-0.5)",
    "rule": "hardest-nearest",
    "headset": "hololens1",
    "robots": "1",
    "humans": "1",
    "occluded holograms": str(PAPER_OCCLUDED),
    "robot model": DEFAULT_MODEL,
}


def cells(factors: list[str] | None = None) -> list[Cell]:
    """The default cell, then each factor's levels (only ``factors`` when given)."""
    out = [DEFAULT]
    for f, levels in FACTORS.items():
        if factors is not None and f not in factors:
            continue
        out += [replace(DEFAULT, factor=f, level=lv, **kw) for lv, kw in levels]
    return out


@dataclass(frozen=True)
class Job:
    cell: Cell
    trial: int
    seed: int
    scenario_path: str
    time_limit_s: float
    cache: str


@dataclass
class SweepConfig:
    trials: int = 10
    seed: int = 0
    out: Path = Path("runs/sweep")
    workers: int = 0  # 0: every core
    time_limit_s: float = 900.0
    factors: list[str] | None = None
    #: explicit cells (tests): replaces ``factors``
    cells: list[Cell] = field(default_factory=list)
    #: play nothing: gather what the cache holds (a report of a sweep cut short)
    cached_only: bool = False


def _scenario_file(out: Path, cell: Cell) -> Path:
    sc = variant(load_scenario("paper-1h1r"), cell.humans, cell.robots, cell.occluded)
    path = out / "scenarios" / f"{sc.name}.yaml"
    if not path.exists():
        import yaml

        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(yaml.safe_dump(scenario_data(sc), sort_keys=False))
        tmp.replace(path)
    return path


def play(job: Job) -> dict[str, Any]:
    """Play one game of a sweep (in a worker) and cache its record."""
    from sarw_edge.apps.study.study import run_game

    c = job.cell
    sc = load_scenario(job.scenario_path)
    agent = {"rule": c.rule} if c.rule and c.robots else None
    t0 = time.perf_counter()
    tr = run_game(
        sc,
        job.scenario_path,
        job.seed,
        time_limit_s=job.time_limit_s,
        group=c.key,
        index=job.trial,
        alignment=True,
        agent_params=agent,
        model=c.model,
        robot_speed=c.robot_speed,
        headset=c.headset,
    )
    robots = {r.id for r in sc.robots}
    rec = {
        "cell": c.key,
        "trial": job.trial,
        "seed": job.seed,
        "time_s": tr.time_s if math.isfinite(tr.time_s) else None,
        "reason": tr.reason,
        "collected_by_robot": sorted(h for h, a in tr.collected_by.items() if a in robots),
        "handed_over": sorted(
            e["hologram_id"]
            for e in tr.events
            if e["kind"] == "grant" and str(e.get("detail", "")).startswith("transferred")
        ),
        "conflicts": tr.conflicts,
        "foreign_moves": tr.foreign_moves,
        "wall_s": round(time.perf_counter() - t0, 3),
    }
    path = Path(job.cache)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(rec, sort_keys=True) + "\n")
    tmp.replace(path)  # atomic: a sweep killed mid-write leaves no half record
    return rec


def _worker_init(level: int) -> None:
    """A spawned worker logs as its parent does (its nodes' warnings are counted either way)."""
    import logging

    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


#: played first, whole: the report's main table (Human, the default, the other models)
FIRST = ("default", "robots", "robot model", "rule")


def jobs(cfg: SweepConfig) -> list[Job]:
    """Every game of the sweep, in the order to play them: the main table's
    cells whole first (the Human cell before the rest of the robots factor),
    then the other factors trial by trial, so a sweep cut short has every
    cell about as far."""
    first: list[Job] = []
    rest: list[list[Job]] = []
    seen: set[str] = set()
    for c in cfg.cells or cells(cfg.factors):
        if c.key in seen:
            continue
        seen.add(c.key)
        path = str(_scenario_file(cfg.out, c))
        js = [
            Job(c, i, seed_of(cfg.seed, c.key, i), path, cfg.time_limit_s, str(cfg.out / "cache" / c.key / f"{i}.json"))
            for i in range(cfg.trials)
        ]
        if c.factor in FIRST and (c.factor != "robots" or c.robots == 0):
            first += js
        else:
            rest.append(js)
    return first + [js[i] for i in range(cfg.trials) for js in rest]


def run_sweep(cfg: SweepConfig, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Play every game not cached yet (in parallel), then gather every cell's
    records: ``{"cells": [...], "records": {cell key: [record, ...]}}``."""
    todo_all = jobs(cfg)
    todo = [j for j in todo_all if not Path(j.cache).exists()]
    if cfg.cached_only:
        todo_all = [j for j in todo_all if Path(j.cache).exists()]
        todo = []
    done = len(todo_all) - len(todo)
    total = len(todo_all)
    workers = cfg.workers or os.cpu_count() or 1
    t0 = time.perf_counter()

    def show(rec: dict[str, Any] | None) -> None:
        if progress is None:
            return
        rate = (done - (total - len(todo))) / max(time.perf_counter() - t0, 1e-9)
        left = total - done
        eta = f", about {left / rate:.0f} s left" if rate > 0 and left else ""
        label = f"{rec['cell']} #{rec['trial']}" if rec else "cached"
        progress(progress_bar(done, total, f"{label}{eta}"))

    show(None)
    if todo:
        if workers == 1:
            for j in todo:
                rec = play(j)
                done += 1
                show(rec)
        else:
            ctx = multiprocessing.get_context("spawn")
            import logging

            level = logging.getLogger().getEffectiveLevel()
            with ctx.Pool(min(workers, len(todo)), _worker_init, (level,)) as pool:
                for rec in pool.imap_unordered(play, todo):
                    done += 1
                    show(rec)
    if progress:
        progress("\n")
    records: dict[str, list[dict[str, Any]]] = {}
    for j in todo_all:
        records.setdefault(j.cell.key, []).append(json.loads(Path(j.cache).read_text()))
    listed = cfg.cells or cells(cfg.factors)
    return {
        "seed": cfg.seed,
        "trials": cfg.trials,
        "played": len(todo),
        "cells": [{**asdict(c), "key": c.key} for c in listed],
        "records": records,
    }


def stderr(text: str) -> None:
    sys.stderr.write(text)
    sys.stderr.flush()
