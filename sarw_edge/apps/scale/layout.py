"""The nodes of a configuration, as a deployment runs them.

The game's nodes come from :func:`sarw_edge.apps.study.layout.game_nodes`
(one function for the study, device files and this harness), with what a
deployment has instead of the study's shortcuts:

* ``vpt_workers`` VPT workers (one per core by default) sharing the humans;
* one gateway per ``per_gateway`` headsets; the headset apps are rosbridge
  clients of their gateway (:mod:`sarw_edge.apps.scale.headset`), which
  publishes each head in ``map`` (``publish_head_map``: the headsets' worlds
  are ``map`` here, so the alignment node, whose cost is per robot sighting
  and not what this harness studies, stays out; so do the cameras and the
  augmentation nodes);
* no ``sim-headset`` nodes (the headset apps replace them);
* the simulated humans look at ``look_hz`` (their own VPT of the true scene
  is the simulation's largest cost, and not the deployment's).

The ``coordinator`` profile keeps the coordinator and the gateways; the
probe's carriers move the holograms.
"""

from __future__ import annotations

from typing import Any

from sarw_edge.apps.scale.config import Profile, ScaleConfig
from sarw_edge.apps.scale.room import human_id
from sarw_edge.apps.study.layout import NodeSpec, Rates, game_nodes
from sarw_edge.workspace.scenario import Scenario


def rates(cfg: ScaleConfig) -> Rates:
    return Rates(
        human_hz=cfg.human_hz,
        headset_hz=cfg.headset_hz,
        vpt_objects_hz=cfg.vpt_hz,
        vpt_regions_hz=0.0,
        agent_hz=cfg.agent_hz,
        base_hz=cfg.base_hz,
        pose_hz=cfg.base_hz,
        camera_hz=0.0,
        keypoints_hz=0.0,
        coordinator_tick_hz=cfg.coordinator_tick_hz,
        move_hz=cfg.move_hz,
        referee_hz=2.0,
    )


def gateway_of(cfg: ScaleConfig, human_index: int) -> str:
    """The id of the gateway that serves the ``human_index``-th headset."""
    return f"gw-{human_index // cfg.per_gateway}"


def gateway_specs(cfg: ScaleConfig, ports: list[int] | None = None) -> list[NodeSpec]:
    """The gateways: ``ports[g]`` for gateway ``g`` live (none: inline, lockstep)."""
    out = []
    for g in range(cfg.gateways):
        humans = [human_id(i) for i in range(cfg.humans) if i // cfg.per_gateway == g]
        params: dict[str, Any] = {
            "headsets": [{"human_id": h} for h in humans],
            "publish_head_map": True,
            "queue_limit": 5000,
        }
        if ports is None:
            params["serve"] = False
        else:
            params["port"] = ports[g]
        out.append(NodeSpec("gateway", f"gw-{g}", params))
    return out


def deployment(
    cfg: ScaleConfig, sc: Scenario, scenario_ref: str, gateway_ports: list[int] | None = None
) -> list[NodeSpec]:
    """Every node of ``cfg`` but the harness's own (probe, headset apps)."""
    specs = game_nodes(sc, scenario_ref, rates(cfg), aligned_headsets=True, time_limit_s=1e6)
    out: list[NodeSpec] = []
    for s in specs:
        if s.kind == "sim-headset":
            continue
        if s.kind == "coordinator":
            s = NodeSpec(s.kind, s.id, {**s.params, "keepalive_hz": cfg.keepalive_hz})
            out.append(s)
            out.extend(gateway_specs(cfg, gateway_ports))
            continue
        if cfg.profile is Profile.COORDINATOR:
            continue  # no VPT, humans, robots or referee: the probe carries
        if s.kind == "sim-human":
            s = NodeSpec(s.kind, s.id, {**s.params, "look_hz": cfg.look_hz})
        if s.kind == "vpt-worker":
            out.extend(NodeSpec(s.kind, f"vpt-{w}", s.params) for w in range(cfg.vpt_workers))
            continue
        out.append(s)
    return out


def device_file(cfg: ScaleConfig, specs: list[NodeSpec], workspace: str, listen: str) -> dict[str, Any]:
    """A device file (as a mapping, for YAML) running ``specs`` on one machine;
    the VPT workers are one entry with ``replicas``, as a robot's file has them."""
    nodes: list[dict[str, Any]] = []
    vpt = [s for s in specs if s.kind == "vpt-worker"]
    for s in specs:
        if s.kind == "sim-human":
            s = NodeSpec(s.kind, s.id, {**s.params, "look_hz": cfg.look_hz})
        if s.kind == "vpt-worker":
            if s is vpt[0]:
                nodes.append({"id": "vpt", "kind": s.kind, "replicas": len(vpt), "params": s.params})
            continue
        nodes.append({"id": s.id, "kind": s.kind, "params": s.params})
    return {"workspace": workspace, "device": "scale", "zenoh": {"listen": [listen]}, "nodes": nodes}
