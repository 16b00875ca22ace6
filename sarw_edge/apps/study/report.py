"""The sweep's statistics, figures and ``docs/study.md``.

Per cell: mean completion time with its 95% interval (Student's t on the
cell's trials, scipy), median, standard deviation. Per comparison: Welch's
two-sided t-test (unequal variances) and Hedges' g (Cohen's d with the
small-sample correction), the effect size in pooled standard deviations.

A game that ran out of time counts at the time limit (and is listed): left
out, it would flatter the cell.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from sarw_edge.apps.study.models import DEFAULT_MODEL, MODELS
from sarw_edge.apps.study.study import welch
from sarw_edge.apps.study.sweep import DEFAULT, DEFAULT_LEVEL, FACTORS, Cell

PAPER: dict[str, dict[str, float]] = {
    "human": {"mean_s": 202.0, "median_s": 206.0},
    "human_robot": {"mean_s": 135.0, "median_s": 134.0},
}


def times_of(records: list[dict[str, Any]], limit: float) -> list[float]:
    return [float(r["time_s"]) if r["time_s"] is not None else limit for r in records]


def summary(times: list[float]) -> dict[str, float]:
    """n, mean, 95% interval of the mean, median, std."""
    from scipy import stats

    a = np.asarray(times, dtype=np.float64)
    n = len(a)
    if n == 0:
        return {"n": 0, "mean": math.nan, "lo": math.nan, "hi": math.nan, "median": math.nan, "std": math.nan}
    mean = float(a.mean())
    sd = float(a.std(ddof=1)) if n > 1 else math.nan
    half = float(stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)) if n > 1 else math.nan
    return {"n": n, "mean": mean, "lo": mean - half, "hi": mean + half, "median": float(np.median(a)), "std": sd}


def hedges_g(a: list[float], b: list[float]) -> float:
    """Hedges' g of ``a`` against ``b`` (positive: ``a`` takes longer)."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    nx, ny = len(x), len(y)
    if nx < 2 or ny < 2:
        return math.nan
    sp = math.sqrt(((nx - 1) * x.var(ddof=1) + (ny - 1) * y.var(ddof=1)) / (nx + ny - 2))
    if sp == 0:
        return math.nan
    j = 1.0 - 3.0 / (4.0 * (nx + ny) - 9.0)
    return float(j * (x.mean() - y.mean()) / sp)


def compare(a: list[float], b: list[float]) -> dict[str, float]:
    t, df, p = welch(a, b)
    return {"t": t, "df": df, "p": p, "g": hedges_g(a, b)}


def _slug(name: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in name).strip("_").lower()


def _fmt(x: float, nd: int = 1) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.{nd}f}"


def _p(p: float) -> str:
    return "n/a" if not math.isfinite(p) else (f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}")


def write_figures(sweep: dict[str, Any], folder: Path, limit: float) -> dict[str, str]:
    """One figure per factor: mean and 95% interval per level, the default
    highlighted, the paper's two group means as lines. Returns factor -> file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    recs = sweep["records"]
    cells = [Cell(**{k: v for k, v in c.items() if k != "key"}) for c in sweep["cells"]]
    out = {}
    for factor in FACTORS:
        levels = [(DEFAULT_LEVEL[factor], DEFAULT)] + [(c.level, c) for c in cells if c.factor == factor]
        if len(levels) < 2 or any(c.key not in recs for _, c in levels):
            continue
        fig, ax = plt.subplots(figsize=(5.5, 3.4))
        for i, (_name, c) in enumerate(levels):
            s = summary(times_of(recs[c.key], limit))
            err = [[s["mean"] - s["lo"]], [s["hi"] - s["mean"]]] if s["n"] > 1 else None
            ax.errorbar([i], [s["mean"]], yerr=err, fmt="o", color="C3" if c is DEFAULT else "C0", capsize=4)
            ts = times_of(recs[c.key], limit)
            ax.plot([i] * len(ts), ts, ".", color="0.6", ms=3, zorder=0)
        ax.axhline(PAPER["human_robot"]["mean_s"], ls="--", color="C2", lw=1, label="paper, Human+Robot (135 s)")
        ax.axhline(PAPER["human"]["mean_s"], ls=":", color="C1", lw=1, label="paper, Human (202 s)")
        ax.set_xticks(range(len(levels)), [n for n, _ in levels], rotation=20, fontsize=8)
        ax.set_xlabel(factor)
        ax.set_ylabel("completion time (s)")
        ax.set_title(f"{factor}: mean and 95% interval (red: default)", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        fig.tight_layout()
        name = f"sweep_{_slug(factor)}.png"
        fig.savefig(folder / name, dpi=110)
        plt.close(fig)
        out[factor] = name
    return out


def _row(label: str, s: dict[str, float], extra: str = "") -> str:
    ci = f"{_fmt(s['lo'])} - {_fmt(s['hi'])}"
    return f"| {label} | {s['n']} | {_fmt(s['mean'])} | {ci} | {_fmt(s['median'])} | {_fmt(s['std'])} |{extra}"


def report(sweep: dict[str, Any], figures: dict[str, str], fig_dir: str, limit: float, command: str) -> str:
    """``docs/study.md`` as text."""
    recs = sweep["records"]
    cells = [Cell(**{k: v for k, v in c.items() if k != "key"}) for c in sweep["cells"]]
    by_key = {c.key: c for c in cells}
    T = {k: times_of(v, limit) for k, v in recs.items()}
    human = next((c for c in cells if c.factor == "robots" and c.robots == 0), None)
    d = T.get(DEFAULT.key, [])
    h = T.get(human.key, []) if human else []
    sd, sh = summary(d), summary(h)
    L: list[str] = []
    a = L.append
    a("# The study: our model of the paper's system beside the paper")
    a("")
    a(f"Generated by `{command}` (every number and figure below comes from its cached games; the sweep")
    a(f"behind it: seed {sweep['seed']}, {sweep['trials']} trials per cell, {len(recs)} cells). Do not edit by hand.")
    a("")
    a("## The paper's table beside ours")
    a("")
    a("Completion time of the resource-collection game (seconds). Paper: N = 10 per group, mean / median only")
    a('(its "t(19) = 1.0, p = 0.028" do not agree with each other, so we compare against its means). Ours: the')
    a("Human group is the sweep's cell without a robot; each model's Human+Robot group its cell with the")
    a("paper's one robot. Welch's two-sided test and Hedges' g compare each model's Human+Robot group with")
    a("the Human group (g < 0: the robot's group is faster).")
    a("")
    a("| group | n | mean | 95% interval | median | std | paper mean / median | Welch t (df), p | g |")
    a("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    if h:
        a(_row("Human", sh, " 202 / 206 | | |"))
    for m in [DEFAULT_MODEL] + [m for m in MODELS if m != DEFAULT_MODEL]:
        c = DEFAULT if m == DEFAULT_MODEL else next((x for x in cells if x.model == m), None)
        if c is None or c.key not in T:
            continue
        s = summary(T[c.key])
        cmp = compare(T[c.key], h) if h else {"t": math.nan, "df": math.nan, "p": math.nan, "g": math.nan}
        tag = " (default)" if m == DEFAULT_MODEL else ""
        a(
            _row(f"Human+Robot, {m}{tag}", s, " 135 / 134 |")
            + f" {_fmt(cmp['t'], 2)} ({_fmt(cmp['df'])}), {_p(cmp['p'])} | {_fmt(cmp['g'], 2)} |"
        )
    a("")
    a("The models (`--robot-model`, `sarw_edge/apps/study/models.py`):")
    a("")
    for rm in MODELS.values():
        a(f"* `{rm.name}`: {rm.description}.")
    a("")
    ratio = sd["mean"] / sh["mean"] if h and d else math.nan
    a(
        f"Ratio of the group means, Human+Robot over Human: ours (default) {_fmt(ratio, 2)}, the paper's "
        f"{135 / 202:.2f}."
    )
    a("")
    a("## Where our default disagrees with the paper, and which assumptions would explain it")
    a("")
    a(_disagreement(sd, sh, T, cells))
    a("")
    a("## Sensitivity: one factor at a time around the default")
    a("")
    a("Each row changes one thing of the default cell (the paper's game, the default model). Welch and g")
    a("compare the row with the default cell (g > 0: slower than the default).")
    a("")
    a("| factor | level | n | mean | 95% interval | median | std | vs default: Welch t (df), p | g | incomplete |")
    a("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for factor in FACTORS:
        rows = [c for c in cells if c.factor == factor and c.key in T]
        if not rows:
            continue
        s = summary(d)
        a(
            f"| {factor} | {DEFAULT_LEVEL[factor]} (default) | {s['n']} | {_fmt(s['mean'])} | "
            f"{_fmt(s['lo'])} - {_fmt(s['hi'])} | {_fmt(s['median'])} | {_fmt(s['std'])} | | | "
            f"{_incomplete(recs.get(DEFAULT.key, []))} |"
        )
        for c in rows:
            s = summary(T[c.key])
            cmp = compare(T[c.key], d)
            a(
                f"| {factor} | {c.level} | {s['n']} | {_fmt(s['mean'])} | {_fmt(s['lo'])} - {_fmt(s['hi'])} | "
                f"{_fmt(s['median'])} | {_fmt(s['std'])} | {_fmt(cmp['t'], 2)} ({_fmt(cmp['df'])}), "
                f"{_p(cmp['p'])} | {_fmt(cmp['g'], 2)} | {_incomplete(recs[c.key])} |"
            )
    a("")
    a("## Figures")
    a("")
    for factor, name in figures.items():
        a(f"![{factor}]({fig_dir}/{name})")
        a("")
    a("## What the robot did")
    a("")
    for key in [DEFAULT.key] + [c.key for c in cells if c.model != DEFAULT_MODEL]:
        if key not in recs:
            continue
        rs = recs[key]
        handed = sum(len(r["handed_over"]) for r in rs)
        itself = sum(len(r["collected_by_robot"]) for r in rs)
        name = by_key[key].model if key in by_key else key
        a(
            f"* `{name}`: {handed} holograms handed over to the human and {itself} put on the table by the "
            f"robot itself in {len(rs)} games; claim conflicts {sum(r['conflicts'] for r in rs)}, moves by "
            f"non-holders {sum(r['foreign_moves'] for r in rs)}."
        )
    a("")
    a(ASSUMPTIONS)
    return "\n".join(L) + "\n"


def _incomplete(rs: list[dict[str, Any]]) -> str:
    bad = [r for r in rs if r["reason"] != "complete"]
    return str(len(bad)) if bad else "0"


def _model_time(T: dict[str, list[float]], cells: list[Cell], model: str) -> float:
    c = next((x for x in cells if x.model == model), None)
    return summary(T[c.key])["mean"] if c is not None and c.key in T else math.nan


def _disagreement(sd: dict[str, float], sh: dict[str, float], T: dict[str, list[float]], cells: list[Cell]) -> str:
    lines = []
    verdict = {}
    for label, s, paper, med in (("Human", sh, 202.0, 206.0), ("Human+Robot", sd, 135.0, 134.0)):
        if s["n"] == 0:
            continue
        inside = s["lo"] <= paper <= s["hi"]
        where = "inside" if inside else ("below" if s["hi"] < paper else "above")
        verdict[label] = where
        lines.append(
            f"* **{label}**: the paper's mean {paper:.0f} s is {where} our 95% interval "
            f"({_fmt(s['lo'])} - {_fmt(s['hi'])} s, mean {_fmt(s['mean'])} s); its median {med:.0f} s, ours "
            f"{_fmt(s['median'])} s."
        )
    if sd["n"]:
        parts = []
        for m, what in (
            ("paper-ideal-traits", "the navigation stack's speed, accelerations, delays and dwells"),
            ("paper-table", "the hand-over (the human carrying what the robot brings, instead of the robot)"),
            ("paper-rule", "the prototype's rule (leaving easy holograms to the human)"),
        ):
            mt = _model_time(T, cells, m)
            if math.isfinite(mt):
                parts.append(f"{what}: {_fmt(sd['mean'] - mt)} s (`{m}`: {_fmt(mt)} s)")
        if parts:
            lines.append(
                "* What each assumption of the default costs the Human+Robot group (the default's mean minus "
                "the mean of the model without it; negative: the assumption saves time): " + "; ".join(parts) + "."
            )
    hr = verdict.get("Human+Robot")
    if hr == "below":
        lines.append(
            "* Our Human+Robot group is faster than the paper's. The assumptions that would explain it, most "
            "likely first: (1) the simulated human's search is systematic and its memory perfect (it never "
            "looks at the same place twice, never forgets a hologram it saw, never hesitates over the "
            "HoloLens gestures beyond the grab and release times); that the Human group agrees with the paper "
            "says these errors cancel or are small when the human does everything, not that they are small "
            "when a robot takes the hardest holograms away; (2) the robot never fails: "
            "no lost localisation, no failed or repeated pick, no recovery behaviour of move_base, no "
            "operator; (3) the hand-over costs the human only a walk of a metre or two and a grab, where a "
            "participant meeting a robot for the first time may wait for it, or watch it."
        )
    elif hr == "above":
        lines.append(
            "* Our Human+Robot group is slower than the paper's. The assumptions that would explain it: the "
            "simulated human interrupts its own search for every hand-over and walks up to the robot, and "
            "the robot waits for a VPT and for its dwell before every pick and offer."
        )
    elif hr == "inside":
        lines.append(
            "* The paper's Human+Robot mean lies within our interval: the default model is consistent with the "
            "paper's group mean, within what ten trials can tell."
        )
    return "\n".join(lines)


ASSUMPTIONS = """## The model's assumptions (every parameter: a cited figure or a modelling choice)

* The human's traits: `sarw_edge/sim/traits.py` (first table: walking speed, head-turn rate, stature,
  grab and release times, reaction time, each from a published figure, drawn per trial). The search
  behaviour (scan pattern, where to look next, remembering every hologram seen) is a modelling choice
  (`sarw_edge/sim/human.py`).
* The robot's traits: the same file (second table): the Kobuki's limits, the TurtleBot2 navigation
  package's local planner and move_base parameters (speed, acceleration, rotation, goal tolerances,
  planner and controller frequency), the velocity smoother's acceleration limit, localisation error in
  a prebuilt map (approximate), and the dwell before a pick, a drop or an offer (a modelling choice).
* The hand-over: the robot drives to within 1 m of the nearest human (Hall's personal distance, a
  modelling choice), turns to face them, dwells, offers; the human, when not carrying, walks up to the
  robot, grabs it (their grab time) and accepts; ownership passes by the coordinator's atomic transfer.
  An offer not taken in 60 s is withdrawn and the robot takes the hologram to the table (a modelling
  choice).
* The prototype's rule: only holograms occluded for the humans, or at a cost of at least 0.5 (90
  degrees from the gaze: beyond a head turn, `sarw_edge/planning/priority.py`), the nearest of the
  hardest class. The robot decides only once it has a VPT of some human.
* Bodies: humans and robots keep the sum of their radii plus a margin for the other's motion since it
  was seen; a blocked human waits 1 s, then walks around (modelling choices).
* Nothing was tuned to the paper's numbers: no parameter was chosen after seeing a completion time.
"""
