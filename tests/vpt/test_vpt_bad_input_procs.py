"""A VPT worker process survives bad meshes: a mesh whose
faces index past its vertices (10^9), a negative index, faces without
vertices. Each is a counted rejection; the worker keeps its incarnation and
goes on serving, and builds a good mesh sent after them."""

from __future__ import annotations

import time

import numpy as np
import pytest

from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Header, HeadPose, NodeHealth, Pose, SpatialMesh, VptObjects
from sarw_testkit.procs import free_port, kill_all, open_test_bus, process_log, spawn_node, wait_for, zenoh_router

WS = "vptbad"


def _mesh(vertices: list[list[float]], faces: list[list[int]], dtype: str, mesh_id: str) -> SpatialMesh:
    # built in-process: the frame's own constructor does not validate, so these
    # go on the wire exactly as a faulty headset would send them
    return SpatialMesh(
        Header(time.time(), "map", "test"),
        "h1",
        np.array(vertices, dtype="<f4").reshape(-1, 3),
        np.array(faces, dtype=dtype).reshape(-1, 3),
        mesh_id,
    )


@pytest.mark.timeout(120)
def test_bad_meshes_are_rejections_and_the_worker_goes_on() -> None:
    port = free_port()
    served: list[tuple[float, VptObjects]] = []
    health: list[NodeHealth] = []
    tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    with zenoh_router(port, WS), open_test_bus(port, WS) as bus:
        bus.subscribe(keys.pattern(WS, "human.vpt.objects"), lambda k, f: served.append((time.monotonic(), f)))
        bus.subscribe(keys.pattern(WS, "health"), lambda k, f: health.append(f), NodeHealth)
        proc = spawn_node("vpt-worker", "w0", port, {"objects_hz": 10.0, "regions_hz": 0.0, "stale_s": 5.0}, WS)
        last = [0.0]

        def pump() -> None:
            if time.monotonic() - last[0] >= 0.1:
                last[0] = time.monotonic()
                bus.publish(
                    keys.key(WS, "human.head_map", human_id="h1"),
                    HeadPose(Header(time.time(), "map", "test"), "h1", Pose((0.0, 0.0, 1.6))),
                )

        def serving(since: float) -> bool:
            pump()
            return any(t >= since for t, _ in served) and bool(health)

        try:
            assert wait_for(lambda: serving(0.0), 60, drain=bus), process_log(proc)[-3000:]
            incarnation = health[-1].incarnation
            mesh_key = keys.key(WS, "human.mesh", human_id="h1")
            for mesh in (
                _mesh(tri, [[0, 1, 10**9]], "<u4", "huge"),
                _mesh(tri, [[0, -1, 2]], "<i4", "negative"),
                _mesh([], [[0, 1, 2]], "<u4", "empty"),
            ):
                bus.publish(mesh_key, mesh)
            t_bad = time.monotonic()

            def rejected() -> bool:
                pump()
                h = [x for x in health if x.incarnation == incarnation]
                return bool(h) and h[-1].rejected.get("range:faces", 0) >= 3

            assert wait_for(rejected, 30, drain=bus), (health[-1:], process_log(proc)[-3000:])
            assert wait_for(lambda: serving(t_bad + 1.0), 30, drain=bus), process_log(proc)[-3000:]
            bus.publish(mesh_key, _mesh(tri, [[0, 1, 2]], "<u4", "good"))

            def built() -> bool:
                pump()
                return health[-1].counters.get("static_builds", 0) >= 1

            assert wait_for(built, 30, drain=bus), process_log(proc)[-3000:]
            assert proc.poll() is None
            assert {h.incarnation for h in health} == {incarnation}, "the worker restarted"
            assert health[-1].errors == {}, health[-1].errors
        finally:
            kill_all()
