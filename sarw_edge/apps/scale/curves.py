"""Cost curves from a sweep's figures (pure): the fitted exponent of each
figure against the swept variable, where each budget is first missed, and
what limits the deployment there.

The exponent ``k`` of ``y ~ x**k`` is the least-squares slope of
``log y`` on ``log x`` over the sweep's points with ``y > 0``: 1 is linear
growth, 2 quadratic, 0 flat.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sarw_edge.apps.scale.config import MOVE_P99_MAX_MS, VPT_MIN_HZ
from sarw_edge.apps.scale.figures import DEPLOYMENT_KINDS

#: a node process over this share of one core is bound by that core (its GIL)
CORE_BOUND_PCT = 85.0


@dataclass(frozen=True)
class Fit:
    exponent: float
    points: int

    def text(self) -> str:
        return f"x^{self.exponent:.2f}" if self.points >= 2 else "-"


def fit_exponent(xs: Sequence[float], ys: Sequence[float | None]) -> Fit | None:
    """The exponent of ``y ~ x**k`` (None with fewer than two usable points)."""
    pts = [(x, y) for x, y in zip(xs, ys, strict=True) if y is not None and y > 0 and x > 0]
    if len(pts) < 2 or len({x for x, _ in pts}) < 2:
        return None
    lx = np.log([x for x, _ in pts])
    ly = np.log([y for _, y in pts])
    k = float(np.polyfit(lx, ly, 1)[0])
    return Fit(round(k, 3), len(pts))


def figure(f: dict[str, Any], name: str) -> float | None:
    """A numeric figure of a run by name (``cpu_pct_by_kind.vpt-worker`` reaches in)."""
    cur: Any = f
    for part in name.split("."):
        if not isinstance(cur, dict) or part not in cur:
            return None
        cur = cur[part]
    return float(cur) if isinstance(cur, int | float) and not isinstance(cur, bool) else None


def first_miss(runs: Sequence[dict[str, Any]], budget: str) -> dict[str, Any] | None:
    """The first run (in sweep order) missing ``budget`` ("vpt" or "move")."""
    for f in runs:
        if budget == "vpt" and (v := f.get("vpt_hz_min")) is not None and v < VPT_MIN_HZ * 0.95:
            return f
        if budget == "move" and (v := f.get("move_p99_ms")) is not None and v > MOVE_P99_MAX_MS:
            return f
    return None


def limit_of(live: dict[str, Any], cost: dict[str, Any] | None = None, cores: int | None = None) -> str:
    """What limits a live run: a node process bound by one core (its GIL),
    the machine's cores (what the run's processes used, ``/proc``), or
    neither (queueing and the network). ``cost`` is the same configuration
    under lockstep: the CPU it demands when nothing waits."""
    cores = cores or os.cpu_count() or 1
    per_node = live.get("cpu_pct_by_node") or {}
    hot = max(per_node.items(), key=lambda kv: kv[1], default=None)
    used = (figure(live, "deployment_cpu_pct") or 0.0) + (figure(live, "simulation_cpu_pct") or 0.0)
    parts = []
    if hot is not None and hot[1] >= CORE_BOUND_PCT:
        parts.append(f"one core: {hot[0]} at {hot[1]:.0f}% (a Python process runs on one core, its GIL)")
    if used >= 100.0 * cores * 0.9:
        demand = figure(cost, "deployment_cpu_pct") if cost else None
        parts.append(
            f"the machine's {cores} cores: the run's processes used {used:.0f}% of a core "
            f"({figure(live, 'deployment_cpu_pct') or 0:.0f}% the deployment's nodes, the rest simulating the "
            "devices and the harness)" + (f"; lockstep, the deployment alone demands {demand:.0f}%" if demand else "")
        )
    if not parts:
        parts.append(
            f"no core is full (the run used {used:.0f}% of {100 * cores}%): queueing in the processes and the network"
        )
    load = live.get("load")
    if load:
        parts.append(f"machine load {load:.1f} at the start (others' work shares the cores)")
    return "; ".join(parts)


def demand_crossing(xs: Sequence[float], ys: Sequence[float | None], limit: float) -> float | None:
    """Where the fitted curve ``y = a x**k`` reaches ``limit`` (None: no fit,
    or it falls)."""
    pts = [(x, y) for x, y in zip(xs, ys, strict=True) if y is not None and y > 0 and x > 0]
    if len(pts) < 2:
        return None
    lx = np.log([x for x, _ in pts])
    ly = np.log([y for _, y in pts])
    k, c = np.polyfit(lx, ly, 1)
    if k <= 1e-6:
        return None
    return float(math.exp((math.log(limit) - c) / k))


def deployment_kinds_pct(f: dict[str, Any]) -> dict[str, float]:
    by = f.get("cpu_pct_by_kind") or {}
    return {k: float(v) for k, v in by.items() if k in DEPLOYMENT_KINDS}
