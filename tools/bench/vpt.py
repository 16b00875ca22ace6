"""Benchmarks of visual perspective taking. One JSON object per line.

The scene: an 8 x 8 x 2.5 m room (floor, ceiling, walls, two tables with
legs, a shelf, boxes) meshed like a spatial map, triangles of about 7 cm with
1 cm of noise on the vertices (see ``room_mesh``; the count is printed in
each line's ``faces``), and hologram models loaded through
:mod:`sarw_edge.holograms` (spheres, boxes, cylinders of 80-1280 faces).

* ``vpt_objects_ms``: object-level VPT of one human, 6 holograms, 64 rays
  per hologram against the room and the other holograms. Baseline: a
  trimesh ray query per sample (``intersects_any`` on one ray) against the
  room and holograms merged into one trimesh (merged once, untimed: generous
  to the baseline, which would have to re-merge whenever a hologram moves).
* ``vpt_objects_100_ms``: the same with 100 holograms.
* ``vpt_regions_move_ms``: the region map (10 cm voxels over the room) after
  the eye moved beyond the threshold. Baseline: a trimesh ray query per voxel
  (timed on 1,500 voxels and scaled to the grid: a full run would take
  minutes); ``baseline_batched`` is one trimesh call for all voxels.
* ``vpt_regions_turn_ms``: after a head turn only (the cache). Baseline: the
  visibility recast with the same Embree path, as a VPT without the cache
  does on every turn; ``from_scratch`` adds the static voxel classes
  (occupied, mapped) rebuilt too.
* ``vpt_workers_speedup``: region maps per second from 2 worker processes
  over 1 (8 humans whose eyes keep moving, so every map is recast; counted
  from the workers' health counters). ``cores_used_N`` is the workers' CPU
  seconds per wall second: on a shared machine the speedup is bounded by it.
* ``vpt_failover_ms``: a worker SIGKILLed until every one of its humans got
  VptObjects from the other (median of 3; ``max`` in the line).

Run: ``.venv/bin/python tools/bench/vpt.py`` (``--only NAME`` for one).
On a shared machine the process figures (speedup, failover) are noisy.
"""

from __future__ import annotations

import os

# one core, as the budgets say (numpy's OpenBLAS reads this when it loads)
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from sarw_edge.holograms.model import HologramModel, model_from_trimesh  # noqa: E402
from sarw_edge.protocol import keys  # noqa: E402
from sarw_edge.protocol.frames import (  # noqa: E402
    Frame,
    Header,
    HeadPose,
    HologramState,
    HologramStates,
    ModelBlob,
    NodeHealth,
    Pose,
    SpatialMesh,
    VptObjects,
    VptRegions,
)
from sarw_edge.vpt import (  # noqa: E402
    HOLOLENS1,
    CasterCache,
    RegionMap,
    StaticScene,
    VptHologram,
    full_regions,
    hologram_from_state,
    object_vpt,
    room_grid,
)

RNG_SEED = 4


def emit(name: str, value: float, unit: str, **extra: Any) -> None:
    print(json.dumps({"name": name, "value": round(value, 4), "unit": unit, **extra}), flush=True)


# --------------------------------------------------------------------------- scene


def _box(size: tuple[float, float, float], center: tuple[float, float, float]) -> trimesh.Trimesh:
    m = trimesh.creation.box(size)
    m.apply_translation(center)
    return m


def room_mesh(edge: float = 0.1, noise: float = 0.01) -> trimesh.Trimesh:
    """An 8 x 8 x 2.5 m furnished room, x and y in [-4, 4], floor at z = 0."""
    t = 0.02
    parts = [
        _box((8, 8, t), (0, 0, -t / 2)),
        _box((8, 8, t), (0, 0, 2.5 + t / 2)),
        _box((t, 8, 2.5), (4 + t / 2, 0, 1.25)),
        _box((t, 8, 2.5), (-4 - t / 2, 0, 1.25)),
        _box((8, t, 2.5), (0, 4 + t / 2, 1.25)),
        _box((8, t, 2.5), (0, -4 - t / 2, 1.25)),
    ]
    for cx, cy in ((2.0, 0.0), (-2.0, 2.5)):  # tables with legs
        parts.append(_box((1.6, 0.8, 0.04), (cx, cy, 0.75)))
        for dx in (-0.75, 0.75):
            for dy in (-0.35, 0.35):
                parts.append(_box((0.05, 0.05, 0.73), (cx + dx, cy + dy, 0.365)))
    parts.append(_box((0.4, 2.0, 1.8), (-3.7, -2.0, 0.9)))  # shelf
    parts.append(_box((2.0, 0.9, 0.8), (1.0, -3.4, 0.4)))  # sofa
    for x, y, s in ((0.5, 1.5, 0.5), (-1.0, -1.0, 0.6), (3.0, 2.5, 0.4), (-2.5, 0.0, 0.3)):  # boxes
        parts.append(_box((s, s, s), (x, y, s / 2)))
    mesh = trimesh.util.concatenate(parts).subdivide_to_size(edge)
    rng = np.random.default_rng(RNG_SEED)
    mesh.vertices = mesh.vertices + rng.normal(scale=noise, size=mesh.vertices.shape)
    return mesh


def models() -> list[HologramModel]:
    shapes = [
        trimesh.creation.icosphere(subdivisions=3, radius=0.1),
        trimesh.creation.box((0.2, 0.15, 0.25)),
        trimesh.creation.cylinder(radius=0.05, height=0.25, sections=40),
        trimesh.creation.icosphere(subdivisions=2, radius=0.08),
        trimesh.creation.capsule(height=0.2, radius=0.06),
        trimesh.creation.box((0.3, 0.3, 0.05)).subdivide_to_size(0.05),
    ]
    return [model_from_trimesh(s, "ply", name=f"m{i}") for i, s in enumerate(shapes)]


def placements(n: int) -> list[tuple[float, float, float]]:
    """The paper's game: six holograms around the human (one under a table),
    then more spread over the room."""
    six = [(1.5, 0.3, 1.2), (0.0, 2.0, 1.0), (-1.8, 0.5, 1.5), (2.0, 0.0, 0.2), (0.5, -2.0, 0.9), (-1.0, -2.5, 1.8)]
    rng = np.random.default_rng(RNG_SEED)
    extra = [
        (float(x), float(y), float(z))
        for x, y, z in rng.uniform([-3.6, -3.6, 0.2], [3.6, 3.6, 2.3], (max(0, n - 6), 3))
    ]
    return (six + extra)[:n]


def holograms(n: int, ms: list[HologramModel], casters: CasterCache) -> tuple[list[VptHologram], list[HologramState]]:
    states = []
    for i, p in enumerate(placements(n)):
        yaw = 0.3 * i
        q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        states.append(HologramState(f"h{i}", ms[i % len(ms)].model_hash, Pose(p, q), version=1))
    by_hash = {m.model_hash: m for m in ms}
    return [hologram_from_state(s, by_hash[s.model_hash], casters, 64) for s in states], states


def merged(
    room: trimesh.Trimesh, holos: list[VptHologram], ms: list[HologramModel], states: list[HologramState]
) -> trimesh.Trimesh:
    """The naive scene: room and every hologram (at its pose) in one trimesh,
    with the triangle ranges of each hologram."""
    by_hash = {m.model_hash: m for m in ms}
    parts = [room]
    for h, s in zip(holos, states, strict=True):
        m = by_hash[s.model_hash]
        parts.append(trimesh.Trimesh(m.vertices @ h.R_map_model.T + h.t_map_model, m.faces, process=False))
    return trimesh.util.concatenate(parts)


CPU: dict[str, float] = {}


def timed(fn: Callable[[], object], repeat: int, warm: int = 2, tag: str = "") -> float:
    """Median wall milliseconds of ``fn``; the median CPU milliseconds go to
    ``CPU[tag]`` (on a shared machine wall time includes waiting for a core)."""
    for _ in range(warm):
        fn()
    ts, cs = [], []
    for _ in range(repeat):
        c = time.process_time()
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
        cs.append(time.process_time() - c)
    CPU[tag] = float(np.median(cs)) * 1e3
    return float(np.median(ts)) * 1e3


EYE = np.array([0.0, 0.0, 1.6])
R0 = np.eye(3)


def naive_objects(mesh: trimesh.Trimesh, holos: list[VptHologram], own: list[tuple[int, int]]) -> list[float]:
    """Per sample: a trimesh ray query eye -> sample; blocked when a hit lies
    before the sample and is not on the sample's own hologram."""
    out = []
    for i, h in enumerate(holos):
        lo, hi = own[i]
        samples = h.samples(64)
        vis = 0
        for s in samples:
            d = s - EYE
            dist = float(np.linalg.norm(d))
            locs, _, tri = mesh.ray.intersects_location([EYE], [d / dist], multiple_hits=True)
            before = np.linalg.norm(locs - EYE, axis=1) < dist - 0.02
            blocked = bool(np.any(before & ~((tri >= lo) & (tri < hi))))
            vis += not blocked
        out.append(vis / len(samples))
    return out


def bench_objects(n: int, name: str, budget: float | None) -> None:
    room = room_mesh()
    scene = StaticScene.build(room.vertices, room.faces)
    ms = models()
    casters = CasterCache()
    holos, states = holograms(n, ms, casters)
    ours = timed(lambda: object_vpt(scene, EYE, R0, holos, HOLOLENS1), 50 if n <= 6 else 10, tag="ours")
    mesh = merged(room, holos, ms, states)
    ranges, start = [], len(room.faces)
    by_hash = {m.model_hash: m for m in ms}
    for s in states:
        k = len(by_hash[s.model_hash].faces)
        ranges.append((start, start + k))
        start += k
    mesh.ray.intersects_any([EYE], [[1.0, 0, 0]])  # build its BVH outside the timing
    base = timed(lambda: naive_objects(mesh, holos, ranges), 1 if n > 6 else 3, warm=0)
    ref = naive_objects(mesh, holos, ranges)
    got = [o.visible_fraction for o in object_vpt(scene, EYE, R0, holos, HOLOLENS1)]
    agree = float(np.max(np.abs(np.array(ref) - np.array(got))))
    extra: dict[str, Any] = {
        "cpu_ms": round(CPU["ours"], 4),
        "faces": len(room.faces),
        "holograms": n,
        "max_visible_fraction_diff": round(agree, 3),
    }
    if budget is not None:
        extra["budget"] = budget
    emit(name, ours, "ms", baseline=round(base, 3), ratio=round(base / ours, 1), **extra)


def bench_regions() -> None:
    room = room_mesh()
    scene = StaticScene.build(room.vertices, room.faces)
    ms = models()
    holos, states = holograms(6, ms, CasterCache())
    grid = room_grid(scene, 0.1)
    rm = RegionMap(grid, scene, HOLOLENS1)
    rm.set_holograms(holos)
    eyes = [
        EYE + np.array([0.3 * math.cos(a), 0.3 * math.sin(a), 0.0])
        for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)
    ]
    k = [0]

    def move() -> None:
        k[0] += 1
        r = rm.update(eyes[k[0] % len(eyes)], R0)
        assert r.cast

    moved = timed(move, 12, tag="move")

    yaws = np.linspace(-math.pi, math.pi, 24)
    j = [0]

    def turn() -> None:
        j[0] += 1
        a = yaws[j[0] % len(yaws)]
        R = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])
        r = rm.update(rm_eye, R)
        assert not r.cast

    rm_eye = eyes[k[0] % len(eyes)]
    turned = timed(turn, 24, tag="turn")

    def recast() -> None:
        rm.invalidate()  # what a VPT without the cache does on every head turn
        rm.update(rm_eye, R0)

    fresh = timed(recast, 8, warm=1)
    scratch = timed(lambda: full_regions(grid, scene, rm_eye, R0, holos, HOLOLENS1), 2, warm=0)

    # naive: a trimesh ray query per voxel against room + holograms merged
    mesh = merged(room, holos, ms, states)
    mesh.ray.intersects_any([EYE], [[1.0, 0, 0]])
    centers = grid.centers()
    rng = np.random.default_rng(RNG_SEED)
    pick = centers[rng.choice(len(centers), 1500, replace=False)]

    def naive_some() -> None:
        for c in pick:
            d = c - rm_eye
            dist = float(np.linalg.norm(d))
            loc, _, _ = mesh.ray.intersects_location([rm_eye], [d / dist], multiple_hits=False)
            _ = len(loc) and np.linalg.norm(loc[0] - rm_eye) < dist - 0.02

    per_voxel = timed(naive_some, 1, warm=0) / len(pick)
    base = per_voxel * len(centers)

    def batched() -> None:
        d = centers - rm_eye
        dist = np.linalg.norm(d, axis=1)
        loc, idx, _ = mesh.ray.intersects_location(
            np.broadcast_to(rm_eye, d.shape), d / dist[:, None], multiple_hits=False
        )
        vis = np.ones(len(centers), bool)
        vis[idx] = np.linalg.norm(loc - rm_eye, axis=1) >= dist[idx] - 0.02

    base_batched = timed(batched, 1, warm=0)
    info = {"faces": len(room.faces), "voxels": grid.size, "shape": list(grid.shape)}
    emit(
        "vpt_regions_move_ms",
        moved,
        "ms",
        baseline=round(base, 1),
        ratio=round(base / moved, 1),
        baseline_batched=round(base_batched, 1),
        cpu_ms=round(CPU["move"], 2),
        budget=50,
        **info,
    )
    emit(
        "vpt_regions_turn_ms",
        turned,
        "ms",
        baseline=round(fresh, 2),
        ratio=round(fresh / turned, 1),
        cpu_ms=round(CPU["turn"], 2),
        from_scratch=round(scratch, 1),
        budget=5,
        **info,
    )


# --------------------------------------------------------------------------- processes


class Harness:
    """A router, a driver bus (head poses, holograms, the spatial mesh, a model
    queryable) and vpt-worker processes."""

    def __init__(self, ws: str, humans: list[str], receive_regions: bool = True) -> None:
        from sarw_testkit.procs import free_port, open_test_bus, zenoh_router

        self.ws = ws
        self.humans = humans
        self.port = free_port()
        self._router = zenoh_router(self.port, ws)
        self._router.__enter__()
        self.bus = open_test_bus(self.port, ws)
        self.ms = models()
        self.room = room_mesh()
        _, self.states = holograms(6, self.ms, CasterCache())
        by_hash = {m.model_hash: m for m in self.ms}
        self.bus.declare_queryable(keys.pattern(ws, "model"), lambda k, p: self._model(by_hash, k))
        self.objects: dict[str, list[tuple[float, VptObjects]]] = defaultdict(list)
        self.regions = 0
        self.bus.subscribe(keys.pattern(ws, "human.vpt.objects"), self._on_objects, VptObjects)
        if receive_regions:
            self.bus.subscribe(keys.pattern(ws, "human.vpt.regions"), self._on_regions, VptRegions)
        #: worker -> [(uptime_s, region maps cast so far)] from its health frames
        self.casts: dict[str, list[tuple[float, float]]] = defaultdict(list)
        self.bus.subscribe(keys.pattern(ws, "health"), self._on_health, NodeHealth)
        self.procs: dict[str, Any] = {}
        self._last = 0.0
        self._last_mesh = 0.0
        self._phase = 0.0

    def _model(self, by_hash: dict[str, HologramModel], key: str) -> list[tuple[str, Frame]]:
        m = by_hash.get(keys.parse(key).ids["model_hash"])
        return [] if m is None else [(key, ModelBlob(Header(), m.model_hash, m.format, m.data))]

    def _on_objects(self, key: str, f: VptObjects) -> None:
        self.objects[f.human_id].append((time.monotonic(), f))

    def _on_regions(self, key: str, f: VptRegions) -> None:
        self.regions += 1

    def _on_health(self, key: str, f: NodeHealth) -> None:
        self.casts[f.node_id].append((f.uptime_s, f.counters.get("regions_cast", 0.0)))

    def spawn(self, worker: str, params: dict[str, Any]) -> None:
        from sarw_testkit.procs import spawn_node

        self.procs[worker] = spawn_node("vpt-worker", worker, self.port, params, self.ws)

    def pump(self, rate: float = 50.0, move: bool = True, resend: bool = True) -> None:
        """Head poses at ``rate``; with ``resend`` the 9 MB spatial mesh and the
        hologram states every 2 s too (for workers that join late)."""
        now = time.monotonic()
        if resend and now - self._last_mesh > 2.0:
            self._last_mesh = now
            v = np.asarray(self.room.vertices, dtype="<f4")
            f = np.asarray(self.room.faces, dtype="<u4")
            for h in self.humans[:1]:
                self.bus.publish(
                    keys.key(self.ws, "human.mesh", human_id=h), SpatialMesh(Header(0.0, "map", "b"), h, v, f)
                )
            self.bus.publish(keys.key(self.ws, "holograms.state"), HologramStates(Header(0.0, "map", "b"), self.states))
        if now - self._last < 1.0 / rate:
            return
        self._last = now
        self._phase += 0.2 if move else 0.0
        for i, h in enumerate(self.humans):
            a = self._phase + i
            eye = (0.5 * math.cos(a), 0.5 * math.sin(a) + 0.1 * i - 0.4, 1.6)
            self.bus.publish(
                keys.key(self.ws, "human.head_map", human_id=h),
                HeadPose(Header(time.time(), "map", "b"), h, Pose(eye)),
            )

    def run(self, seconds: float, **kw: Any) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.pump(**kw)
            self.bus.inbox.drain(timeout=0.005)

    def wait(self, pred: Callable[[], bool], timeout: float, **kw: Any) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred():
                return True
            self.pump(**kw)
            self.bus.inbox.drain(timeout=0.005)
        return False

    def servers(self, since: float) -> dict[str, set[str]]:
        return {h: {f.worker for t, f in fs if t >= since} for h, fs in self.objects.items()}

    def close(self) -> None:
        from sarw_testkit.procs import kill_all

        kill_all()
        self.bus.close()
        self._router.__exit__(None, None, None)


def _ready(hz: Harness, workers: set[str]) -> Callable[[], bool]:
    def pred() -> bool:
        s = hz.servers(time.monotonic() - 0.5)
        return (
            set(s) == set(hz.humans)
            and all(len(v) == 1 for v in s.values())
            and set().union(*s.values()) == workers
            and all(fs[-1][1].objects for fs in hz.objects.values())
        )

    return pred


def cpu_seconds(pids: list[int]) -> float:
    """User + system CPU seconds of processes, from /proc (Linux)."""
    total = 0.0
    tick = os.sysconf("SC_CLK_TCK")
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick
    return total


def bench_speedup() -> None:
    humans = [f"p{i}" for i in range(8)]
    params = {"objects_hz": 10.0, "regions_hz": 10.0, "stale_s": 5.0}
    rates: dict[int, float] = {}
    cpu: dict[int, float] = {}
    for n in (1, 2):
        # the maps are counted from the workers' health counters, so the
        # driver (which shares the 2 cores) does not receive 180 kB frames
        hz = Harness(f"vs{n}", humans, receive_regions=False)
        try:
            workers = {f"w{i}" for i in range(n)}
            for w in sorted(workers):
                hz.spawn(w, params)
            if not hz.wait(_ready(hz, workers), 90):
                emit("vpt_workers_speedup", float("nan"), "x", error=f"{n} workers never served every human")
                return
            hz.run(2.0)  # warm: meshes built, models loaded
            pids = [p.pid for p in hz.procs.values()]
            mark = {w: len(hz.casts[w]) for w in workers}
            t0, c0 = time.monotonic(), cpu_seconds(pids)
            hz.run(8.0, resend=False)  # every worker has the mesh: do not load the cores with it
            wall = time.monotonic() - t0
            cpu[n] = (cpu_seconds(pids) - c0) / wall
            rate = 0.0
            for w in workers:
                seen = hz.casts[w][max(0, mark[w] - 1) :]
                (u0, k0), (u1, k1) = seen[0], seen[-1]
                rate += (k1 - k0) / max(u1 - u0, 1e-9)
            rates[n] = rate
        finally:
            hz.close()
    emit(
        "vpt_workers_speedup",
        rates[2] / rates[1],
        "x",
        baseline=round(rates[1], 1),
        value_rate=round(rates[2], 1),
        rate_unit="region maps/s",
        target=1.7,
        cores_used_1=round(cpu[1], 2),
        cores_used_2=round(cpu[2], 2),
        maps_per_cpu_s_1=round(rates[1] / max(cpu[1], 1e-9), 1),
        maps_per_cpu_s_2=round(rates[2] / max(cpu[2], 1e-9), 1),
        load_avg_1min=round(os.getloadavg()[0], 2),
        cpus=os.cpu_count(),
        note="cores_used: worker CPU seconds per wall second; on a shared machine the speedup is bounded by it",
    )


def bench_failover() -> None:
    humans = [f"p{i}" for i in range(6)]
    params = {"objects_hz": 50.0, "regions_hz": 0.0, "stale_s": 5.0}
    hz = Harness("vf", humans)
    took = []
    try:
        hz.spawn("w0", params)
        for trial in range(3):
            victim = f"v{trial}"
            hz.spawn(victim, params)
            if not hz.wait(_ready(hz, {"w0", victim}), 90, move=False):
                emit("vpt_failover_ms", float("nan"), "ms", error="workers never split the humans")
                return
            s = hz.servers(time.monotonic() - 0.5)
            of_victim = {h for h, v in s.items() if v == {victim}}
            hz.procs[victim].kill()
            t_kill = time.monotonic()

            def served(t_kill: float = t_kill, of_victim: set[str] = of_victim) -> bool:
                s = hz.servers(t_kill)
                return all("w0" in s.get(h, set()) for h in of_victim)

            if not hz.wait(served, 30, move=False):
                emit("vpt_failover_ms", float("nan"), "ms", error="humans not taken over")
                return
            first = max(min(t for t, f in hz.objects[h] if t >= t_kill and f.worker == "w0") for h in of_victim)
            took.append((first - t_kill) * 1e3)
            hz.procs[victim].wait(5)
    finally:
        hz.close()
    emit("vpt_failover_ms", float(np.median(took)), "ms", max=round(max(took), 1), trials=len(took), target=1000)


BENCHES: dict[str, Callable[[], None]] = {
    "vpt_objects_ms": lambda: bench_objects(6, "vpt_objects_ms", 1.0),
    "vpt_objects_100_ms": lambda: bench_objects(100, "vpt_objects_100_ms", None),
    "vpt_regions": bench_regions,
    "vpt_workers_speedup": bench_speedup,
    "vpt_failover_ms": bench_failover,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=sorted(BENCHES), action="append")
    args = ap.parse_args()
    for name in args.only or list(BENCHES):
        BENCHES[name]()


if __name__ == "__main__":
    main()
