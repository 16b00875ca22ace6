"""The gateway's HTTP routing, its model cache and the offers it tells,
without sockets (:mod:`sarw_edge.gateway.web`, :mod:`~sarw_edge.gateway.offers`)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sarw_edge.data.models import game_model_bytes
from sarw_edge.errors import ModelError
from sarw_edge.gateway.glb import as_glb
from sarw_edge.gateway.mapping import HeadsetParams
from sarw_edge.gateway.offers import OfferBook, OfferNote
from sarw_edge.gateway.params import GatewayParams
from sarw_edge.gateway.room import room_view
from sarw_edge.gateway.web import (
    Answer,
    Auth,
    GlbCache,
    HttpRequest,
    NeedModel,
    Room,
    Site,
    folder_reader,
    package_reader,
    safe_relative,
)
from sarw_edge.holograms.game import GAME_MESHES
from sarw_edge.holograms.model import content_hash, export_mesh, load_model
from sarw_edge.protocol.frames import Header, OwnershipGrant, OwnershipOffer, OwnershipRelease

FILES = {"index.html": b"<html>app</html>", "js/main.js": b"console.log(1)", "style.css": b"a{}"}
TOMATO = content_hash(game_model_bytes("tomato"))


def _site(**kw: object) -> Site:
    return Site("lab", headsets=("alice", "bob"), files=FILES.get, **kw)  # type: ignore[arg-type]


def _get(site: Site, target: str, method: str = "GET", **headers: str) -> Answer:
    out = site.route(HttpRequest(method, target, headers.get("authorization"), headers.get("if_none_match")))
    assert isinstance(out, Answer)
    return out


def _header(a: Answer, name: str) -> str | None:
    return dict(a.headers).get(name)


def test_the_page_and_static_files_with_their_types_etags_and_head() -> None:
    site = _site()
    page = _get(site, "/")
    assert page.status == 200 and page.body == FILES["index.html"]
    assert _header(page, "Content-Type") == "text/html; charset=utf-8"
    assert _header(page, "Cache-Control") == "no-cache"
    js = _get(site, "/app/js/main.js?v=3")
    assert js.body == FILES["js/main.js"] and _header(js, "Content-Type") == "text/javascript; charset=utf-8"
    assert _header(_get(site, "/app/style.css"), "Content-Type") == "text/css; charset=utf-8"
    etag = _header(js, "ETag")
    assert etag is not None
    again = _get(site, "/app/js/main.js", if_none_match=etag)
    assert again.status == 304 and again.body == b""
    head = _get(site, "/app/js/main.js", "HEAD")
    assert head.status == 200 and head.body == b"" and _header(head, "Content-Length") == str(len(FILES["js/main.js"]))
    assert _get(site, "/app/nothing.js").status == 404
    assert _get(site, "/other").status == 404
    post = _get(site, "/", "POST")
    assert post.status == 405 and _header(post, "Allow") == "GET, HEAD"


@pytest.mark.parametrize(
    "path",
    [
        "/app/../secret",
        "/app/js/../../x",
        "/app/%2e%2e/secret",
        "/app/%2E%2E%2Fsecret",
        "/app//etc/passwd",
        "/app/%2fetc/passwd",
        "/app/.hidden",
        "/app/js/./main.js",
        "/app/a\\b",
        "/app/a%5c..%5cb",
        "/app/x%00.js",
        "/app/C:/x",
        "/app/",
        "/app/%ff",
    ],
)
def test_a_path_that_could_leave_the_apps_folder_is_404(path: str) -> None:
    read: list[str] = []

    def files(rel: str) -> bytes | None:
        read.append(rel)
        return b"x"

    a = Site("lab", files=files).route(HttpRequest("GET", path))
    assert isinstance(a, Answer) and a.status == 404 and not read


def test_safe_relative_keeps_ordinary_paths() -> None:
    assert safe_relative("js/main%20file.js") == "js/main file.js"
    assert safe_relative("vendor/three/build/three.module.js") == "vendor/three/build/three.module.js"


def test_a_folder_reader_serves_no_file_outside_its_folder(tmp_path: Path) -> None:
    app = tmp_path / "app"
    app.mkdir()
    (app / "index.html").write_text("hi")
    (tmp_path / "secret").write_text("no")
    (app / "link").symlink_to(tmp_path / "secret")
    read = folder_reader(app)
    assert read("index.html") == b"hi"
    assert read("link") is None and read("../secret") is None and read("missing") is None


def test_the_package_reader_reads_the_shipped_app() -> None:
    root = Path(__file__).resolve().parents[2] / "sarw_edge" / "data" / "headset_app"
    shipped = sorted(p for p in root.rglob("*") if p.is_file())
    if not shipped:
        pytest.skip("no app files shipped yet")
    rel = shipped[0].relative_to(root).as_posix()
    assert package_reader()(rel) == shipped[0].read_bytes()
    assert package_reader()("no/such/file") is None


def test_config_json_with_and_without_tokens() -> None:
    open_site = _site(reach_m=0.8, colours={"r1": "#ff0000"})
    a = _get(open_site, "/app/config.json")
    assert a.status == 200 and a.auth is Auth.OPEN and _header(a, "Content-Type") == "application/json"
    assert json.loads(a.body) == {
        "workspace": "lab",
        "headsets": ["alice", "bob"],
        "human": None,
        "token_required": False,
        "reach_m": 0.8,
        "colours": {"r1": "#ff0000"},
        "map_worlds": [],
        "room": None,
        "drop_zone": None,
    }
    site = _site(tokens=("any", "alice-t"), token_humans=(("alice-t", frozenset({"alice"})),))
    assert _get(site, "/").auth is Auth.OPEN  # the page is open
    refused = _get(site, "/app/config.json?token=wrong")
    assert refused.status == 401 and refused.auth is Auth.FAILED
    mine = _get(site, "/app/config.json?token=alice-t")
    assert mine.auth is Auth.OK and json.loads(mine.body)["human"] == "alice"
    anyone = _get(site, "/app/config.json", authorization="Bearer any")
    assert json.loads(anyone.body)["human"] is None and json.loads(anyone.body)["token_required"] is True


def test_models_by_hash_need_a_token_and_a_well_formed_hash() -> None:
    site = _site(tokens=("t",))
    assert _get(site, f"/models/{TOMATO}.glb").status == 401
    assert _get(site, "/models/abc.glb?token=t").status == 400
    assert _get(site, f"/models/{TOMATO.upper()}.glb?token=t").status == 400
    assert _get(site, f"/models/{TOMATO}.obj?token=t").status == 404
    cached = _get(site, f"/models/{TOMATO}.glb?token=t", if_none_match=f'W/"x", "{TOMATO}"')
    assert cached.status == 304 and _header(cached, "ETag") == f'"{TOMATO}"'
    need = site.route(HttpRequest("GET", f"/models/{TOMATO}.glb?token=t"))
    assert need == NeedModel(TOMATO, False, Auth.OK)
    assert isinstance(need, NeedModel)
    ok = site.model(need, b"glTF...")
    assert ok.status == 200 and ok.body == b"glTF..."
    assert _header(ok, "Content-Type") == "model/gltf-binary" and _header(ok, "ETag") == f'"{TOMATO}"'
    assert _header(ok, "Cache-Control") == "public, max-age=31536000, immutable"
    assert site.model(need, None).status == 404
    assert site.model_timeout(need).status == 504
    assert site.model_unusable(need, "does not load").status == 502
    head = site.model(NeedModel(TOMATO, True), b"12345")
    assert head.body == b"" and _header(head, "Content-Length") == "5"


def test_a_headset_in_map_is_given_the_room_and_the_drop_zone_one_in_its_own_world_neither() -> None:
    params = GatewayParams(
        headsets=[HeadsetParams(human_id="alice", world_frame="map"), HeadsetParams(human_id="bob")],
        map="paper-1h1r",
        game="paper-1h1r",
    )
    room = room_view(params)
    assert room.in_map == frozenset({"alice"})
    assert room.drop_zone == {
        "name": "table",
        "center": [1.0, -1.3],
        "size": [1.2, 0.7],
        "height": 0.75,
        "yaw_deg": 0.0,
    }
    mesh = load_model(room.glb, "glb")
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    assert lo[2] == pytest.approx(-0.02, abs=1e-3) and hi[2] > 2.0  # z up, in map: the floor to the ceiling
    site = _site(tokens=("t",), room=room)
    config = json.loads(_get(site, "/app/config.json?token=t").body)
    assert config["map_worlds"] == ["alice"] and config["room"] == "/room.glb"
    assert config["drop_zone"] == room.drop_zone
    assert _get(site, "/room.glb").status == 401
    glb = _get(site, "/room.glb?token=t")
    assert glb.status == 200 and glb.body == room.glb and _header(glb, "Content-Type") == "model/gltf-binary"
    etag = _header(glb, "ETag")
    assert etag is not None and _get(site, "/room.glb?token=t", if_none_match=etag).status == 304
    # nobody in map: nothing of the room is given
    assert room_view(GatewayParams(headsets=[HeadsetParams(human_id="bob")], map="paper-1h1r")) == Room()
    none = _site()
    assert _get(none, "/room.glb").status == 404 and json.loads(_get(none, "/app/config.json").body)["room"] is None


def test_the_glb_cache_is_bounded_by_bytes_least_recently_served_first() -> None:
    c = GlbCache(10)
    c.put("a", b"1234")
    c.put("b", b"1234")
    assert c.get("a") == b"1234"  # a is now the most recent
    c.put("c", b"1234")
    assert "b" not in c and "a" in c and "c" in c and c.bytes == 8
    c.put("big", b"x" * 11)  # larger than the whole: not kept
    assert "big" not in c and len(c) == 2


def test_a_stored_model_as_glb() -> None:
    tomato = game_model_bytes("tomato")
    assert as_glb(TOMATO, "glb", tomato) == tomato  # as stored, byte for byte
    ply = export_mesh(GAME_MESHES["carrot"](), "ply")
    glb = as_glb(content_hash(ply), "ply", ply)
    assert glb[:4] == b"glTF"
    assert len(load_model(glb, "glb").vertices) == len(load_model(ply, "ply").vertices)
    with pytest.raises(ModelError):
        as_glb(TOMATO, "glb", b"other bytes")


def _offer(hid: str, holder: str, to: str) -> OwnershipOffer:
    return OwnershipOffer(Header(), hid, holder, to)


def test_offers_to_this_gateways_humans_open_once_and_end_once() -> None:
    book = OfferBook(["alice", "bob"])
    assert book.on_ownership(_offer("h1", "r1", "carol")) == []  # not a human of ours
    assert book.on_ownership(_offer("h1", "r1", "alice")) == [OfferNote("alice", "h1", "r1", True)]
    assert book.on_ownership(_offer("h1", "r1", "alice")) == []  # the same again
    assert book.current("alice") == [OfferNote("alice", "h1", "r1", True)] and book.current("bob") == []
    # offered on to bob: alice's ends, bob's opens
    assert book.on_ownership(_offer("h1", "r1", "bob")) == [
        OfferNote("alice", "h1", "r1", False),
        OfferNote("bob", "h1", "r1", True),
    ]
    assert book.on_ownership(OwnershipGrant(Header(), "h1", "bob", 3)) == [OfferNote("bob", "h1", "r1", False)]
    assert book.on_ownership(OwnershipGrant(Header(), "h1", "bob", 4)) == []
    book.on_ownership(_offer("h2", "r1", "alice"))
    assert book.on_ownership(_offer("h2", "r1", "")) == [OfferNote("alice", "h2", "r1", False)]  # withdrawn
    book.on_ownership(_offer("h3", "r2", "alice"))
    assert book.on_ownership(OwnershipRelease(Header(), "h3", "r2", reason="lease_lost")) == [
        OfferNote("alice", "h3", "r2", False)
    ]
    book.on_ownership(_offer("h4", "r2", "bob"))
    assert book.clear() == [OfferNote("bob", "h4", "r2", False)] and book.current("bob") == []
    assert json.loads(OfferNote("alice", "h1", "r1", True).data()) == {
        "hologram_id": "h1",
        "from_agent": "r1",
        "offered": True,
    }
