"""One run's figures from what it captured (pure: both drivers fill a
:class:`Capture`, :func:`figures` reads it).

CPU is in percent of one core (CPU seconds per second of measured time, x
100); latencies in milliseconds; rates per second of measured time.

The fan-out of a move: for every position a mover sent (``hologram/*/move``)
that the coordinator published, the time from the move's stamp until each
watched subscriber had it; "to every subscriber" is the latest of them. The
watched subscribers are the probe (a Zenoh subscriber of ``holograms/state``
like the VPT workers and the robot agents) and every headset app (through
its gateway). A position the coordinator published that a subscriber never
got is *missed*; one it got before an older one is *out of order*.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sarw_edge.apps.scale.config import MOVE_P99_MAX_MS, VPT_MIN_HZ, ScaleConfig
from sarw_edge.apps.scale.headset import PosKey

#: node kinds a deployment runs (the rest simulate devices or are the harness)
DEPLOYMENT_KINDS = ("coordinator", "vpt-worker", "gateway", "robot-agent")
SIMULATION_KINDS = ("sim-human", "sim-robot", "game-referee", "scale-headset", "scale-probe")

Arrivals = Mapping[str, list[tuple[PosKey, float]]]


@dataclass
class Capture:
    cfg: ScaleConfig
    mode: str  # "lockstep" | "live"
    window_s: float
    t_from: float
    humans: list[str]
    vpt: dict[str, list[float]]
    published: dict[str, list[tuple[int, PosKey, float]]]
    moves: dict[tuple[str, PosKey], tuple[float, str]]
    #: subscriber name -> hologram id -> [(position, when)]
    subscribers: Mapping[str, Arrivals]
    claim_ms: list[float]
    #: node id -> CPU seconds in the window; node id -> kind; node id -> RSS MB
    cpu_s: dict[str, float]
    kinds: dict[str, str]
    rss_mb: dict[str, float]
    #: bus traffic in the window: msgs, bytes, deliveries (lockstep: exact)
    bus: dict[str, float] = field(default_factory=dict)
    counters: dict[str, dict[str, float]] = field(default_factory=dict)
    checks: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0
    load: float = 0.0
    errors: list[str] = field(default_factory=list)


def pct(values: list[float] | np.ndarray, q: float) -> float | None:
    return float(np.percentile(values, q)) if len(values) else None


def fanout(
    published: Mapping[str, list[tuple[int, PosKey, float]]],
    moves: Mapping[tuple[str, PosKey], tuple[float, str]],
    subscribers: Mapping[str, Arrivals],
    t_from: float,
    t_to: float = math.inf,
) -> tuple[list[float], dict[str, list[float]], int, int]:
    """-> (latency to every subscriber per move, ms; per subscriber the
    latencies, ms; positions missed; positions out of order). Only the moves
    sent from ``t_from`` to ``t_to`` count (the arrivals are collected a while
    longer: a move sent at the window's end is still on its way)."""
    first: dict[str, dict[str, dict[PosKey, float]]] = {}
    out_of_order = 0
    for name, arrivals in subscribers.items():
        per: dict[str, dict[PosKey, float]] = {}
        for hid, seq in arrivals.items():
            order = {pk: i for i, (_, pk, _) in reversed(list(enumerate(published.get(hid, []))))}
            last = -1
            d: dict[PosKey, float] = {}
            for pk, t in seq:
                d.setdefault(pk, t)
                i = order.get(pk)
                if i is not None:
                    if i < last:
                        out_of_order += 1
                    last = max(last, i)
            per[hid] = d
        first[name] = per
    every: list[float] = []
    each: dict[str, list[float]] = {name: [] for name in subscribers}
    missed = 0
    for hid, states in published.items():
        for _, pk, _t in states:
            mv = moves.get((hid, pk))
            if mv is None or not t_from <= mv[0] <= t_to:
                continue
            worst = 0.0
            complete = True
            for name in subscribers:
                got = first[name].get(hid, {}).get(pk)
                if got is None:
                    missed += 1
                    complete = False
                    continue
                lat = (got - mv[0]) * 1e3
                each[name].append(lat)
                worst = max(worst, lat)
            if complete:
                every.append(worst)
    return every, each, missed, out_of_order


def _by_kind(values: Mapping[str, float], kinds: Mapping[str, str], kind: str) -> list[float]:
    return [v for n, v in values.items() if kinds.get(n) == kind]


def figures(c: Capture) -> dict[str, Any]:
    """The figures of one run (JSON-ready)."""
    cfg = c.cfg
    w = max(c.window_s, 1e-9)
    f: dict[str, Any] = {"label": cfg.label, "mode": c.mode, "config": cfg.as_dict(), "window_s": round(c.window_s, 3)}

    rates = {h: len(c.vpt.get(h, [])) / w for h in c.humans} if cfg.profile.value == "full" else {}
    updates = sum(len(c.vpt.get(h, [])) for h in c.humans)
    f["vpt_hz_per_human"] = {h: round(r, 2) for h, r in rates.items()}
    f["vpt_hz_min"] = round(min(rates.values()), 2) if rates else None
    vpt_cpu = sum(_by_kind(c.cpu_s, c.kinds, "vpt-worker"))
    f["vpt_ms_per_update"] = round(vpt_cpu / updates * 1e3, 3) if updates else None
    f["vpt_workers"] = len(_by_kind(c.cpu_s, c.kinds, "vpt-worker"))

    coord = _by_kind(c.cpu_s, c.kinds, "coordinator")
    f["coordinator_cpu_pct"] = round(sum(coord) / w * 100, 2) if coord else None
    f["claim_p50_ms"] = _r(pct(c.claim_ms, 50))
    f["claim_p99_ms"] = _r(pct(c.claim_ms, 99))
    f["claims"] = len(c.claim_ms)

    every, each, missed, ooo = fanout(c.published, c.moves, c.subscribers, c.t_from, c.t_from + c.window_s)
    f["moves"] = len(every)
    if c.mode == "lockstep":  # simulated time: no network delay, headsets read at their tick
        every, each = [], {}
    f["move_p50_ms"] = _r(pct(every, 50))
    f["move_p99_ms"] = _r(pct(every, 99))
    zen = each.get("probe", [])
    f["move_zenoh_p50_ms"] = _r(pct(zen, 50))
    f["move_zenoh_p99_ms"] = _r(pct(zen, 99))
    heads = [x for name, v in each.items() if name != "probe" for x in v]
    f["move_headset_p50_ms"] = _r(pct(heads, 50))
    f["move_headset_p99_ms"] = _r(pct(heads, 99))
    f["moves_missed"] = missed
    f["moves_out_of_order"] = ooo

    gw = _by_kind(c.cpu_s, c.kinds, "gateway")
    f["gateways"] = len(gw)
    f["gateway_cpu_pct_per_headset"] = round(sum(gw) / w * 100 / cfg.humans, 3) if gw else None

    for k in ("msgs", "bytes", "deliveries"):
        if k in c.bus:
            f[f"bus_{k}_per_s"] = round(c.bus[k] / w, 1)
    if "headset_bytes" in c.bus:  # the gateways' WebSocket traffic to the headset apps
        f["headset_bytes_per_s"] = round(c.bus["headset_bytes"] / w / cfg.humans, 1)

    kinds = sorted(set(c.kinds.values()))
    f["cpu_pct_by_kind"] = {k: round(sum(_by_kind(c.cpu_s, c.kinds, k)) / w * 100, 2) for k in kinds}
    f["cpu_pct_by_node"] = {n: round(v / w * 100, 2) for n, v in sorted(c.cpu_s.items())}
    f["deployment_cpu_pct"] = round(sum(v for k, v in f["cpu_pct_by_kind"].items() if k in DEPLOYMENT_KINDS), 2)
    f["simulation_cpu_pct"] = round(sum(v for k, v in f["cpu_pct_by_kind"].items() if k not in DEPLOYMENT_KINDS), 2)
    if c.rss_mb:
        f["rss_mb_max_by_kind"] = {k: round(max(_by_kind(c.rss_mb, c.kinds, k), default=0.0), 1) for k in kinds}
        f["rss_mb_max"] = round(max(c.rss_mb.values()), 1)
    f["checks"] = dict(c.checks)
    f["humans_without_vpt"] = [h for h in c.humans if not c.vpt.get(h)] if rates else []
    f["wall_s"] = round(c.wall_s, 2)
    f["load"] = round(c.load, 2)
    f["errors"] = list(c.errors)
    f["budgets"] = {
        "vpt_ok": None if f["vpt_hz_min"] is None else f["vpt_hz_min"] >= VPT_MIN_HZ * 0.95,
        "move_ok": None if f["move_p99_ms"] is None else f["move_p99_ms"] <= MOVE_P99_MAX_MS,
    }
    return f


def _r(x: float | None, nd: int = 3) -> float | None:
    return None if x is None else round(x, nd)
