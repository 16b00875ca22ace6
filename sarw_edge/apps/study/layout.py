"""Which nodes a simulated game runs, with their parameters: one function
for the lockstep study and for device files (``sarw-edge sim device``).

Rates are the study's by default (low: fast and still faithful, since the
human moves at most 1.36 m/s and turns at most 90 deg/s, so 5 Hz steps are
at most 0.27 m and 18 deg, less than the FoV's 30 deg width). The live
device file raises them.

Each node's parameters are made with its kind's own parameters dataclass
(:func:`params_of`), so a field the kind renames fails here and under mypy,
not when the node starts.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any, ParamSpec

from sarw_edge.geometry import quat_from_yaw
from sarw_edge.kinds.alignment import AlignmentParams
from sarw_edge.kinds.coordinator import CoordinatorParams, PreloadHologram
from sarw_edge.kinds.game_referee import GameRefereeParams
from sarw_edge.kinds.sim_headset import SimHeadsetParams
from sarw_edge.kinds.sim_human import SimHumanParams
from sarw_edge.kinds.sim_robot import SimRobotParams
from sarw_edge.kinds.vpt_worker import VptWorkerParams
from sarw_edge.robot import RobotAgentParams
from sarw_edge.workspace.scenario import Scenario


@dataclass(frozen=True)
class Rates:
    """Per-node rates in Hz (0: off)."""

    human_hz: float = 5.0
    headset_hz: float = 5.0
    vpt_objects_hz: float = 2.0
    vpt_regions_hz: float = 0.0
    vpt_resolution: float = 0.2
    agent_hz: float = 5.0
    base_hz: float = 10.0
    pose_hz: float = 5.0
    camera_hz: float = 0.0
    keypoints_hz: float = 0.0
    coordinator_tick_hz: float = 10.0
    move_hz: float = 5.0
    referee_hz: float = 2.0


STUDY_RATES = Rates()
LIVE_RATES = Rates(
    human_hz=10.0,
    headset_hz=10.0,
    vpt_objects_hz=5.0,
    vpt_regions_hz=0.5,
    vpt_resolution=0.2,
    agent_hz=5.0,
    base_hz=20.0,
    pose_hz=10.0,
    camera_hz=1.0,
    keypoints_hz=5.0,
    coordinator_tick_hz=50.0,
    move_hz=10.0,
    referee_hz=2.0,
)


#: the Kinect on the TurtleBot2, tilted up 11.5 deg to see standing people's heads
CAMERA_MOUNT = (0.10, 0.0, 0.50, 0.0, -0.2, 0.0)


@dataclass(frozen=True)
class NodeSpec:
    kind: str
    id: str
    params: dict[str, Any]


P = ParamSpec("P")


def params_of(cls: Callable[P, object], *args: P.args, **fields: P.kwargs) -> dict[str, Any]:
    """``cls(**fields)``, a node kind's parameters (so a field it does not
    have fails here, and under mypy), as the mapping a node spec carries: the
    fields given, in their order, as plain data (enums as their values,
    tuples as lists, nested dataclasses as mappings)."""
    if args:
        raise TypeError("params_of: fields are given by name")
    p = cls(*args, **fields)
    return {k: _plain(getattr(p, k)) for k in fields}


def _plain(v: Any) -> Any:
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, Enum):
        return v.value
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


def game_nodes(
    scenario: Scenario,
    scenario_ref: str,
    rates: Rates = STUDY_RATES,
    aligned_headsets: bool = True,
    referee: bool = True,
    print_progress: bool = False,
    time_limit_s: float = 900.0,
    finish: bool = False,
    camera_mount: tuple[float, ...] = CAMERA_MOUNT,
    agent_params: dict[str, Any] | None = None,
    robot_params: dict[str, tuple[dict[str, Any], dict[str, Any]]] | None = None,
    human_params: dict[str, Any] | None = None,
    headset: str = "",
    referee_params: dict[str, Any] | None = None,
) -> list[NodeSpec]:
    """The nodes of one game. ``scenario_ref`` is how nodes load the scenario
    (a built-in name or a path). ``aligned_headsets``: the headsets publish
    ``head_map`` themselves (no alignment node); otherwise the ``alignment``
    node estimates each headset's ``T_map_holo`` from the robots' sightings
    (keypoints at ``rates.keypoints_hz``, at least 5 Hz). ``robot_params``:
    robot id -> (robot agent, simulated base) parameters of the robot model
    (:mod:`sarw_edge.apps.study.models`); ``human_params`` go to every
    simulated human; ``headset`` (``hololens1``/``hololens2``, "" the nodes'
    default) to the humans and the VPT worker; ``agent_params`` and
    ``referee_params`` override the robot agents' and the referee's parameters
    last."""
    extra_h = dict(human_params or {})
    extra_v: dict[str, Any] = {}
    if headset:
        extra_h["headset"] = extra_v["headset"] = headset
    out = [_coordinator(scenario, rates)]
    if scenario.robots and not aligned_headsets:
        out.append(NodeSpec("alignment", "alignment", params_of(AlignmentParams, camera_mount=list(camera_mount))))
    if scenario.robots:
        out.append(_vpt_worker(rates, extra_v))
    for h in scenario.humans:
        out += _human(h.id, scenario_ref, rates, aligned_headsets, extra_h)
    for r in scenario.robots:
        agent_extra, base_extra = (robot_params or {}).get(r.id, ({}, {}))
        base, agent = _robot(r.id, scenario_ref, rates, aligned_headsets, camera_mount, referee)
        out.append(NodeSpec("sim-robot", f"base-{r.id}", base | base_extra))
        out.append(NodeSpec("robot-agent", f"agent-{r.id}", agent | agent_extra | (agent_params or {})))
    if referee:
        out.append(_referee(scenario_ref, rates, print_progress, finish, time_limit_s, referee_params or {}))
    return out


def _coordinator(scenario: Scenario, rates: Rates) -> NodeSpec:
    """The coordinator, the scenario's holograms preloaded at their start poses."""
    holograms = []
    for h in scenario.holograms:
        x, y, z, w = (float(q) for q in quat_from_yaw(math.radians(h.yaw_deg)))
        holograms.append(PreloadHologram(h.id, h.model, h.position, (x, y, z, w)))
    params = params_of(CoordinatorParams, holograms=holograms, tick_hz=rates.coordinator_tick_hz, keepalive_hz=0.5)
    return NodeSpec("coordinator", "coordinator", params)


def _vpt_worker(rates: Rates, extra: dict[str, Any]) -> NodeSpec:
    params = params_of(
        VptWorkerParams,
        objects_hz=rates.vpt_objects_hz,
        regions_hz=rates.vpt_regions_hz,
        resolution=rates.vpt_resolution,
        samples=32,
    )
    return NodeSpec("vpt-worker", "vpt", params | extra)


def _human(human_id: str, scenario_ref: str, rates: Rates, aligned: bool, extra: dict[str, Any]) -> list[NodeSpec]:
    """A human's simulated headset (publishing ``head_map`` when ``aligned``) and the human."""
    headset = params_of(
        SimHeadsetParams, human_id=human_id, scenario=scenario_ref, rate_hz=rates.headset_hz, publish_map=aligned
    )
    human = params_of(SimHumanParams, human_id=human_id, scenario=scenario_ref, rate_hz=rates.human_hz)
    return [
        NodeSpec("sim-headset", f"headset-{human_id}", headset),
        NodeSpec("sim-human", f"human-{human_id}", human | extra),
    ]


def _robot(
    robot_id: str, scenario_ref: str, rates: Rates, aligned: bool, camera_mount: tuple[float, ...], referee: bool
) -> tuple[dict[str, Any], dict[str, Any]]:
    """A robot's simulated base (sighting heads at 5 Hz at least for the
    alignment node, unless ``aligned``) and its agent (waiting for the
    ``referee``'s start when there is one): their parameters."""
    base = params_of(
        SimRobotParams,
        robot_id=robot_id,
        scenario=scenario_ref,
        rate_hz=rates.base_hz,
        pose_hz=rates.pose_hz,
        camera_hz=rates.camera_hz,
        keypoints_hz=rates.keypoints_hz if aligned else max(rates.keypoints_hz, 5.0),
        camera_mount=list(camera_mount),
    )
    agent = params_of(
        RobotAgentParams,
        robot_id=robot_id,
        map=scenario_ref,
        rate_hz=rates.agent_hz,
        move_hz=rates.move_hz,
        wait_for_start=referee,
    )
    return base, agent


def _referee(
    scenario_ref: str, rates: Rates, print_progress: bool, finish: bool, time_limit_s: float, extra: dict[str, Any]
) -> NodeSpec:
    params = params_of(
        GameRefereeParams,
        game=scenario_ref,
        rate_hz=rates.referee_hz,
        print_progress=print_progress,
        finish=finish,
        time_limit_s=time_limit_s,
    )
    return NodeSpec("game-referee", "referee", params | extra)


def device_file(
    scenario: Scenario,
    scenario_ref: str,
    rates: Rates = LIVE_RATES,
    listen: str = "tcp/127.0.0.1:7447",
    workspace: str = "sim",
    alignment: bool = True,
    time_limit_s: float = 300.0,
) -> dict[str, Any]:
    """A device file (as a mapping, for YAML) that plays one game of
    ``scenario`` live: every node of :func:`game_nodes`, the referee printing
    progress and stopping the device when the game ends."""
    nodes = []
    for spec in game_nodes(
        scenario,
        scenario_ref,
        rates,
        aligned_headsets=not alignment,
        print_progress=True,
        time_limit_s=time_limit_s,
        finish=True,
    ):
        entry: dict[str, Any] = {"id": spec.id, "kind": spec.kind, "params": spec.params}
        if spec.kind == "vpt-worker":
            entry["replicas"] = 1
        if spec.kind == "game-referee":
            entry["restart"] = "never"
            entry["stop_device_on_exit"] = True
        nodes.append(entry)
    return {"workspace": workspace, "device": "sim-laptop", "zenoh": {"listen": [listen]}, "nodes": nodes}
