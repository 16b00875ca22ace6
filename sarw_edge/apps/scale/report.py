"""The sweep and its note: ``sarw-edge sim scale sweep --out runs/scale --doc docs/scale.md``.

Each sweep varies one of H, R and N around a base configuration (and the
coordinator profile's table size, and the deployment of 8 humans and 8
robots); every configuration runs under the lockstep driver (what it costs)
and live (what it reaches). With a baseline tree (a checkout of an earlier
commit), the lockstep runs of the humans, holograms and coordinator sweeps
are repeated with that checkout's harness (``sarw-edge sim scale run
--json`` there), for the before/after curves. Results go to ``OUT/results.jsonl`` as they come (an
interrupted sweep resumes with ``--resume``); the note (tables, log-log
plots under ``docs/scale/``, fitted exponents, where each budget is first
missed and what limits it there) is written from that file alone, so
``sarw-edge sim scale doc`` redraws it without running anything.
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sarw_edge.apps.scale.config import MOVE_P99_MAX_MS, VPT_MIN_HZ, Profile, ScaleConfig
from sarw_edge.apps.scale.curves import demand_crossing, figure, first_miss, fit_exponent, limit_of
from sarw_edge.apps.scale.figures import figures


@dataclass(frozen=True)
class Sweep:
    name: str
    var: str
    title: str
    configs: tuple[ScaleConfig, ...]


def sweeps(seconds: float = 10.0, warmup_s: float = 3.0, seed: int = 0) -> list[Sweep]:
    base = ScaleConfig(humans=2, robots=2, holograms=20, seconds=seconds, warmup_s=warmup_s, seed=seed)
    coord = base.with_(profile=Profile.COORDINATOR, humans=4, robots=8)
    return [
        Sweep("humans", "humans", "humans H (R = 2, N = 20)", tuple(base.with_(humans=h) for h in (1, 2, 4, 8))),
        Sweep("robots", "robots", "robots R (H = 2, N = 20)", tuple(base.with_(robots=r) for r in (1, 2, 4, 8))),
        Sweep(
            "holograms",
            "holograms",
            "holograms N (H = 2, R = 2)",
            tuple(base.with_(holograms=n) for n in (6, 12, 25, 50, 100)),
        ),
        Sweep(
            "coordinator",
            "holograms",
            "the coordinator's table N (4 headsets, 8 carriers, no VPT)",
            tuple(coord.with_(holograms=n) for n in (100, 250, 500, 1000)),
        ),
        Sweep(
            "deployment",
            "holograms",
            "8 humans and 8 robots, N holograms",
            tuple(base.with_(humans=8, robots=8, holograms=n) for n in (20, 100)),
        ),
    ]


Progress = Callable[[str], None]


def _key(sweep: str, variant: str, mode: str, cfg: ScaleConfig) -> str:
    return f"{sweep}/{variant}/{mode}/{cfg.label}"


def run_sweeps(
    chosen: Sequence[Sweep],
    modes: Sequence[str],
    out: Path,
    baseline_tree: Path | None = None,
    resume: bool = False,
    progress: Progress | None = None,
) -> list[dict[str, Any]]:
    """Run every configuration of ``chosen`` in ``modes``; append each
    result to ``out/results.jsonl``; return them all (old ones too, resumed).
    ``baseline_tree``: also the lockstep runs of that checkout (``before``)."""
    from sarw_edge.apps.scale.live_run import run_live
    from sarw_edge.apps.scale.lockstep_run import run_lockstep

    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.jsonl"
    done = {r["key"]: r for r in load_results(path)} if resume else {}
    if not resume and path.exists():
        path.unlink()
    results = list(done.values())
    for sw in chosen:
        for cfg in sw.configs:
            jobs = [("after", m, cfg) for m in modes]
            if baseline_tree is not None and "lockstep" in modes and sw.name in ("humans", "holograms", "coordinator"):
                jobs.append(("before", "lockstep", cfg))
            for variant, mode, c in jobs:
                key = _key(sw.name, variant, mode, c)
                if key in done:
                    continue
                t0 = time.perf_counter()
                if variant == "before" and baseline_tree is not None:
                    got = run_baseline(baseline_tree, c, out / "work-before")
                elif mode == "live":
                    got = figures(run_live(c, out / "work"))
                else:
                    got = figures(run_lockstep(c, out / "work")[0])
                f = got | {"key": key, "sweep": sw.name, "variant": variant, "x": getattr(c, sw.var)}
                with path.open("a") as fh:
                    fh.write(json.dumps(f) + "\n")
                results.append(f)
                if progress:
                    progress(f"{key}: {time.perf_counter() - t0:.0f} s, {one_line(f)}")
    return results


def run_baseline(tree: Path, cfg: ScaleConfig, work: Path) -> dict[str, Any]:
    """The figures of ``cfg`` under the lockstep driver, run by the checkout
    ``tree`` (its own ``sarw-edge sim scale run --json``, in a process)."""
    import subprocess
    import sys

    from sarw_edge.errors import SarwError

    cmd = [sys.executable, "-m", "sarw_edge", "sim", "scale", "run", "--json", "--out", str(work.resolve())]
    cmd += ["--humans", str(cfg.humans), "--robots", str(cfg.robots), "--holograms", str(cfg.holograms)]
    cmd += ["--profile", cfg.profile.value, "--seconds", str(cfg.seconds), "--warmup", str(cfg.warmup_s)]
    cmd += ["--workers", str(cfg.workers), "--seed", str(cfg.seed)]
    tree = tree.resolve()
    env = {**os.environ, "PYTHONPATH": str(tree)}
    r = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=3600, check=False)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if r.returncode != 0 or not lines:
        raise SarwError(f"the baseline tree {tree}: {cfg.label} exited with {r.returncode}: {r.stderr.strip()[-500:]}")
    figs: dict[str, Any] = json.loads(lines[-1])
    return figs


#: the repository's benchmark scripts (a source checkout has them)
BENCH_DIR = Path(__file__).resolve().parents[3] / "tools" / "bench"
BENCHES: tuple[tuple[str, list[str]], ...] = (
    ("codec.py", ["--only", "bus_latency_p99_us"]),
    ("gateway.py", ["--rounds", "2"]),
)


def run_benches(out: Path, progress: Progress | None = None) -> list[dict[str, Any]]:
    """The bus and gateway benchmarks (``tools/bench``), their JSON lines
    kept in ``out/bench.jsonl`` for the note."""
    import subprocess
    import sys

    from sarw_edge.errors import ConfigError

    if not BENCH_DIR.is_dir():
        raise ConfigError(
            f"--bench: the benchmarks are not here ({BENCH_DIR}): run from a source checkout", field="bench"
        )
    lines: list[dict[str, Any]] = []
    for script, args in BENCHES:
        load = os.getloadavg()[0]
        r = subprocess.run(
            [sys.executable, str(BENCH_DIR / script), *args], capture_output=True, text=True, timeout=1800, check=False
        )
        for text in r.stdout.splitlines():
            if text.startswith("{"):
                line = json.loads(text) | {"load_at_start": round(load, 2)}
                lines.append(line)
                if progress:
                    progress(f"{line['name']}: {line['value']} {line['unit']}")
        if r.returncode != 0:
            raise ConfigError(f"--bench: {script} failed: {r.stderr.strip()[-500:]}", field="bench")
    (out / "bench.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    return lines


def load_results(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def one_line(f: dict[str, Any]) -> str:
    def g(name: str, unit: str) -> str:
        v = f.get(name)
        return f"{name}={v}{unit}" if v is not None else ""

    parts = [
        g("vpt_hz_min", "Hz"),
        g("vpt_ms_per_update", "ms"),
        g("coordinator_cpu_pct", "%"),
        g("claim_p99_ms", "ms"),
        g("move_p99_ms", "ms"),
        g("gateway_cpu_pct_per_headset", "%"),
        g("bus_msgs_per_s", "/s"),
        g("rss_mb_max", "MB"),
        g("deployment_cpu_pct", "%"),
    ]
    return " ".join(p for p in parts if p)


# --------------------------------------------------------------------------- the note

#: (figure, column title, which mode measures it)
COLUMNS: list[tuple[str, str, str]] = [
    ("vpt_ms_per_update", "VPT ms / human / update", "lockstep"),
    ("cpu_pct_by_kind.vpt-worker", "VPT CPU %", "lockstep"),
    ("vpt_hz_min", "VPT Hz (min human)", "live"),
    ("coordinator_cpu_pct", "coordinator CPU %", "lockstep"),
    ("claim_p99_ms", "claim p99 ms", "live"),
    ("move_p99_ms", "move p99 ms (every subscriber)", "live"),
    ("gateway_cpu_pct_per_headset", "gateway CPU % / headset", "lockstep"),
    ("bus_msgs_per_s", "bus msgs/s", "lockstep"),
    ("bus_bytes_per_s", "bus bytes/s", "lockstep"),
    ("headset_bytes_per_s", "bytes/s to each headset", "lockstep"),
    ("rss_mb_max", "RSS MB (largest node)", "live"),
    ("deployment_cpu_pct", "deployment CPU %", "lockstep"),
]

#: what each plot shows (figure, label, mode)
PLOTS: list[tuple[str, str, str]] = [
    ("vpt_ms_per_update", "VPT ms per human per update", "lockstep"),
    ("cpu_pct_by_kind.vpt-worker", "VPT workers CPU %", "lockstep"),
    ("coordinator_cpu_pct", "coordinator CPU %", "lockstep"),
    ("gateway_cpu_pct_per_headset", "gateway CPU % per headset", "lockstep"),
    ("bus_msgs_per_s", "bus msgs/s", "lockstep"),
    ("move_p99_ms", "move p99 ms (live)", "live"),
]


def _runs(results: Sequence[dict[str, Any]], sweep: str, mode: str, variant: str = "after") -> list[dict[str, Any]]:
    rs = [r for r in results if r["sweep"] == sweep and r["mode"] == mode and r["variant"] == variant]
    return sorted(rs, key=lambda r: r["x"])


def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    if abs(v) >= 10:
        return f"{v:.1f}"
    return f"{v:.3g}"


def plot_sweep(results: Sequence[dict[str, Any]], sw: Sweep, path: Path) -> bool:
    """A log-log figure of ``sw``'s curves (dashed: before), with exponents."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    drawn = False
    for ax, (name, label, mode) in zip(axes.flat, PLOTS, strict=True):
        for variant, style in (("after", "o-"), ("before", "s--")):
            runs = _runs(results, sw.name, mode, variant)
            xs = [float(r["x"]) for r in runs]
            ys = [figure(r, name) for r in runs]
            pts = [(x, y) for x, y in zip(xs, ys, strict=True) if y is not None and y > 0]
            if not pts:
                continue
            fit = fit_exponent(xs, ys)
            tag = f"{variant}: {fit.text()}" if fit else variant
            ax.plot([p[0] for p in pts], [p[1] for p in pts], style, label=tag)
            drawn = True
        if name == "move_p99_ms":
            ax.axhline(MOVE_P99_MAX_MS, color="red", lw=0.8, ls=":", label="budget")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel(sw.var, fontsize=8)
        ax.tick_params(labelsize=7)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"sarw-edge scale: {sw.title}", fontsize=10)
    fig.tight_layout()
    if drawn:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=90)
    plt.close(fig)
    return drawn


def _table(results: Sequence[dict[str, Any]], sw: Sweep) -> list[str]:
    lock = {r["x"]: r for r in _runs(results, sw.name, "lockstep")}
    live = {r["x"]: r for r in _runs(results, sw.name, "live")}
    xs = sorted(set(lock) | set(live))
    head = f"| {sw.var} | " + " | ".join(t for _, t, _ in COLUMNS) + " |"
    lines = [head, "|" + " --- |" * (len(COLUMNS) + 1)]
    for x in xs:
        cells = []
        for name, _, mode in COLUMNS:
            r = (lock if mode == "lockstep" else live).get(x)
            cells.append(_fmt(figure(r, name)) if r else "-")
        lines.append(f"| {x} | " + " | ".join(cells) + " |")
    fits = []
    for name, _, mode in COLUMNS:
        src = lock if mode == "lockstep" else live
        fit = fit_exponent([float(x) for x in xs], [figure(src[x], name) if x in src else None for x in xs])
        fits.append(fit.text() if fit else "-")
    lines.append("| exponent | " + " | ".join(fits) + " |")
    return lines


def _budget_lines(results: Sequence[dict[str, Any]], sw: Sweep) -> list[str]:
    live = _runs(results, sw.name, "live")
    lock = {r["x"]: r for r in _runs(results, sw.name, "lockstep")}
    out = []
    for budget, text in (("vpt", f"VPT below {VPT_MIN_HZ:g} Hz"), ("move", f"move p99 above {MOVE_P99_MAX_MS} ms")):
        miss = first_miss(live, budget)
        if miss is None:
            out.append(f"* {text}: not missed up to {sw.var} = {live[-1]['x'] if live else '-'} (live)")
        else:
            v = miss["vpt_hz_min"] if budget == "vpt" else miss["move_p99_ms"]
            out.append(
                f"* {text}: first at {sw.var} = {miss['x']} ({_fmt(v)}); limit: {limit_of(miss, lock.get(miss['x']))}"
            )
    runs = _runs(results, sw.name, "lockstep")
    cores = os.cpu_count() or 1
    xs = [float(r["x"]) for r in runs]
    total = [
        (figure(r, "deployment_cpu_pct") or 0.0) + (figure(r, "simulation_cpu_pct") or 0.0) if r else None for r in runs
    ]
    dep = [figure(r, "deployment_cpu_pct") for r in runs]
    for what, ys in (("that everything on this machine", total), ("that the deployment's nodes alone", dep)):
        x = demand_crossing(xs, ys, 100.0 * cores)
        if x is not None and xs and x <= 10 * max(xs):
            out.append(
                f"* the CPU {what} demand reaches {cores} cores at {sw.var} = {x:.3g} (the lockstep curve, extrapolated)"
            )
        elif xs:
            out.append(
                f"* the CPU {what} demand stays under {cores} cores up to ten times this sweep ({sw.var} = {10 * max(xs):g})"
            )
    return out


def write_doc(results: Sequence[dict[str, Any]], doc: Path, command: str, bench: Sequence[dict[str, Any]] = ()) -> None:
    """Write the note (and its plots and data under ``<doc's folder>/scale/``)."""
    fig_dir = doc.parent / "scale"
    fig_dir.mkdir(parents=True, exist_ok=True)
    # the note's data beside it: `sarw-edge sim scale doc --from docs/scale` redraws it
    (fig_dir / "results.jsonl").write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in results))
    if bench:
        (fig_dir / "bench.jsonl").write_text("".join(json.dumps(b, sort_keys=True) + "\n" for b in bench))
    all_sweeps = {s.name: s for s in sweeps()}
    loads = [r["load"] for r in results if r.get("mode") == "live" and r.get("load") is not None]
    lines = [
        "# Scale: the cost curves, the limits, the bus",
        "",
        "<!-- written by the command below from its results.jsonl; edit report.py, not this file -->",
        "",
        f"`{command}` ({time.strftime('%Y-%m-%d')}, {platform.machine()}, {os.cpu_count()} cores;"
        + (f" load at the live runs' starts {min(loads):.1f} to {max(loads):.1f})." if loads else ")."),
        "",
        INTRO,
    ]
    for name, sw in all_sweeps.items():
        if not any(r["sweep"] == name for r in results):
            continue
        lines += ["", f"## {sw.title[0].upper()}{sw.title[1:]}", ""]
        png = fig_dir / f"{name}.png"
        if plot_sweep(results, sw, png):
            lines += [f"![{name}](scale/{png.name})", ""]
        lines += _table(results, sw)
        lines += ["", *_budget_lines(results, sw)]
        before = _runs(results, name, "lockstep", "before")
        if before:
            lines += [
                "",
                "Before (the same lockstep runs of the baseline checkout, `--baseline-tree`) and after:",
                "",
            ]
            lines += _before_after(results, name)
    lines += _eight(results)
    if bench:
        lines += _bench_section(bench)
    lines += ["", OUTRO]
    doc.write_text("\n".join(lines) + "\n")


def _eight(results: Sequence[dict[str, Any]]) -> list[str]:
    """The deployment of 8 humans and 8 robots: its budgets live, its costs
    per node kind, and the first wall it hits."""
    live = {r["x"]: r for r in _runs(results, "deployment", "live")}
    lock = {r["x"]: r for r in _runs(results, "deployment", "lockstep")}
    if not live and not lock:
        return []
    out = ["", "## Eight humans and eight robots: the first wall", ""]
    cores = os.cpu_count() or 1
    for n in sorted(set(live) | set(lock)):
        lv, lk = live.get(n), lock.get(n)
        parts = [f"* **N = {n}**:"]
        if lv:
            parts.append(
                f"live, the least served human gets {_fmt(lv.get('vpt_hz_min'))} VPT updates/s "
                f"(budget {VPT_MIN_HZ:g}), a move reaches every subscriber in {_fmt(lv.get('move_p99_ms'))} ms at p99 "
                f"(budget {MOVE_P99_MAX_MS})"
                + (f", a claim takes {_fmt(lv['claim_p99_ms'])} ms at p99;" if lv.get("claim_p99_ms") else ";")
            )
        if lk:
            kinds = lk.get("cpu_pct_by_kind", {})
            dep = ", ".join(
                f"{k} {_fmt(kinds.get(k))}%"
                for k in ("vpt-worker", "robot-agent", "gateway", "coordinator")
                if k in kinds
            )
            parts.append(
                f"the nodes demand (lockstep, % of one core): {dep}; "
                f"{_fmt(lk.get('deployment_cpu_pct'))}% for the deployment, "
                f"{_fmt(lk.get('simulation_cpu_pct'))}% more simulating its devices;"
            )
        if lv:
            v_ok, m_ok = lv["budgets"].get("vpt_ok"), lv["budgets"].get("move_ok")
            missed = [b for b, ok in (("VPT", v_ok), ("move", m_ok)) if ok is False]
            parts.append(
                ("misses " + " and ".join(missed) + f": {limit_of(lv, lk, cores)}")
                if missed
                else "within both budgets."
            )
        out.append(" ".join(parts))
    return out


def _bench_section(bench: Sequence[dict[str, Any]]) -> list[str]:
    by = {b["name"]: b for b in bench}
    out = ["", "## The bus and the gateway", ""]
    b = by.get("bus_latency_p99_us")
    if b:
        out.append(
            f"* `bus_latency_p99_us` (one way, two processes, a RobotPose frame decoded and validated each way): "
            f"{_fmt(b['value'])} us (p50 {_fmt(b.get('median_us'))}), raw zenoh-python in the same run "
            f"{_fmt(b.get('baseline'))} us (p50 {_fmt(b.get('baseline_median_us'))}): "
            f"{_fmt(b['value'] / b['baseline'] if b.get('baseline') else None)}x raw (goal 1.3x); raw zenoh-python "
            f"with only msgpack's unpack on receipt and pack to answer (the least decoding a user of it does, "
            f"nothing checked) {_fmt(b.get('msgpack_p99_us'))} us (p50 {_fmt(b.get('msgpack_median_us'))}); "
            f"the queued receive path "
            f"(every sample waiting for the node's thread) {_fmt(b.get('queued_p99_us'))} us "
            f"(p50 {_fmt(b.get('queued_median_us'))}); load {b.get('load_at_start')}."
        )
    e = by.get("e2e_move_p99_ms")
    if e:
        out.append(
            f"* `e2e_move_p99_ms` (a headset app's move through its gateway and the coordinator to a headset app "
            f"on another gateway and a zenoh subscriber, the later of the two): {_fmt(e['value'])} ms "
            f"(p50 {_fmt(e.get('p50_ms'))}; budget 2 ms); the floor of that path on this machine, raw zenoh "
            f"relays in the same processes and hops passing the bytes on, in the same run: "
            f"{_fmt(e.get('floor_p99_ms'))} ms (p50 {_fmt(e.get('floor_p50_ms'))}); a robot's move to a headset "
            f"{_fmt(e.get('robot_p99_ms'))} ms; load {e.get('load_at_start')}."
        )
    g = by.get("gateway_saturation_msgs_per_s")
    if g:
        a50, a90 = g.get("latency_at_50pct", {}), g.get("latency_at_90pct", {})
        out.append(
            f"* `gateway_saturation_msgs_per_s` (8 + 8 clients, one gateway): {_fmt(g['value'])} msgs/s "
            f"({g.get('limit')}); at 50% of it latency p50 {_fmt(a50.get('p50_ms'))} ms, p99 {_fmt(a50.get('p99_ms'))} ms; "
            f"at 90% p50 {_fmt(a90.get('p50_ms'))} ms, p99 {_fmt(a90.get('p99_ms'))} ms. The reference rosbridge "
            "server (rosbridge_suite 0.11.17, ROS 1) saturates one core at about 2,800 msgs/s with the same 8 + 8 "
            "clients and, sent more, buffers without bound (seconds of latency); at 200 Hz its latency is p50 1.1 ms, "
            "p99 1.6 ms. Past saturation the gateway drops the oldest (bounded queues) instead."
        )
        steps = g.get("steps", [])
        if steps:
            out += [
                "",
                "| offered msgs/s | sent | delivered | gateway CPU % | CPU us / msg |",
                "| --- | --- | --- | --- | --- |",
            ]
            out += [
                f"| {_fmt(st['offered'])} | {_fmt(st['sent'])} | {_fmt(st['delivered'])} | {_fmt(st['gateway_cpu_pct'])} "
                f"| {_fmt(st['cpu_us_per_msg'])} |"
                for st in steps
            ]
    return out


def _before_after(results: Sequence[dict[str, Any]], sweep: str) -> list[str]:
    after = {r["x"]: r for r in _runs(results, sweep, "lockstep")}
    before = {r["x"]: r for r in _runs(results, sweep, "lockstep", "before")}
    cols = [
        ("cpu_pct_by_kind.vpt-worker", "VPT CPU %"),
        ("vpt_ms_per_update", "VPT ms / update"),
        ("gateway_cpu_pct_per_headset", "gateway CPU % / headset"),
        ("headset_bytes_per_s", "bytes/s to each headset"),
    ]
    head = "| x | " + " | ".join(f"{t} before | after" for _, t in cols) + " |"
    lines = [head, "|" + " --- |" * (1 + 2 * len(cols))]
    for x in sorted(set(after) & set(before)):
        a, b = after[x], before[x]
        cells = [f"{_fmt(figure(b, n))} | {_fmt(figure(a, n))}" for n, _ in cols]
        lines.append(f"| {x} | " + " | ".join(cells) + " |")
    return lines


INTRO = """\
Every configuration runs twice. **Under the lockstep driver** every node runs in one process on the
in-memory bus and simulated time, and each node's CPU time is metered (its ticks, health frames and the
handlers its inbox ran, decoding included): what each node *costs* per second of the workspace, and the
bus's exact traffic, unaffected by the other work on the machine. **Live**, the same nodes run as one
process each under `sarw-edge up` on a local Zenoh router, the headset apps are WebSocket clients of
the gateways and the probe a Zenoh subscriber: what rates and latencies they *reach* on this machine,
with everything (the simulated humans and robots too) sharing its cores.

CPU is in percent of one core; "deployment" counts the coordinator, the VPT workers, the gateways and
the robot agents, the rest simulates the devices (humans, robot bases, headset apps) or is the harness.
A move's latency runs from its sender's stamp until the watched subscriber had the new position: the
probe (a Zenoh subscriber of the batched states, as the VPT workers and robot agents are) and every
headset app (through its gateway); "every subscriber" is the latest of them. The harness itself
carries one hologram above the table at 10 Hz in every configuration (a steady stream of moves to
time, as a human carrying one makes) and claims and releases another twice a second (the claim
latency, which includes the coordinator's 20 ms claim window). The exponent is the slope of the
log-log fit over the sweep's points.

Left out of every configuration: the alignment node (the headsets' worlds are `map`, the gateways
publish each head in `map`), the robots' cameras and the augmentation nodes, and the VPT region maps
(objects only, at 10 Hz): their costs grow with camera frames and sightings, not with H, R or N."""

OUTRO = """\
## How to read the limits

A budget is missed first where the live figure crosses it: VPT updates below 10 Hz for the least
served human (95% of it, for the edges of the window), or a move's p99 to every subscriber above one
headset frame (16.7 ms). The limit named is measured, not guessed: a node process at more than 85%
of one core is bound by that core (one Python process, one GIL); the whole run demanding more than
the machine's cores (the lockstep CPU of the same configuration, which is what it needs when nothing
waits) is bound by the cores; with neither, the time goes to queueing in the inboxes and the network.
On this machine every node, the simulated devices included, shares two cores with other people's
work: a deployment spreads them over a coordinator, robot laptops and headsets, so the lockstep costs
per node are the figures to plan with, and the crossing points say on how many cores."""


def bench_lines(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """``scale_*`` benchmark lines: each figure per configuration, with the
    exponent of its curve in that sweep."""
    out: list[dict[str, Any]] = []
    for sw in sweeps():
        for name, _, mode in COLUMNS:
            runs = _runs(results, sw.name, mode)
            if not runs:
                continue
            xs = [float(r["x"]) for r in runs]
            ys = [figure(r, name) for r in runs]
            fit = fit_exponent(xs, ys)
            for r, y in zip(runs, ys, strict=True):
                if y is None:
                    continue
                out.append(
                    {
                        "name": f"scale_{name.replace('.', '_').replace('-', '_')}",
                        "value": y,
                        "config": r["label"],
                        "mode": mode,
                        "sweep": sw.name,
                        "exponent": fit.exponent if fit else None,
                    }
                )
    return out
