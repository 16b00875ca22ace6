"""Which nodes a simulated game runs, with their parameters: one function
for the lockstep study and for device files (``sarw-edge sim device``).

Rates are the study's by default (low: fast and still faithful, since the
human moves at most 1.36 m/s and turns at most 90 deg/s, so 5 Hz steps are
at most 0.27 m and 18 deg, less than the FoV's 30 deg width). The live
device file raises them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sarw_edge.geometry import quat_from_yaw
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
    holos = [
        {
            "id": h.id,
            "model": h.model,
            "position": list(h.position),
            "orientation": list(map(float, quat_from_yaw(math.radians(h.yaw_deg)))),
        }
        for h in scenario.holograms
    ]
    out = [
        NodeSpec(
            "coordinator",
            "coordinator",
            {"holograms": holos, "tick_hz": rates.coordinator_tick_hz, "keepalive_hz": 0.5},
        )
    ]
    if scenario.robots and not aligned_headsets:
        out.append(NodeSpec("alignment", "alignment", {"camera_mount": list(camera_mount)}))
    if scenario.robots:
        out.append(
            NodeSpec(
                "vpt-worker",
                "vpt",
                {
                    "objects_hz": rates.vpt_objects_hz,
                    "regions_hz": rates.vpt_regions_hz,
                    "resolution": rates.vpt_resolution,
                    "samples": 32,
                    **extra_v,
                },
            )
        )
    for h in scenario.humans:
        out.append(
            NodeSpec(
                "sim-headset",
                f"headset-{h.id}",
                {
                    "human_id": h.id,
                    "scenario": scenario_ref,
                    "rate_hz": rates.headset_hz,
                    "publish_map": aligned_headsets,
                },
            )
        )
        out.append(
            NodeSpec(
                "sim-human",
                f"human-{h.id}",
                {"human_id": h.id, "scenario": scenario_ref, "rate_hz": rates.human_hz, **extra_h},
            )
        )
    for r in scenario.robots:
        agent_extra, base_extra = (robot_params or {}).get(r.id, ({}, {}))
        out.append(
            NodeSpec(
                "sim-robot",
                f"base-{r.id}",
                {
                    "robot_id": r.id,
                    "scenario": scenario_ref,
                    "rate_hz": rates.base_hz,
                    "pose_hz": rates.pose_hz,
                    "camera_hz": rates.camera_hz,
                    "keypoints_hz": rates.keypoints_hz if aligned_headsets else max(rates.keypoints_hz, 5.0),
                    "camera_mount": list(camera_mount),
                    **base_extra,
                },
            )
        )
        out.append(
            NodeSpec(
                "robot-agent",
                f"agent-{r.id}",
                {
                    "robot_id": r.id,
                    "map": scenario_ref,
                    "rate_hz": rates.agent_hz,
                    "move_hz": rates.move_hz,
                    "wait_for_start": referee,
                    **agent_extra,
                    **(agent_params or {}),
                },
            )
        )
    if referee:
        out.append(
            NodeSpec(
                "game-referee",
                "referee",
                {
                    "game": scenario_ref,
                    "rate_hz": rates.referee_hz,
                    "print_progress": print_progress,
                    "finish": finish,
                    "time_limit_s": time_limit_s,
                    **(referee_params or {}),
                },
            )
        )
    return out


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
