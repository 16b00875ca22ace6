"""The headset app's WebXR ``immersive-ar`` mode in a real Chromium under an
emulated headset, against a live workspace of real processes (a zenoh
router, the coordinator with the compact game's four holograms, the gateway
serving the page on its rosbridge port).

The headset is iwer 2.5.0 (the Immersive Web Emulation Runtime) as a Meta
Quest 3: ``tests/browser/vendor/iwer`` (see its NOTICE.md), read from there
and given to the page with Playwright's init scripts, so that the emulated
``navigator.xr`` is there before the app starts; nothing is fetched. Its
remote control moves the headset and presses a controller's trigger.

The page offers Enter AR and its click starts an ``immersive-ar`` session;
the emulated head pose reaches the bus as the human's head, in ROS axes; a
select on a hologram out of reach is refused in the page; a select grabs
the hologram the head looks at within reach, the hologram
follows the head, a second select puts it down (the coordinator's table
says who holds it, then where it lies); the session's end goes back to the
desktop mode.

The tests of this module run in order on one page."""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame, HeadPose
from sarw_testkit.browser import Workspace, app_url, live_workspace

IWER = Path(__file__).resolve().parent / "vendor" / "iwer" / "iwer.min.js"
#: after iwer's UMD build (``window.IWER``): an emulated Quest 3 as the page's
#: ``navigator.xr`` (Chromium has a WebXR runtime of its own: forced over it)
INSTALL = """(() => {
  const device = new IWER.XRDevice(IWER.metaQuest3);
  device.installRuntime({ forceInstall: true });
  Object.defineProperty(window, "xrDevice", { value: device });
})();"""
READY = (
    "() => window.sarwApp && window.sarwApp.connected && Object.keys(window.sarwApp.holograms).length === 4"
    " && Object.values(window.sarwApp.holograms).every(h => h.loaded && !h.stale)"
)
#: where the emulated head goes (ROS axes, the headset's world: map here): in
#: reach of the bottle, on its -x side, as the desktop test walks there
STAND_OFF_M = 0.55
HEAD_Z = 1.5
#: as far from the bottle (ROS -x), out of reach
FAR_M = 2.0
#: what the bottle is looked at (its middle, over the floor)
BOTTLE_MIDDLE_Z = 0.12
#: the step sideways (ROS +y) the head takes with the bottle in hand
STEP_Y = 0.3
SCREENSHOT = "headset-xr.png"


@dataclass
class XR:
    ws: Workspace
    page: Any
    console: list[tuple[str, str]]
    heads: list[HeadPose] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_head(self, _key: str, f: Frame) -> None:
        if isinstance(f, HeadPose):
            with self.lock:
                self.heads.append(f)

    def last_head(self) -> HeadPose | None:
        with self.lock:
            return self.heads[-1] if self.heads else None


@pytest.fixture(scope="module")
def xr(chromium: Any) -> Iterator[XR]:
    with live_workspace(referee=False) as ws:
        url = app_url(ws)
        page = chromium.new_page(viewport={"width": 960, "height": 600})
        console: list[tuple[str, str]] = []
        page.on("console", lambda m: console.append((m.type, m.text)))
        page.on("pageerror", lambda e: console.append(("pageerror", str(e))))
        page.add_init_script(path=str(IWER))
        page.add_init_script(script=INSTALL)
        x = XR(ws, page, console)
        ws.bus.subscribe(keys.key(ws.workspace, "human.head", human_id=ws.human), x.on_head)
        page.goto(url)
        try:
            yield x
        finally:
            page.close()


def state(x: XR) -> dict[str, Any]:
    out: dict[str, Any] = x.page.evaluate("() => window.sarwApp.state")
    return out


def wait_page(x: XR, js: str, timeout_s: float = 10.0) -> None:
    try:
        x.page.wait_for_function(js, timeout=timeout_s * 1000)
    except Exception as err:
        seen = x.page.evaluate("() => window.sarwApp ? window.sarwApp.state : null")
        raise AssertionError(
            f"{js}: not within {timeout_s} s ({err}); the page: {seen}; console: {x.console}"
        ) from None


def remote(x: XR, method: str, params: dict[str, Any] | None = None) -> Any:
    """iwer's remote control of the emulated device (its moves take effect in the session's next frames)."""
    return x.page.evaluate("([m, p]) => window.xrDevice.remote.dispatch(m, p)", [method, params or {}])


def select(x: XR, then_js: str) -> None:
    """Press the right controller's trigger until the page shows ``then_js``, then let go.

    (iwer's ``select`` is press, wait, release in its command queue; a frame
    longer than the wait, as on a busy machine, takes all three at once and no
    event comes. One command a frame here: the press, then the release once
    the page has it; each dispatch resolves in the frame that applies it.)"""
    remote(x, "set_select_value", {"device": "controller-right", "value": 1})
    try:
        wait_page(x, then_js)
    finally:
        remote(x, "set_select_value", {"device": "controller-right", "value": 0})


def three(p: tuple[float, float, float] | list[float]) -> dict[str, float]:
    """A position in ROS axes as WebXR (three.js) axes: y up (axes.js)."""
    return {"x": -p[1], "y": p[2], "z": -p[0]}


def forward(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """Where a head pose (ROS axes) looks: its x axis turned by ``q`` (x, y, z, w)."""
    qx, qy, qz, qw = q
    return (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz), 2 * (qx * qz - qw * qy))


def owner(x: XR, hologram_id: str) -> str:
    with x.ws.lock:
        s = x.ws.states.get(hologram_id)
    return "?" if s is None else s.owner


def no_errors(x: XR) -> None:
    assert [c for c in x.console if c[0] in ("error", "pageerror")] == []


def test_the_page_offers_ar_and_enters_an_immersive_ar_session(xr: XR) -> None:
    x = xr
    wait_page(x, READY, 30)
    button = x.page.locator("#enter-ar")
    button.wait_for(state="visible", timeout=5000)
    assert state(x)["mode"] == "desktop"
    button.click()
    wait_page(x, "() => window.sarwApp.state.mode === 'ar'")
    status = remote(x, "get_session_status")
    assert status["sessionActive"] is True and status["sessionMode"] == "immersive-ar", status
    assert "local-floor" in status["enabledFeatures"], status
    assert button.is_hidden()  # one session at a time
    assert x.page.locator("#help").is_hidden()  # the keys and the mouse are the desktop mode's
    assert "· ar" in x.page.locator("#status").inner_text()
    no_errors(x)


def test_the_emulated_head_pose_reaches_the_bus(xr: XR) -> None:
    x = xr
    bx, by, _ = x.ws.start["bottle"]
    place = (bx - STAND_OFF_M, by, HEAD_Z)
    remote(x, "set_transform", {"device": "headset", "position": three(place)})
    remote(x, "look_at", {"device": "headset", "target": three((bx, by, BOTTLE_MIDDLE_Z))})
    got = remote(x, "get_transform", {"device": "headset"})
    assert got["position"] == pytest.approx(three(place), abs=1e-4)  # looking does not move it

    # it looks at the bottle: forward along ROS +x and down
    d = (bx - place[0], by - place[1], BOTTLE_MIDDLE_Z - place[2])
    n = math.hypot(*d)

    def facing(h: Any) -> float:
        return sum(a * b / n for a, b in zip(forward(h.pose.orientation), d, strict=True))

    def there() -> bool:
        # the place and the look are two calls: a frame between them has the one without the other
        h = x.last_head()
        return h is not None and h.pose.position == pytest.approx(place, abs=1e-3) and facing(h) > 0.999

    assert x.ws.wait(there, 5), (x.last_head(), state(x))
    h = x.last_head()
    assert h is not None
    assert h.human_id == x.ws.human and h.header.frame_id == f"holo/{x.ws.human}"
    assert facing(h) > 0.999, (forward(h.pose.orientation), d)
    assert state(x)["head"] == pytest.approx(list(place), abs=1e-3)


def test_a_select_grabs_within_reach_and_a_second_puts_it_down(xr: XR, tmp_path: Path) -> None:
    x = xr
    bx, by, bz = x.ws.start["bottle"]
    bottle = three((bx, by, BOTTLE_MIDDLE_Z))
    # out of reach: the select asks nothing of the coordinator, the page says how far
    remote(x, "set_transform", {"device": "headset", "position": three((bx - FAR_M, by, HEAD_Z))})
    remote(x, "look_at", {"device": "headset", "target": bottle})
    select(x, "() => document.querySelector('#toast').textContent.includes('come within')")
    assert state(x)["held"] is None and owner(x, "bottle") == ""
    # in reach
    remote(x, "set_transform", {"device": "headset", "position": three((bx - STAND_OFF_M, by, HEAD_Z))})
    remote(x, "look_at", {"device": "headset", "target": bottle})
    wait_page(x, "() => window.sarwApp.state.target === 'bottle'", 5)
    assert "bottle: E / click / select to grab" in x.page.locator("#hint").inner_text()
    select(x, "() => window.sarwApp.held === 'bottle'")
    assert x.ws.wait(lambda: owner(x, "bottle") == x.ws.human, 10), x.ws.logs()
    shot = tmp_path / SCREENSHOT
    x.page.screenshot(path=str(shot))
    assert shot.stat().st_size > 10_000
    # in hand (come up to the hands), then a step sideways: it comes along, on the bus too
    assert x.ws.wait(lambda: bool(x.ws.moves), 5)
    in_hand = x.ws.moves[-1][1].pose.position
    assert math.dist(in_hand, (bx, by, bz)) > 0.1  # it was on the floor, out of the hands
    assert in_hand == pytest.approx(state(x)["holograms"]["bottle"]["position"], abs=1e-6)
    place = (bx - STAND_OFF_M, by + STEP_Y, HEAD_Z)
    remote(x, "set_transform", {"device": "headset", "position": three(place)})
    moved = (in_hand[0], in_hand[1] + STEP_Y, in_hand[2])

    def carried() -> bool:
        return x.ws.moves[-1][1].pose.position == pytest.approx(moved, abs=1e-3)

    assert x.ws.wait(carried, 5), (x.ws.moves[-1][1].pose, moved, state(x))
    select(x, "() => window.sarwApp.held === null")

    def put_down() -> bool:
        with x.ws.lock:
            s = x.ws.states.get("bottle")
        return s is not None and s.owner == "" and s.pose.position == pytest.approx(moved, abs=1e-3)

    assert x.ws.wait(put_down, 10), (x.ws.states.get("bottle"), x.ws.logs())
    no_errors(x)


def test_the_end_of_the_session_goes_back_to_desktop(xr: XR) -> None:
    x = xr
    assert remote(x, "end_session")["success"] is True
    wait_page(x, "() => window.sarwApp.state.mode === 'desktop'")
    x.page.locator("#enter-ar").wait_for(state="visible", timeout=5000)
    assert x.page.locator("#help").is_visible()
    # the desktop controls have the head again (where they left it: the start, at eye height), and walk it
    wait_page(x, "() => Math.abs(window.sarwApp.state.head[2] - 1.6) < 1e-6")
    before = state(x)["head"]
    assert before == pytest.approx([0.0, 0.0, 1.6], abs=1e-6)
    x.page.keyboard.down("KeyW")
    x.page.wait_for_timeout(300)
    x.page.keyboard.up("KeyW")
    assert math.dist(state(x)["head"], before) > 0.1
    no_errors(x)
