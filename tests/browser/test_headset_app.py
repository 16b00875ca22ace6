"""The headset app in a real Chromium against a live workspace of real
processes (a zenoh router, the coordinator with the compact game's four
holograms, the gateway serving the page on its rosbridge port, the
referee): the page loads with no console error, connects, shows every
hologram, walks in desktop mode, grabs one, carries it onto the table and
puts it down, and the coordinator's table says so on the bus (and the
referee counts it). Then: a grab refused (another human holds it), a
hand-over offered and accepted, a dropped connection that comes back with
the holograms, the login form of a gateway with tokens, and a page with no
gateway behind it.

The tests of this module run in order on one page, as one person plays."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import roslibpy

from sarw_testkit.browser import StandInSite, Workspace, app_url, live_workspace, on_table
from sarw_testkit.procs import free_port

TOKEN_H1 = "h1-Secret-token-Not-for-the-DOM"
TOKEN_H2 = "h2-Secret-token"
SCREENSHOTS = "headset-app.png"
READY = (
    "() => window.sarwApp && window.sarwApp.connected && Object.keys(window.sarwApp.holograms).length === 4"
    " && Object.values(window.sarwApp.holograms).every(h => h.loaded && !h.stale)"
)


@dataclass
class Game:
    ws: Workspace
    url: str
    page: Any
    console: list[tuple[str, str]]
    h2: Any = None


@pytest.fixture(scope="module")
def game(chromium: Any) -> Iterator[Game]:
    headsets = [{"human_id": "h1", "token": TOKEN_H1}, {"human_id": "h2", "token": TOKEN_H2}]
    with live_workspace(gateway={"headsets": headsets}) as ws:
        url = app_url(ws)
        page = chromium.new_page(viewport={"width": 960, "height": 600})
        console: list[tuple[str, str]] = []
        page.on("console", lambda m: console.append((m.type, m.text)))
        page.on("pageerror", lambda e: console.append(("pageerror", str(e))))
        g = Game(ws, url, page, console)
        try:
            yield g
        finally:
            if g.h2 is not None:
                g.h2.close()
            page.close()


def state(g: Game) -> dict[str, Any]:
    out: dict[str, Any] = g.page.evaluate("() => window.sarwApp.state")
    return out


def wait_page(g: Game, js: str, timeout_s: float = 20.0) -> None:
    try:
        g.page.wait_for_function(js, timeout=timeout_s * 1000)
    except Exception as err:
        seen = g.page.evaluate("() => window.sarwApp ? window.sarwApp.state : null")
        raise AssertionError(
            f"{js}: not within {timeout_s} s ({err}); the page: {seen}; console: {g.console}"
        ) from None


def h2_client(g: Game) -> Any:
    """Another human's app (roslibpy, the h2 headset's token)."""
    if g.h2 is None:
        g.h2 = roslibpy.Ros(
            f"ws://127.0.0.1:{g.ws.ws_port}/", transport="asyncio", headers={"Authorization": f"Bearer {TOKEN_H2}"}
        )
        g.h2.run(timeout=15)
    return g.h2


def call(ros: Any, service: str, args: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = roslibpy.Service(ros, service, "").call(roslibpy.ServiceRequest(args), timeout=10)
    return out


def owner(g: Game, hologram_id: str) -> str:
    with g.ws.lock:
        s = g.ws.states.get(hologram_id)
    return "?" if s is None else s.owner


def test_the_page_loads_connects_and_shows_every_hologram(game: Game, tmp_path: Path) -> None:
    g = game
    g.page.goto(f"{g.url}?token={TOKEN_H1}")
    wait_page(g, READY, 30)
    s = state(g)
    assert s["human"] == "h1"  # the one the token is bound to (config.json)
    assert s["mode"] == "desktop" and s["held"] is None
    assert set(s["holograms"]) == set(g.ws.start)
    for hid, h in s["holograms"].items():
        # no alignment in this workspace: the headset's world is map
        assert h["position"] == pytest.approx(list(g.ws.start[hid]), abs=1e-6), hid
        assert h["owner"] == ""
        # the model stands on its base (GLB written z up): its height is its own, not its place in the room
        assert 0.05 < h["height"] < 0.3, (hid, h)
    assert s["holograms"]["bottle"]["height"] == pytest.approx(0.255, abs=1e-3)
    assert s["timings"]["allShown"] is not None and s["fps"] >= 0
    assert g.page.locator("#banner").is_hidden()
    assert "h1 · connected · 4 holograms" in g.page.locator("#status").inner_text()
    g.page.screenshot(path=str(tmp_path / SCREENSHOTS))
    assert (tmp_path / SCREENSHOTS).stat().st_size > 10_000
    # the token went to config.json, the models and the WebSocket, and nowhere else
    assert TOKEN_H1 not in g.page.url
    assert TOKEN_H1 not in g.page.content()
    assert not [t for _, t in g.console if TOKEN_H1 in t]
    assert [c for c in g.console if c[0] in ("error", "pageerror")] == []


def test_the_keys_and_the_mouse_walk_and_look(game: Game) -> None:
    g = game
    before = state(g)["head"]
    g.page.keyboard.down("KeyW")  # held until the head has gone 0.2 m (however slowly the page renders)
    try:
        wait_page(g, f"() => window.sarwApp.state.head[0] - {before[0]} > 0.2", 10)
    finally:
        g.page.keyboard.up("KeyW")
    after = state(g)["head"]
    assert after[0] - before[0] > 0.2  # facing +x at the start: forward is +x
    assert after[1] == pytest.approx(before[1], abs=1e-6) and after[2] == pytest.approx(1.6)
    yaw0 = _yaw(g)
    g.page.mouse.move(480, 300)
    g.page.mouse.down()
    g.page.mouse.move(380, 300, steps=5)  # a drag to the left turns left
    g.page.mouse.up()
    assert _yaw(g) > yaw0 + 0.1
    assert state(g)["held"] is None  # a drag is no click


def _yaw(g: Game) -> float:
    """The camera's heading (radians, ROS axes: 0 along +x, counter-clockwise)."""
    return float(g.page.evaluate("() => window.sarwApp.debug.view().yaw"))


def test_walk_grab_carry_onto_the_table_and_put_down(game: Game, tmp_path: Path) -> None:
    g = game
    bottle = g.ws.start["bottle"]
    g.page.evaluate("([x, y]) => window.sarwApp.debug.walkTo(x, y)", [bottle[0] - 0.55, bottle[1]])
    g.page.evaluate("([x, y, z]) => window.sarwApp.debug.lookAt(x, y, z)", [bottle[0], bottle[1], 0.12])
    wait_page(g, "() => window.sarwApp.state.target === 'bottle'", 5)
    assert "bottle: E / click / select to grab" in g.page.locator("#hint").inner_text()
    g.page.keyboard.press("KeyE")
    wait_page(g, "() => window.sarwApp.held === 'bottle'", 10)
    assert g.ws.wait(lambda: owner(g, "bottle") == "h1", 10), g.ws.logs()
    # to the table's near edge, looking at its middle: the bottle comes along
    zone = g.ws.drop_zone
    g.page.evaluate("([x, y]) => window.sarwApp.debug.walkTo(x, y)", [zone.center[0], zone.center[1] + 0.5])
    g.page.evaluate("([x, y, z]) => window.sarwApp.debug.lookAt(x, y, z)", [zone.center[0], zone.center[1], 0.85])
    n_moves = len(g.ws.moves)
    g.page.wait_for_timeout(600)
    assert g.ws.wait(lambda: len(g.ws.moves) > n_moves + 3, 5)
    pos = state(g)["holograms"]["bottle"]["position"]
    assert zone.contains(pos), pos
    g.page.screenshot(path=str(tmp_path / "carrying.png"))
    g.page.keyboard.press("KeyE")
    wait_page(g, "() => window.sarwApp.held === null", 5)
    assert g.ws.wait(lambda: on_table(g.ws, "bottle"), 10), (g.ws.states.get("bottle"), g.ws.logs())
    # the referee counts it, and the page shows the game's event
    assert g.ws.wait(lambda: any(e.kind == "collected" and e.hologram_id == "bottle" for e in g.ws.events), 10)
    collected = [e for e in g.ws.events if e.kind == "collected" and e.hologram_id == "bottle"]
    assert collected[-1].agent_id == "h1"
    wait_page(g, "() => window.sarwApp.events.some(e => e.startsWith('collected bottle h1'))", 10)
    assert "collected bottle h1" in g.page.locator("#events").inner_text()
    shot = tmp_path / SCREENSHOTS
    g.page.screenshot(path=str(shot))


def test_a_refused_grab_is_shown(game: Game) -> None:
    g = game
    ros = h2_client(g)
    got = call(ros, "/sarw/claim", {"hologram_id": "apple", "agent_id": ""})
    assert got["granted"] is True
    assert g.ws.wait(lambda: owner(g, "apple") == "h2", 10)
    apple = g.ws.start["apple"]
    g.page.evaluate("([x, y]) => window.sarwApp.debug.walkTo(x, y)", [apple[0] + 0.5, apple[1]])
    g.page.evaluate("([x, y, z]) => window.sarwApp.debug.lookAt(x, y, z)", [apple[0], apple[1], 0.04])
    wait_page(g, "() => window.sarwApp.state.target === 'apple'", 5)
    g.page.keyboard.press("KeyE")
    wait_page(g, "() => window.sarwApp.state.refusals.some(r => r.hologram_id === 'apple' && r.owner === 'h2')", 10)
    toast = g.page.locator("#toast")
    assert toast.is_visible() and "apple" in toast.inner_text() and "h2" in toast.inner_text()
    assert state(g)["held"] is None and owner(g, "apple") == "h2"
    wait_page(g, "() => window.sarwApp.holograms.apple.owner === 'h2'", 5)
    assert call(ros, "/sarw/release", {"hologram_id": "apple", "agent_id": ""})["ok"] is True


def test_a_hand_over_is_offered_and_accepted(game: Game) -> None:
    g = game
    ros = h2_client(g)
    assert call(ros, "/sarw/claim", {"hologram_id": "cabbage", "agent_id": ""})["granted"] is True
    assert call(ros, "/sarw/offer", {"hologram_id": "cabbage", "to_agent": "h1", "agent_id": ""})["ok"] is True
    wait_page(g, "() => window.sarwApp.offers.some(o => o.hologram_id === 'cabbage' && o.from_agent === 'h2')", 10)
    offer = g.page.locator("#offers li[data-hologram='cabbage']")
    assert offer.is_visible() and "h2 offers you cabbage" in offer.inner_text()
    offer.locator("button.accept").click()
    wait_page(g, "() => window.sarwApp.held === 'cabbage'", 10)
    assert g.ws.wait(lambda: owner(g, "cabbage") == "h1", 10)
    wait_page(g, "() => window.sarwApp.offers.length === 0", 10)
    g.page.keyboard.press("KeyE")  # put it down here
    wait_page(g, "() => window.sarwApp.held === null", 5)
    assert g.ws.wait(lambda: owner(g, "cabbage") == "", 10)


def test_a_lost_connection_comes_back_with_the_holograms(game: Game) -> None:
    g = game
    g.page.evaluate("() => window.sarwApp.debug.dropConnection()")
    wait_page(g, "() => !window.sarwApp.connected", 5)
    banner = g.page.locator("#banner")
    assert banner.is_visible() and "reconnecting" in banner.inner_text()
    assert all(h["stale"] for h in state(g)["holograms"].values())
    wait_page(g, READY + " && window.sarwApp.state.connections === 2", 20)
    assert banner.is_hidden()
    assert on_table(g.ws, "bottle")
    assert state(g)["holograms"]["bottle"]["position"] == pytest.approx(list(g.ws.states["bottle"].pose.position))
    assert [c for c in g.console if c[0] in ("error", "pageerror")] == []


def test_a_gateway_with_tokens_asks_for_one(game: Game, chromium: Any) -> None:
    g = game
    page = chromium.new_page(viewport={"width": 800, "height": 500})
    try:
        page.goto(g.url)  # no token: config.json answers 401, the page asks
        form = page.locator("#login")
        form.wait_for(state="visible", timeout=15000)
        # config.json says who the gateway serves only to a token: the human is typed
        page.fill("#login-human-input", "h1")
        page.fill("#login-token", "wrong")
        page.click("#login button[type=submit]")
        page.locator("#login-error").wait_for(state="visible", timeout=10000)
        page.wait_for_function("() => document.querySelector('#login-error').textContent.includes('refused')")
        page.fill("#login-token", TOKEN_H1)
        page.click("#login button[type=submit]")
        page.wait_for_function(READY, timeout=30000)
        assert page.evaluate("() => window.sarwApp.human") == "h1"
        assert page.input_value("#login-token") == ""
        assert TOKEN_H1 not in page.content()
    finally:
        page.close()


def test_a_page_with_no_gateway_says_so(chromium: Any) -> None:
    with StandInSite({"headsets": ["h1"], "human": None, "token_required": False, "reach_m": 1.0}) as site:
        page = chromium.new_page()
        try:
            page.goto(f"http://127.0.0.1:{site.port}/?human=h1&ws=ws://127.0.0.1:{free_port()}/")
            banner = page.locator("#banner")
            banner.wait_for(state="visible", timeout=15000)
            assert "No gateway at ws://127.0.0.1:" in banner.inner_text()
            assert page.evaluate("() => window.sarwApp.connected") is False
            assert math.isfinite(page.evaluate("() => window.sarwApp.fps"))
        finally:
            page.close()
