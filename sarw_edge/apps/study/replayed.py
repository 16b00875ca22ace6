"""The study again, from its recordings alone (``sarw-edge sim study
--record DIR`` writes one MCAP per trial; ``sarw-edge sim figures --recordings
DIR`` draws the figures from them).

A trial is read back from the frames its game published: the referee's
events (the start, each hologram collected, the end and its time), the
first object-level VPT of each human (Fig. 5b), the true head positions of
the simulated humans and the poses of the robots (the trajectories of
Fig. 6), and the ownership grants and moves (claim conflicts, moves by
non-holders). The recording's metadata names the trial's group, index,
seed and scenario.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from sarw_edge.apps.study.study import GROUPS, PAPER, GroupStats, Trial, welch
from sarw_edge.errors import ConfigError, ProtocolError
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    Frame,
    GameEvent,
    HeadPose,
    HologramMove,
    HologramStates,
    OwnershipGrant,
    OwnershipRelease,
    RobotPose,
    VptObjects,
)
from sarw_edge.protocol.sample import decode_sample
from sarw_edge.recording.reader import Recording
from sarw_edge.recording.writer import ROLE_FRAME

#: the streams a trial is read from
_STREAMS = (
    "game.events",
    "human.vpt.objects",
    "sim.human",
    "robot.pose",
    "coord.ownership",
    "hologram.move",
    "holograms.state",
)


class _Reader:
    def __init__(self) -> None:
        self.events: list[dict[str, Any]] = []
        self.start_t: float | None = None
        self.first_vpt: dict[str, list[dict[str, Any]]] = {}
        self.traces: dict[str, list[tuple[float, float, float]]] = {}
        self.owners: dict[str, str] = {}
        self.conflicts = 0
        self.foreign_moves = 0
        self.end: GameEvent | None = None

    def _t(self, now: float) -> float:
        return round(now - (self.start_t if self.start_t is not None else 0.0), 3)

    def take(self, stream: str, frame: Frame, now: float) -> None:
        if isinstance(frame, GameEvent):
            if frame.kind == "start":
                self.start_t = now
            if frame.kind == "end":
                self.end = frame
            self.events.append(
                {
                    "t": self._t(now),
                    "kind": frame.kind,
                    "hologram_id": frame.hologram_id,
                    "agent_id": frame.agent_id,
                    "detail": frame.detail,
                    "value": frame.value,
                }
            )
        elif isinstance(frame, VptObjects):
            self.first_vpt.setdefault(
                frame.human_id,
                [
                    {
                        "hologram_id": o.hologram_id,
                        "cost": o.cost,
                        "occluded": o.occluded,
                        "in_fov": o.in_fov,
                        "visible_fraction": o.visible_fraction,
                    }
                    for o in frame.objects
                ],
            )
        elif isinstance(frame, HeadPose) and stream == "sim.human":
            x, y, _ = frame.pose.position
            self.traces.setdefault(f"human-{frame.human_id}", []).append((round(now, 2), round(x, 3), round(y, 3)))
        elif isinstance(frame, RobotPose):
            x, y, _ = frame.pose.position
            self.traces.setdefault(f"base-{frame.robot_id}", []).append((round(now, 2), round(x, 3), round(y, 3)))
        elif isinstance(frame, OwnershipGrant):
            old = self.owners.get(frame.hologram_id, "")
            if old and old != frame.agent_id:
                self.conflicts += 1
            self.owners[frame.hologram_id] = frame.agent_id
            self.events.append(
                {"t": self._t(now), "kind": "grant", "hologram_id": frame.hologram_id, "agent_id": frame.agent_id}
            )
        elif isinstance(frame, OwnershipRelease):
            self.owners.pop(frame.hologram_id, None)
            self.events.append(
                {
                    "t": self._t(now),
                    "kind": "release",
                    "hologram_id": frame.hologram_id,
                    "agent_id": frame.agent_id,
                    "detail": frame.reason,
                }
            )
        elif isinstance(frame, HologramStates):
            for s in frame.states:
                if s.owner:
                    self.owners[s.hologram_id] = s.owner
                else:
                    self.owners.pop(s.hologram_id, None)
        elif isinstance(frame, HologramMove) and self.owners.get(frame.hologram_id) != frame.agent_id:
            self.foreign_moves += 1


def trial_from_recording(path: str | Path) -> Trial:
    """One trial as its recording holds it."""
    rec = Recording(path)
    r = _Reader()
    for m in rec.messages(roles=(ROLE_FRAME,)):
        try:
            stream = keys.parse(m.topic).stream
        except ProtocolError:
            continue
        if stream not in _STREAMS:
            continue
        try:
            frame: Frame = decode_sample(m.topic, m.data)
        except ProtocolError:
            continue
        r.take(stream, frame, m.log_ns / 1e9)
    meta = rec.metadata
    if "group" not in meta:
        raise ConfigError(f"{path}: not a study trial's recording (no group in its metadata)", field="file")
    t = float(r.end.value) if r.end is not None else math.inf
    reason = r.end.detail if r.end is not None else "stalled"
    by = {e["hologram_id"]: e["agent_id"] for e in r.events if e["kind"] == "collected"}
    traces = {k: v[::2] for k, v in r.traces.items()}
    return Trial(
        meta["group"],
        int(meta.get("trial", 0)),
        int(meta.get("seed", 0)),
        t,
        reason,
        r.events,
        traces,
        r.first_vpt,
        {},
        by,
        r.conflicts,
        r.foreign_moves,
    )


def study_from_recordings(folder: str | Path) -> tuple[str, list[Trial], dict[str, Any]]:
    """(scenario, trials, results) of the recordings in ``folder``."""
    paths = sorted(Path(folder).glob("*.mcap"))
    if not paths:
        raise ConfigError(f"{folder}: no recordings (*.mcap)", field="recordings")
    trials = [trial_from_recording(p) for p in paths]
    scenario = Recording(paths[0])
    next(iter(scenario.messages(roles=(ROLE_FRAME,))), None)
    scenario_ref = scenario.metadata.get("scenario", "paper-1h1r")
    groups = {g: GroupStats.of([t.time_s for t in trials if t.group == g]) for g in GROUPS}
    tt, df, p = welch(groups["human"].times_s, groups["human_robot"].times_s)
    results: dict[str, Any] = {
        "groups": {g: vars(s) for g, s in groups.items()},
        "welch_t": tt,
        "welch_df": df,
        "p_value": p,
        "paper": PAPER,
        "scenario": scenario_ref,
        "trials_per_group": max((len([t for t in trials if t.group == g]) for g in GROUPS), default=0),
        "incomplete": [f"{t.group}/{t.index}: {t.reason}" for t in trials if t.reason != "complete"],
        "claim_conflicts": sum(t.conflicts for t in trials),
        "moves_by_non_holders": sum(t.foreign_moves for t in trials),
        "from_recordings": str(folder),
    }
    return scenario_ref, trials, results


def figures_from_recordings(folder: str | Path, out: str | Path) -> tuple[dict[str, Any], list[Path]]:
    """Draw the study's figures from its recordings into ``out``."""
    from sarw_edge.apps.study.figures import write_figures
    from sarw_edge.workspace.files import load_scenario

    scenario_ref, trials, results = study_from_recordings(folder)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return results, write_figures(out, load_scenario(scenario_ref), trials, results)
