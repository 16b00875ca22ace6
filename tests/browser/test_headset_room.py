"""A browser player whose world is the room's (``map``), as in
``deploy/play.yaml``: the gateway gives the page its room (``/room.glb``)
and the game's table, the page shows both, and with ``mesh=room`` it
publishes the room's mesh as the player's spatial mesh, which reaches the
bus in ``map`` with the room's triangles."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from sarw_edge.gateway.glb import room_glb
from sarw_edge.holograms.model import load_model
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame, SpatialMesh
from sarw_edge.workspace.files import load_map
from sarw_testkit.browser import Workspace, app_url, live_workspace

SCENARIO = "compact-1h1r"


@pytest.fixture(scope="module")
def player(chromium: Any) -> Iterator[tuple[Workspace, Any, list[SpatialMesh], list[str]]]:
    gateway = {"headsets": [{"human_id": "p1", "world_frame": "map"}], "map": SCENARIO, "game": SCENARIO}
    with live_workspace(SCENARIO, human="p1", referee=False, gateway=gateway) as ws:
        meshes: list[SpatialMesh] = []
        lock = threading.Lock()

        def on_mesh(_key: str, f: Frame) -> None:
            if isinstance(f, SpatialMesh):
                with lock:
                    meshes.append(f)

        ws.bus.subscribe(keys.key(ws.workspace, "human.mesh", human_id="p1"), on_mesh)
        page = chromium.new_page(viewport={"width": 800, "height": 500})
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(app_url(ws) + "?human=p1&mesh=room")
        try:
            yield ws, page, meshes, errors
        finally:
            page.close()


def test_the_page_shows_the_room_and_the_table_and_publishes_the_room_as_its_mesh(
    player: tuple[Workspace, Any, list[SpatialMesh], list[str]],
) -> None:
    ws, page, meshes, errors = player
    page.wait_for_function(
        "() => window.sarwApp && window.sarwApp.connected && window.sarwApp.state.roomSent > 0", timeout=20000
    )
    st = page.evaluate("() => window.sarwApp.state")
    assert st["inMap"] is True
    room = load_map(SCENARIO)
    glb = load_model(room_glb(room.vertices, room.faces), "glb")
    assert st["room"] == {"vertices": len(glb.vertices), "triangles": len(glb.faces)}
    assert ws.wait(lambda: len(meshes) >= 1, 10), ws.logs()
    got = meshes[0]
    assert got.header.frame_id == "map" and got.human_id == "p1"
    assert len(got.faces) == len(glb.faces)
    # the room's own corners, in map: the mesh was not turned into the page's axes on the way
    assert np.allclose(np.asarray(got.vertices).min(axis=0), glb.vertices.min(axis=0), atol=1e-4)
    assert np.allclose(np.asarray(got.vertices).max(axis=0), glb.vertices.max(axis=0), atol=1e-4)
    names = page.evaluate(
        "() => { const n = []; window.sarwApp.debug.sceneNames && n.push(...window.sarwApp.debug.sceneNames());"
        " return n; }"
    )
    assert "room" in names and "drop zone" in names
    assert errors == []
