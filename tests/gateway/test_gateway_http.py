"""HTTP on the gateway's port, on real sockets: the headset app's files,
``config.json``, models from a live coordinator's store, tokens; and
``/<id>/offers`` reaching a roslibpy subscriber. The gateway and the
coordinator are nodes on their own threads on one in-memory bus."""

from __future__ import annotations

import http.client
import json
from collections.abc import Iterator
from typing import Any

import pytest
import roslibpy

from sarw_edge.bus.memory import MemoryNetwork
from sarw_edge.data.models import game_model_bytes
from sarw_edge.holograms.game import GAME_MESHES
from sarw_edge.holograms.model import content_hash, export_mesh, load_model
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.kinds.gateway import Gateway
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import AgentKind, Header, OwnershipClaim, OwnershipGrant, OwnershipOffer, Reply
from tests.gateway.conftest import Inbox, ros_client, running_gateway, running_node, wait_until

WS = "test"
TOMATO = content_hash(game_model_bytes("tomato"))
ALICE_TOKEN = "alice-secret"
ANY_TOKEN = "any-secret"
INDEX = b"<!doctype html><title>app</title>"
MAIN_JS = b"export const x = 1;\n"


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Gateway, Gateway, MemoryNetwork, bytes]]:
    """A coordinator (the tomato and a PLY model stored), an open gateway and
    one with tokens, on one network; the PLY's bytes."""
    tmp = tmp_path_factory.mktemp("http")
    app = tmp / "app"
    (app / "js").mkdir(parents=True)
    (app / "index.html").write_bytes(INDEX)
    (app / "js" / "main.js").write_bytes(MAIN_JS)
    ply = export_mesh(GAME_MESHES["carrot"](), "ply")
    (tmp / "carrot.ply").write_bytes(ply)
    net = MemoryNetwork()
    coord = {
        "claim_window_ms": 0.0,
        "models": ["tomato", str(tmp / "carrot.ply")],
        "holograms": [{"id": "h1", "model": "tomato"}, {"id": "h2", "model": "tomato"}],
    }
    tokens = {
        "headsets": [{"human_id": "alice", "token": ALICE_TOKEN}],
        "tokens": [ANY_TOKEN],
        "app_dir": str(app),
    }
    with (
        running_node(CoordinatorNode, coord, net, "coord"),
        running_gateway({"headsets": [{"human_id": "alice"}], "app_dir": str(app), "reach_m": 0.7}, net) as gw,
        running_gateway(tokens, net, "gw2") as locked,
    ):
        yield gw, locked, net, ply


def get(port: int, target: str, method: str = "GET", **headers: str) -> tuple[int, dict[str, str], bytes]:
    """One request; ``If_None_Match="..."`` sends ``If-None-Match``."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        conn.request(method, target, headers={k.replace("_", "-"): v for k, v in headers.items()})
        r = conn.getresponse()
        return r.status, dict(r.getheaders()), r.read()
    finally:
        conn.close()


def test_the_page_a_static_file_and_no_way_out_of_the_apps_folder(world: Any) -> None:
    gw = world[0]
    status, headers, body = get(gw.port, "/")
    assert status == 200 and body == INDEX and headers["Content-Type"] == "text/html; charset=utf-8"
    assert headers["Cache-Control"] == "no-cache"
    status, headers, body = get(gw.port, "/app/js/main.js")
    assert status == 200 and body == MAIN_JS and headers["Content-Type"].startswith("text/javascript")
    assert get(gw.port, "/app/js/main.js", If_None_Match=headers["ETag"])[0] == 304
    status, headers, body = get(gw.port, "/app/js/main.js", "HEAD")
    assert status == 200 and headers["Content-Length"] == str(len(MAIN_JS))
    for path in ("/app/../index.html", "/app/%2e%2e/%2e%2e/etc/passwd", "/app/js/..%2f..%2fcarrot.ply", "/nope"):
        assert get(gw.port, path)[0] == 404, path


def test_config_json(world: Any) -> None:
    gw = world[0]
    status, headers, body = get(gw.port, "/app/config.json")
    assert status == 200 and headers["Content-Type"] == "application/json"
    assert json.loads(body) == {
        "workspace": WS,
        "headsets": ["alice"],
        "human": None,
        "token_required": False,
        "reach_m": 0.7,
        "colours": {},
        "map_worlds": [],
        "room": None,
        "drop_zone": None,
    }


def test_a_model_by_hash_from_the_coordinators_store(world: Any) -> None:
    gw, _, _, ply = world
    status, headers, body = get(gw.port, f"/models/{TOMATO}.glb")
    assert status == 200 and body == game_model_bytes("tomato")
    assert headers["Content-Type"] == "model/gltf-binary" and headers["ETag"] == f'"{TOMATO}"'
    assert headers["Cache-Control"] == "public, max-age=31536000, immutable"
    status, _, body = get(gw.port, f"/models/{TOMATO}.glb", If_None_Match=f'"{TOMATO}"')
    assert status == 304 and body == b""
    status, headers, body = get(gw.port, f"/models/{TOMATO}.glb", "HEAD")  # from the cache now
    assert status == 200 and body == b"" and headers["Content-Length"] == str(len(game_model_bytes("tomato")))
    assert gw.server is not None and TOMATO in gw.server.models
    # a PLY in the store comes as GLB
    status, _, body = get(gw.port, f"/models/{content_hash(ply)}.glb")
    assert status == 200 and body[:4] == b"glTF"
    assert len(load_model(body, "glb").vertices) == len(load_model(ply, "ply").vertices)
    assert get(gw.port, f"/models/{'0' * 64}.glb")[0] == 404
    assert get(gw.port, "/models/not-a-hash.glb")[0] == 400


def test_a_model_nobody_answers_for_in_time_is_504() -> None:
    net = MemoryNetwork()
    silent = net.endpoint(WS, "silent")  # a store that takes the query and never answers
    silent.declare_queryable(keys.pattern(WS, "model"), lambda key, frame: [])
    with running_gateway({"model_timeout_s": 0.2}, net) as gw:
        assert get(gw.port, f"/models/{TOMATO}.glb")[0] == 504
    silent.close()


def test_tokens_guard_config_and_models_not_the_page(world: Any) -> None:
    locked = world[1]
    assert get(locked.port, "/")[0] == 200
    assert get(locked.port, "/app/js/main.js")[0] == 200
    assert get(locked.port, "/app/config.json")[0] == 401
    assert get(locked.port, f"/models/{TOMATO}.glb")[0] == 401
    status, _, body = get(locked.port, f"/app/config.json?token={ALICE_TOKEN}")
    assert status == 200 and json.loads(body)["human"] == "alice" and json.loads(body)["token_required"] is True
    status, _, body = get(locked.port, "/app/config.json", Authorization=f"Bearer {ANY_TOKEN}")
    assert status == 200 and json.loads(body)["human"] is None
    status, _, body = get(locked.port, f"/models/{TOMATO}.glb?token={ALICE_TOKEN}")
    assert status == 200 and body == game_model_bytes("tomato")
    status, _, _ = get(locked.port, f"/models/{TOMATO}.glb", Authorization=f"Bearer {ANY_TOKEN}")
    assert status == 200
    assert locked.server is not None and locked.server.refused == 2


def _query(bus: Any, stream: str, frame: Any, **ids: str) -> list[Any]:
    return [f for _, f in bus.query(keys.key(WS, stream, **ids), frame, timeout=5)]


def _claimed(robot: Any, hid: str, token: str) -> bool:
    claim = OwnershipClaim(Header(), hid, "robot1", AgentKind.ROBOT, token)
    return any(
        isinstance(f, OwnershipGrant) for f in _query(robot, "coord.claim", claim, hologram_id=hid, agent_id="robot1")
    )


def test_an_offer_reaches_the_headset_as_offered_and_its_end_as_not(world: Any) -> None:
    gw, _, net, _ = world
    robot = net.endpoint(WS, "robot")
    token = keys.key(WS, "live", device_id="bot", node_id="robot1", incarnation="i1")
    robot.declare_token(token)
    h = ros_client(gw.port)
    try:
        offers = Inbox()
        roslibpy.Topic(h, "/alice/offers", "std_msgs/String").subscribe(offers)
        assert wait_until(lambda: gw.hub.has_subscribers("/alice/offers"))
        for hid in ("h1", "h2"):
            assert wait_until(lambda i=hid: _claimed(robot, i, token))  # type: ignore[misc]
            (ack,) = _query(
                robot,
                "coord.offer",
                OwnershipOffer(Header(), hid, "robot1", "alice"),
                hologram_id=hid,
                agent_id="robot1",
            )
            assert isinstance(ack, Reply) and ack.ok

        def seen() -> list[dict[str, Any]]:
            return [json.loads(m["data"]) for m in list(offers.items)]

        assert wait_until(lambda: len(seen()) >= 2)
        assert sorted(seen(), key=lambda m: m["hologram_id"]) == [
            {"hologram_id": "h1", "from_agent": "robot1", "offered": True},
            {"hologram_id": "h2", "from_agent": "robot1", "offered": True},
        ]
        # alice takes h1; robot1 withdraws its offer of h2
        got = roslibpy.Service(h, "/sarw/accept", "sarw_msgs/Accept").call(
            roslibpy.ServiceRequest({"hologram_id": "h1", "agent_id": "alice"}), timeout=10
        )
        assert got["granted"] is True
        withdraw = OwnershipOffer(Header(), "h2", "robot1", "")
        assert isinstance(_query(robot, "coord.offer", withdraw, hologram_id="h2", agent_id="robot1")[0], Reply)
        assert wait_until(lambda: len(seen()) >= 4)
        assert sorted(seen()[2:], key=lambda m: m["hologram_id"]) == [
            {"hologram_id": "h1", "from_agent": "robot1", "offered": False},
            {"hologram_id": "h2", "from_agent": "robot1", "offered": False},
        ]
    finally:
        h.close()
        robot.close()
