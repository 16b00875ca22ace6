"""The study's figures, as PNG (matplotlib, Agg backend; the ``study`` extra):

* ``fig5b_costs.png`` — the human's cost of seeing each hologram at the
  start, as the robot's VPT estimated it (the paper's Fig. 5b); occluded
  holograms hatched;
* ``fig7_times.png`` — box plot of the completion times of both groups with
  every trial as a point (the paper's Fig. 7), the paper's means marked;
* ``fig6_map.png`` — a top-down map of the room: the human's scene regions
  at the start (focus, transition, blocked; the paper's Fig. 2e), the
  furniture, the holograms, and the trajectories of one Human+Robot trial
  (Fig. 6).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sarw_edge.errors import ConfigError
from sarw_edge.workspace.scenario import Scenario
from sarw_edge.workspace.world import World, footprint

if TYPE_CHECKING:
    from sarw_edge.apps.study.study import Trial


def pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend; matplotlib comes with the
    ``study`` extra (``pip install 'sarw-edge[study]'``), not the runtime."""
    try:
        import matplotlib
    except ImportError:
        raise ConfigError(
            "the study's figures need matplotlib, which the runtime does not install: "
            "pip install 'sarw-edge[study]' (or '.[study]' in a checkout), or pass --no-figures",
            field="figures",
        ) from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def trial_label(trial: Trial) -> str:
    """``Human+Robot trial 1 (seed 123)``: which game a figure draws."""
    group = {"human": "Human", "human_robot": "Human+Robot"}.get(trial.group, trial.group)
    return f"{group} trial {trial.index + 1} (seed {trial.seed})"


def fig_costs(path: Path, costs: list[dict[str, Any]], title: str = "") -> None:
    """The paper's Fig. 5b: each hologram's cost for the human at the start."""
    plt = pyplot()
    from matplotlib.patches import Patch

    fig, ax = plt.subplots(figsize=(6, 3.6))
    names = [c["hologram_id"] for c in costs]
    vals = [c["cost"] for c in costs]
    bars = ax.bar(names, vals, color=[_OCCLUDED if c["occluded"] else _VISIBLE for c in costs])
    for b, c in zip(bars, costs, strict=True):
        if c["occluded"]:
            b.set_hatch("//")
    ax.set_xlabel("hologram")
    ax.set_ylabel("cost (viewing angle / \u03c0, 0 to 1)")
    ax.set_ylim(0, 1)
    ax.legend(
        handles=[Patch(color=_VISIBLE, label="in sight"), Patch(facecolor=_OCCLUDED, hatch="//", label="occluded")],
        loc="best",
        fontsize=8,
    )
    ax.set_title("The human's cost of seeing each hologram at the start" + (f"\n{title}" if title else ""), fontsize=9)
    ax.tick_params(axis="x", rotation=30)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


_VISIBLE, _OCCLUDED = "#4a7fb5", "#c44e52"


def fig_times(path: Path, results: dict[str, Any]) -> None:
    plt = pyplot()
    g = results["groups"]
    data = [g["human"]["times_s"], g["human_robot"]["times_s"]]
    fig, ax = plt.subplots(figsize=(4.5, 4))
    ax.boxplot(data, tick_labels=["Human", "Human+Robot"], showfliers=False)
    rng = np.random.default_rng(0)
    for i, d in enumerate(data):
        ax.scatter(np.full(len(d), i + 1) + rng.uniform(-0.08, 0.08, len(d)), d, s=14, color="k", zorder=3)
    paper = results["paper"]
    ax.scatter(
        [1, 2],
        [paper["human"]["mean_s"], paper["human_robot"]["mean_s"]],
        marker="x",
        color="#c44e52",
        zorder=4,
        label="paper mean",
    )
    ax.set_ylabel("completion time (s)")
    seed = f", seed {results['seed']}" if "seed" in results else ""  # figures from recordings know no seed
    ax.set_xlabel(f"group ({results['trials_per_group']} trials each{seed})")
    ax.set_title(f"Completion times; Welch's two-sided p = {results['p_value']:.3g}", fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def start_regions(world: World, resolution: float = 0.1) -> tuple[np.ndarray, tuple[float, float]]:
    """The first human's scene regions at the start near the floor (the
    voxel layer 10-20 cm up, where most holograms lie), from its true eye
    (the VPT core), and the grid's origin."""
    from sarw_edge.sim.eyes import Eyes
    from sarw_edge.sim.human import yaw_pitch_matrix
    from sarw_edge.sim.traits import HumanTraits
    from sarw_edge.vpt.regions import RegionMap, VoxelGrid

    eyes = Eyes(world, resolution=0.5)
    h = world.scenario.humans[0]
    r = world.scenario.room
    grid = VoxelGrid.covering((r.xmin, r.ymin, 0.02), (r.xmax, r.ymax, r.height), resolution)
    rm = RegionMap(grid, eyes.scene)
    rm.set_holograms(eyes.holograms({hid: world.start_pose(hid) for hid in world.models}))
    eye = np.array([h.start[0], h.start[1], HumanTraits().eye_height])
    reg = rm.update(eye, yaw_pitch_matrix(math.radians(h.yaw_deg), math.radians(-12.0)))
    k = max(0, min(reg.grid.shape[2] - 1, int((0.15 - 0.02) / resolution)))
    return np.asarray(reg.grid[:, :, k]), (r.xmin, r.ymin)


#: RegionCode's colours: 0 unknown, 1 focus, 2 transition, 3 blocked, 4 occupied
_REGIONS = [
    ("#ffffff", "unknown"),
    ("#f5d94a", "focus (in the field of view)"),
    ("#a8d8f0", "transition (a head turn away)"),
    ("#2b4c8c", "blocked (the body must move)"),
    ("#777777", "occupied (a real surface)"),
]
_HUMAN, _ROBOT, _HOLO = "#d62728", "#2ca02c", "#2ca02c"
#: where a hologram's label may go, in points from its marker, in order of preference
_LABEL_SPOTS = [(8, 5), (8, -12), (-8, 5), (-8, -12), (0, 11), (0, -18), (12, -3), (-12, -3), (0, 22), (0, -29)]
_DPI = 120


def _place(make: Callable[[Any], Any], spots: list[Any], taken: list[Any], renderer: Any) -> Any:
    """The first of ``make(spot)`` for ``spots`` whose box overlaps nothing in
    ``taken`` (the first spot, on a white box, when none is free); its box
    joins ``taken``."""
    for spot in spots:
        text = make(spot)
        box = text.get_window_extent(renderer).expanded(1.06, 1.15)
        if not any(box.overlaps(t) for t in taken):
            taken.append(box)
            return text
        text.remove()
    text = make(spots[0])
    text.set_bbox({"fc": "white", "ec": "none", "pad": 0.5})
    taken.append(text.get_window_extent(renderer))
    return text


def _name_at(ax: Any, x: float, name: str, spot: tuple[float, str]) -> Any:
    return ax.text(x, spot[0], name, ha="center", va=spot[1], fontsize=7, style="italic")


def _label_at(ax: Any, xy: tuple[float, ...], name: str, d: tuple[int, int]) -> Any:
    ha = "left" if d[0] > 0 else "right" if d[0] < 0 else "center"
    return ax.annotate(name, xy, xytext=d, textcoords="offset points", fontsize=7, ha=ha, zorder=7)


def fig_map(path: Path, scenario: Scenario, trial: Trial | None) -> list[Any]:
    """The paper's Fig. 6: a top-down map of the room (metres in ``map``) with
    the first human's regions at the start, the furniture, the holograms and,
    for ``trial``, every trajectory. Returns the map's text labels: they are
    placed off each other and off the hologram markers (the tests check)."""
    plt = pyplot()
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle
    from matplotlib.transforms import Bbox

    world = World.build(scenario)
    floor, _origin = start_regions(world)
    r = scenario.room
    fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=_DPI)
    cmap = ListedColormap([c for c, _ in _REGIONS])
    ax.imshow(floor.T, origin="lower", extent=(r.xmin, r.xmax, r.ymin, r.ymax), cmap=cmap, vmin=0, vmax=4, alpha=0.75)
    ax.set_xlim(r.xmin, r.xmax)
    ax.set_ylim(r.ymin, r.ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, map)")
    ax.set_ylabel("y (m, map)")
    for f in scenario.furniture:
        x0, y0, x1, y1 = footprint(f)
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="k", lw=1.5))
    for h in scenario.holograms:
        ax.scatter([h.position[0]], [h.position[1]], marker="*", s=120, color=_HOLO, edgecolor="k", zorder=5)
    legend: list[Any] = [
        Line2D([], [], marker="*", ls="", ms=11, color=_HOLO, mec="k", label="hologram at the start"),
        Patch(fill=False, edgecolor="k", lw=1.5, label="furniture: floor footprint, name in italics"),
        Line2D([], [], marker=r"$\rightarrow$", ls="", ms=12, color=_HUMAN, label="human at the start, facing"),
    ]
    if trial is not None:
        for nid, tr in sorted(trial.traces.items()):
            a = np.asarray(tr)
            if len(a) == 0:
                continue
            human = nid.startswith("human")
            c = _HUMAN if human else _ROBOT
            who = f"human {nid.removeprefix('human-')}" if human else f"robot {nid.removeprefix('base-')}"
            ax.plot(a[:, 1], a[:, 2], "-", color=c, lw=1.2)
            ax.scatter([a[0, 1]], [a[0, 2]], color=c, s=30, zorder=6)
            legend.append(Line2D([], [], color=c, lw=1.2, marker="o", ms=5, label=f"{who}: path, from the dot"))
    for hs in scenario.humans:
        yaw = math.radians(hs.yaw_deg)
        ax.arrow(hs.start[0], hs.start[1], 0.6 * math.cos(yaw), 0.6 * math.sin(yaw), width=0.03, color=_HUMAN)
    seen = set(np.unique(floor).astype(int).tolist())
    legend += [Patch(color=c, alpha=0.75, label=name) for k, (c, name) in enumerate(_REGIONS) if k and k in seen]
    ax.legend(handles=legend, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, fontsize=7, frameon=False)
    what = trial_label(trial) if trial is not None else "no trial"
    ax.set_title(f"{scenario.name}: {what}\nregions 10-20 cm above the floor at the start", fontsize=9)
    fig.tight_layout()
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    # the markers are obstacles for every label; furniture names first, then hologram labels
    half = 0.5 * math.sqrt(120) * _DPI / 72.0
    taken: list[Any] = []
    for h in scenario.holograms:
        cx, cy = ax.transData.transform((h.position[0], h.position[1]))
        taken.append(Bbox.from_bounds(cx - half, cy - half, 2 * half, 2 * half))
    texts = []
    for f in scenario.furniture:
        x0, y0, x1, y1 = footprint(f)
        spots = [(y1 - 0.05, "top"), (y0 - 0.05, "top"), (y1 + 0.05, "bottom"), (y0 + 0.05, "bottom")]
        texts.append(_place(partial(_name_at, ax, (x0 + x1) / 2, f.name), spots, taken, renderer))
    for h in scenario.holograms:
        texts.append(_place(partial(_label_at, ax, h.position[:2], h.id), _LABEL_SPOTS, taken, renderer))
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return texts


def write_figures(out: Path, scenario: Scenario, trials: list[Trial], results: dict[str, Any]) -> list[Path]:
    paths = []
    hr = [t for t in trials if t.group == "human_robot"]
    first = next((t for t in hr if t.first_vpt), None)
    if first is not None:
        hid = sorted(first.first_vpt)[0]
        p = out / "fig5b_costs.png"
        fig_costs(p, first.first_vpt[hid], f"human {hid}, {trial_label(first)}")
        paths.append(p)
    p = out / "fig7_times.png"
    fig_times(p, results)
    paths.append(p)
    p = out / "fig6_map.png"
    fig_map(p, scenario, hr[0] if hr else None)
    paths.append(p)
    return paths
