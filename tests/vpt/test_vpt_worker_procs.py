"""Real processes: two vpt-worker nodes over Zenoh; one is SIGKILLed and the
other serves its humans; a third joins and takes a share."""

from __future__ import annotations

import math
import time
from collections import defaultdict

import pytest

from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    Frame,
    Header,
    HeadPose,
    HologramState,
    HologramStates,
    ModelBlob,
    Pose,
    VptObjects,
)
from sarw_testkit.procs import free_port, kill_all, open_test_bus, process_log, spawn_node, wait_for, zenoh_router
from tests.vpt.scenes import sphere_model

WS = "vptp"
HUMANS = [f"h{i}" for i in range(6)]
PARAMS = {"objects_hz": 20.0, "regions_hz": 0.0, "stale_s": 5.0}


@pytest.mark.timeout(180)
def test_a_killed_worker_has_its_humans_served_by_the_other() -> None:
    model = sphere_model(0.1)
    port = free_port()
    got: dict[str, list[tuple[float, VptObjects]]] = defaultdict(list)
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:

        def on_model(key: str, payload: Frame | None) -> list[tuple[str, Frame]]:
            return [(key, ModelBlob(Header(), model.model_hash, model.format, model.data))]

        bus.declare_queryable(keys.pattern(WS, "model"), on_model)
        bus.subscribe(
            keys.pattern(WS, "human.vpt.objects"),
            lambda k, f: got[f.human_id].append((time.monotonic(), f)),
            VptObjects,
        )
        last_pub = [0.0]

        def pump() -> None:
            now = time.monotonic()
            if now - last_pub[0] < 0.05:
                return
            last_pub[0] = now
            for h in HUMANS:
                bus.publish(
                    keys.key(WS, "human.head_map", human_id=h),
                    HeadPose(Header(time.time(), "map", "test"), h, Pose((0.0, 0.0, 1.6))),
                )
            state = HologramState("ahead", model.model_hash, Pose((1.5, 0.0, 1.6)), version=1)
            bus.publish(keys.key(WS, "holograms.state"), HologramStates(Header(0.0, "map", "test"), [state]))

        def servers(since: float) -> dict[str, set[str]]:
            return {h: {f.worker for t, f in fs if t >= since} for h, fs in got.items()}

        procs = [spawn_node("vpt-worker", w, port, PARAMS, WS) for w in ("w0", "w1")]
        try:

            def split() -> bool:
                pump()
                s = servers(time.monotonic() - 0.5)
                return (
                    set(s) == set(HUMANS)
                    and all(len(v) == 1 for v in s.values())
                    and set().union(*s.values()) == {"w0", "w1"}
                    and all(f.objects for fs in got.values() for _, f in fs[-1:])
                )

            assert wait_for(split, 90, drain=bus), [process_log(p)[-2000:] for p in procs]
            s = servers(time.monotonic() - 0.5)
            of_w1 = {h for h, v in s.items() if v == {"w1"}}
            last = got[sorted(s)[0]][-1][1]
            assert last.objects[0].hologram_id == "ahead" and last.objects[0].cost == 0.0

            procs[1].kill()
            t_kill = time.monotonic()

            def taken_over() -> bool:
                pump()
                s = servers(t_kill)
                return all("w0" in s.get(h, set()) for h in of_w1)

            assert wait_for(taken_over, 20, drain=bus), process_log(procs[0])[-2000:]
            took = time.monotonic() - t_kill
            assert math.isfinite(took)

            # a worker that joins takes a share again
            procs.append(spawn_node("vpt-worker", "w2", port, PARAMS, WS))

            def rejoined() -> bool:
                pump()
                s = servers(time.monotonic() - 0.5)
                return "w2" in set().union(*s.values()) and all(len(v) == 1 for v in s.values())

            assert wait_for(rejoined, 90, drain=bus), process_log(procs[-1])[-2000:]
        finally:
            kill_all()
