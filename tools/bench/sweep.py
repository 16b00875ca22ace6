"""Benchmark of the sensitivity sweep's parallelism. One JSON object per line:
{"name", "value", "unit", "baseline", "ratio"}; ratio > 1 is better.

* ``sweep_trials_per_s``: games of a small sweep per wall second with every
  core (``sarw-edge sim sweep``: lockstep games in spawned worker processes);
  baseline: the same games played one after another in one process, in the
  same run. Each game is the paper's (Human+Robot and Human cells) cut at
  ``--time-limit`` simulated seconds, so the benchmark stays short.

    .venv/bin/python tools/bench/sweep.py [--trials 8] [--time-limit 60]

With fewer, shorter games the worker processes' start (spawn imports the
project anew) outweighs the games: 4 games of 30 s measure 0.95.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import tempfile
import time
from pathlib import Path

from sarw_edge.apps.study.sweep import DEFAULT, Cell, SweepConfig, run_sweep


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=8, help="games per cell (two cells)")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=0, help="0: every core")
    ns = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)  # the nodes' rejections are counted, not printed
    cells = [DEFAULT, Cell(factor="robots", level="0", robots=0)]
    workers = ns.workers or os.cpu_count() or 1
    rates = {}
    with tempfile.TemporaryDirectory() as d:
        for name, w in (("parallel", workers), ("sequential", 1)):
            cfg = SweepConfig(ns.trials, 0, Path(d) / name, w, ns.time_limit, cells=cells)
            t0 = time.perf_counter()
            sweep = run_sweep(cfg)
            rates[name] = sweep["played"] / (time.perf_counter() - t0)
    print(
        json.dumps(
            {
                "name": "sweep_trials_per_s",
                "value": round(rates["parallel"], 3),
                "unit": f"games/s ({workers} processes)",
                "baseline": round(rates["sequential"], 3),
                "ratio": round(rates["parallel"] / rates["sequential"], 2),
            }
        ),
        flush=True,
    )


if __name__ == "__main__":
    main()
