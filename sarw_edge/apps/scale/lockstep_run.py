"""A configuration under the lockstep driver: every node in this process on
the in-memory bus, simulated time, each node's CPU metered (this thread's
CPU time in its ticks, health frames and handlers, the decoding of what it
receives included).

What it measures well: what each node *costs* per simulated second, and the
bus's traffic, exactly and without the noise of a shared machine. What it
cannot: rates and latencies (the simulated clock waits for every node, so
every rate is met and the network has no delay); those come live.
"""

from __future__ import annotations

import os
import resource
import time
from pathlib import Path
from typing import Any

import yaml

from sarw_edge.apps.scale.config import Profile, ScaleConfig
from sarw_edge.apps.scale.figures import Capture
from sarw_edge.apps.scale.headset import ScaleHeadset
from sarw_edge.apps.scale.layout import deployment, gateway_of
from sarw_edge.apps.scale.probe import ProbeParams, ScaleProbe
from sarw_edge.apps.scale.room import CARRIED_HOLOGRAM, PROBE_HOLOGRAM, hologram_id, human_id, scenario_data
from sarw_edge.kinds import node_class
from sarw_edge.kinds.gateway import Gateway
from sarw_edge.node.base import Node
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.workspace.scenario import parse_scenario


def write_scenario(cfg: ScaleConfig, workdir: Path) -> tuple[Path, Any]:
    """Write the configuration's scenario file (the nodes load it by path)."""
    data = scenario_data(cfg)
    workdir.mkdir(parents=True, exist_ok=True)
    path = workdir / f"scenario-{cfg.label}-s{cfg.seed}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path, parse_scenario(data, where=path.name)


def probe_params(cfg: ScaleConfig, measure_from: float) -> ProbeParams:
    carry = [hologram_id(i) for i in range(cfg.robots)] if cfg.profile is Profile.COORDINATOR else [CARRIED_HOLOGRAM]
    return ProbeParams(
        measure_from=measure_from,
        claim_id=PROBE_HOLOGRAM,
        claim_hz=cfg.claim_hz,
        carry=carry,
        move_hz=cfg.move_hz,
        carry_radius=3.0 if cfg.profile is Profile.COORDINATOR else 0.5,
    )


def _tables(node: Node[Any]) -> dict[str, Any] | None:
    """The hologram table a node keeps, if it keeps one."""
    table = getattr(node, "table", None)
    states = getattr(table, "states", None) if table is not None else getattr(node, "states", None)
    return states if isinstance(states, dict) else None


def stale_tables(nodes: dict[str, Node[Any]], published: dict[str, int]) -> int:
    """(node, hologram) pairs whose table is not at the version last published."""
    n = 0
    for node in nodes.values():
        states = _tables(node)
        if states is None:
            continue
        for hid, version in published.items():
            s = states.get(hid)
            if s is not None and s.version != version:
                n += 1
    return n


def run_lockstep(cfg: ScaleConfig, workdir: Path) -> tuple[Capture, dict[str, Node[Any]]]:
    """Run ``cfg``; return what it captured and the nodes (for tests to look into)."""
    path, sc = write_scenario(cfg, workdir)
    ls = Lockstep(workspace="scale", seed=cfg.seed, health=True, meter=True)
    t_from = cfg.warmup_s
    wall0 = time.perf_counter()
    try:
        probe = ls.add(ScaleProbe, "probe", probe_params(cfg, t_from))
        nodes: dict[str, Node[Any]] = {}
        for spec in deployment(cfg, sc, str(path)):
            nodes[spec.id] = ls.add(node_class(spec.kind), spec.id, spec.params)
        apps: list[ScaleHeadset] = []
        for i in range(cfg.humans):
            app = ls.add(ScaleHeadset, f"app-{human_id(i)}")
            gw = nodes[gateway_of(cfg, i)]
            assert isinstance(gw, Gateway)
            app.attach(gw.runner, cfg.headset_hz)
            apps.append(app)
        ls.run_until(t_from)
        assert ls.cpu is not None
        cpu0 = dict(ls.cpu)
        net = ls.network
        traffic0 = (net.published, net.published_bytes, net.deliveries)
        ws0 = sum(a.app.bytes_in for a in apps)
        ls.run_until(t_from + cfg.seconds)
        end = ls.clock.now()
        for app in apps:
            app.collect(end)
        kinds = {s.node.node_id: s.node.KIND for s in ls.slots}
        cpu = {n: ls.cpu.get(n, 0.0) - cpu0.get(n, 0.0) for n in kinds}
        published = {hid: seen.version for hid, seen in probe.seen.items()}
        checks = {
            **probe.summary(),
            "stale_tables": stale_tables(nodes, published),
            "headset_bad_messages": sum(a.app.bad for a in apps),
        }
        cap = Capture(
            cfg=cfg,
            mode="lockstep",
            window_s=cfg.seconds,
            t_from=t_from,
            humans=[human_id(i) for i in range(cfg.humans)],
            vpt=probe.vpt,
            published={hid: s.states for hid, s in probe.seen.items()},
            moves=probe.moves,
            subscribers={"probe": {h: [(pk, t) for _, pk, t in s.states] for h, s in probe.seen.items()}}
            | {a.node_id: a.app.seen for a in apps},
            claim_ms=probe.claim_ms,
            cpu_s=cpu,
            kinds=kinds,
            rss_mb={},
            bus={
                "msgs": net.published - traffic0[0],
                "bytes": net.published_bytes - traffic0[1],
                "deliveries": net.deliveries - traffic0[2],
                "headset_bytes": sum(a.app.bytes_in for a in apps) - ws0,
            },
            counters={s.node.node_id: dict(s.node.counters) for s in ls.slots},
            checks=checks,
            wall_s=time.perf_counter() - wall0,
            load=os.getloadavg()[0],
        )
        cap.checks["process_rss_mb"] = int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
        return cap, {**nodes, "probe": probe}
    finally:
        ls.close()
