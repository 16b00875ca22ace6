"""Benchmark of the headset app in headless Chromium against a live workspace.

    .venv/bin/python tools/bench/headset_app.py [--quick]

Stands up the workspace of ``sarw_testkit/browser.py`` (a zenoh router and
a test bus in this process; the coordinator with the paper scene's six
holograms and a gateway serving the page on its rosbridge port, each a real
node process; no referee) and opens the gateway's page in Debian's Chromium
(headless, WebGL 2 through SwiftShader, the flags of
:data:`sarw_testkit.browser.CHROMIUM_ARGS`). Prints one JSON object per
line:

* ``app_load_ms``: from navigation to the first frame with every hologram
  shown (``window.sarwApp``: connected, every hologram placed and its model
  loaded), as the page itself times it (``timings.allShown``,
  ``performance.now()`` from the navigation's start), each run in a fresh
  browser context (nothing cached); the median is the value, ``p90_ms`` and
  the same two by the wall clock here (from before ``page.goto`` until
  Playwright sees the state) beside it. One load before the runs is not
  counted (the browser's first renderer process).
* ``app_move_p99_ms``: a hologram carried in the page (grabbed with E, the
  view turned every frame through ``sarwApp.debug.lookAt`` as the mouse
  would turn it; the app publishes the carried pose at most 30 times a
  second) from the app's publish (its own record of the moves sent,
  ``sarwApp.debug.sentMoves()``, epoch ms of the page's clock) until its
  ``hologram.move`` sample reaches a zenoh subscriber here (on zenoh's
  thread, ``time.time()``). Both clocks are this machine's; the page's
  offset from this process's is measured before and after (the page's
  clock asked for between two readings of this one, the tightest of
  several), the tighter taken out: ``clock_offset_ms``,
  ``clock_uncertainty_ms`` (half that bracket), ``clock_spread_ms`` (the
  two estimates apart). Moves are matched by position. The page carries in
  a small viewport (``viewport``) so that SwiftShader renders faster than
  the app sends, as a headset's GPU does; ``page_send_hz`` is the rate it
  sent at, ``n`` its moves (until as many as roslibpy's, or
  ``--max-move-seconds``), ``repeated_poses`` its sends of a pose it had
  sent already (a pose counts once, at its first send). Baseline, in the same run and at the same time: a roslibpy
  client as the other human's headset (h2) holding another hologram and
  publishing the same topic (``/h2/hologram/<id>``, a PoseStamped) at the
  same 30 Hz, stamped by ``time.time()`` just before ``publish``.
  ``ratio`` is page / roslibpy (above 1: the page is slower).
* ``app_fps``: frames per second rendered by the page (its own
  ``requestAnimationFrame`` counted, the app's render loop running beside
  it) over ``--fps-seconds``, nothing held, the view of the start; with the
  WebGL renderer's name, the viewport and ``while_carrying`` (the same
  count during the moves).

Each line carries ``load``, the machine's 1-minute load average at the end:
SwiftShader renders on the CPU, so the frame rate (and the load times)
follow what the other processes leave it.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import roslibpy

from sarw_edge.bus.zenoh_bus import _direct
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import HologramMove
from sarw_edge.protocol.sample import decode_sample
from sarw_edge.workspace.files import load_scenario
from sarw_testkit.browser import Workspace, app_url, browser, live_workspace, skip_reason

REPO = Path(__file__).resolve().parents[2]

SCENARIO = "paper-1h1r"
TOKEN_H1 = "h1-bench-token"
TOKEN_H2 = "h2-bench-token"
#: the page's hologram and the roslibpy client's
PAGE_HOLOGRAM = "bottle"
ROSLIBPY_HOLOGRAM = "cabbage"
#: the app's SEND_HZ (app.js): the roslibpy client publishes as often
SEND_HZ = 30.0
#: the page's size for the loads and app_fps (the browser tests' size)
VIEWPORT = {"width": 960, "height": 600}
#: the page's size while it carries: SwiftShader renders it faster than the
#: app's SEND_HZ, as a headset's GPU does, so the page sends at its own rate
MOVE_VIEWPORT = {"width": 320, "height": 200}

#: every hologram of the scenario shown (arg: how many)
READY = (
    "(n) => { const a = window.sarwApp; if (!a || !a.connected) return false;"
    " const hs = Object.values(a.holograms);"
    " return hs.length === n && hs.every(h => h.loaded && !h.stale); }"
)

#: frames counted by requestAnimationFrame for ``ms`` milliseconds
COUNT_FRAMES = """(ms) => new Promise((resolve) => {
  let n = 0;
  const t0 = performance.now();
  const step = (t) => {
    n += 1;
    if (t - t0 < ms) requestAnimationFrame(step);
    else resolve({ frames: n, ms: t - t0 });
  };
  requestAnimationFrame(step);
})"""

#: turn the view every frame, looking at a point that circles ``c`` (ROS
#: axes), until ``window.benchStop``; counts the frames meanwhile
SWING = """(c) => {
  const d = window.sarwApp.debug;
  const t0 = performance.now();
  window.benchStop = false;
  window.benchFrames = { frames: 0, ms: 0 };
  const step = (t) => {
    if (window.benchStop) return;
    const w = ((performance.now() - t0) / 1000) * (2 * Math.PI / 3);
    d.lookAt(c[0], c[1] + 0.25 * Math.sin(w), c[2] + 0.08 * Math.cos(w));
    window.benchFrames = { frames: window.benchFrames.frames + 1, ms: t - t0 };
    requestAnimationFrame(step);
  };
  requestAnimationFrame(step);
  return performance.timeOrigin + performance.now();
}"""

#: how many moves of ``id`` the page has sent since ``t0`` (its epoch ms)
SENT_SINCE = "([id, t0]) => window.sarwApp.debug.sentMoves().filter(m => m.id === id && m.t >= t0).length"
#: the view stops turning; the page's epoch ms
STOP = "() => { window.benchStop = true; return performance.timeOrigin + performance.now(); }"

#: the app's own WebGL context's renderer (asking its canvas makes no second context)
RENDERER = """() => {
  const canvas = document.querySelector("#stage canvas");
  const gl = canvas && canvas.getContext("webgl2");
  if (!gl) return "no WebGL 2";
  const ext = gl.getExtension("WEBGL_debug_renderer_info");
  return String(gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
}"""


def line(name: str, value: float, unit: str, **extra: Any) -> None:
    print(json.dumps({"name": name, "value": round(value, 4), "unit": unit, **extra}), flush=True)


def pct(values: list[float], q: float) -> float | None:
    return round(float(np.percentile(values, q)), 4) if values else None


def pos_key(x: float, y: float, z: float) -> tuple[float, float, float]:
    return (round(x, 6), round(y, 6), round(z, 6))


def wait_ready(page: Any, n: int, timeout_s: float = 30.0) -> None:
    try:
        page.wait_for_function(READY, arg=n, polling="raf", timeout=timeout_s * 1000)
    except Exception as err:
        seen = page.evaluate("() => window.sarwApp ? window.sarwApp.state : null")
        raise SystemExit(f"the page did not show {n} holograms within {timeout_s} s ({err}): {seen}") from None


def wait_page(page: Any, js: str, timeout_s: float, what: str) -> None:
    try:
        page.wait_for_function(js, timeout=timeout_s * 1000)
    except Exception:
        seen = page.evaluate("() => window.sarwApp ? window.sarwApp.state : null")
        raise SystemExit(f"{what}: not within {timeout_s} s; the page: {seen}") from None


# --------------------------------------------------------------------------- load


def load_times(chromium: Any, url: str, n_holos: int, runs: int, console: list[tuple[str, str]]) -> dict[str, Any]:
    """ms from navigation to every hologram shown: the page's own timing and
    the wall clock here, each run in a fresh context."""
    page_ms: list[float] = []
    wall_ms: list[float] = []
    for r in range(runs + 1):
        ctx = chromium.new_context(viewport=VIEWPORT)
        try:
            page = ctx.new_page()
            page.on("console", lambda m: console.append((m.type, m.text)))
            page.on("pageerror", lambda e: console.append(("pageerror", str(e))))
            t0 = time.perf_counter()
            page.goto(url)
            wait_ready(page, n_holos)
            wall = (time.perf_counter() - t0) * 1e3
            shown = page.evaluate("() => window.sarwApp.state.timings.allShown")
            if shown is None:
                raise SystemExit("the page shows every hologram but timings.allShown is null")
            if r > 0:  # the first: the browser's first renderer process, not counted
                page_ms.append(float(shown))
                wall_ms.append(wall)
        finally:
            ctx.close()
    return {"page": page_ms, "wall": wall_ms}


# --------------------------------------------------------------------------- moves


def clock_offset(page: Any, tries: int = 100) -> tuple[float, float]:
    """(the page's epoch clock minus time.time(), half the tightest bracket), s."""
    best: tuple[float, float] | None = None
    for _ in range(tries):
        t0 = time.time()
        tp = float(page.evaluate("() => performance.timeOrigin + performance.now()")) / 1e3
        t1 = time.time()
        half = (t1 - t0) / 2
        if best is None or half < best[1]:
            best = (tp - (t0 + t1) / 2, half)
    assert best is not None
    return best


def roslibpy_client(port: int) -> Any:
    ros = roslibpy.Ros(f"ws://127.0.0.1:{port}/", transport="asyncio", headers={"Authorization": f"Bearer {TOKEN_H2}"})
    ros.run(timeout=15)
    return ros


def call(ros: Any, service: str, args: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = roslibpy.Service(ros, service, "").call(roslibpy.ServiceRequest(args), timeout=10)
    return out


def roslibpy_moves(ros: Any, start: tuple[float, float, float], n: int, sent: dict[Any, float]) -> None:
    """``n`` moves of h2's hologram at SEND_HZ, each at a position of its own
    (a 1 mm grid by the start), stamped just before ``publish``."""
    topic = roslibpy.Topic(ros, f"/h2/hologram/{ROSLIBPY_HOLOGRAM}", "geometry_msgs/PoseStamped")
    topic.advertise()
    t0 = time.perf_counter()
    for k in range(n):
        x, y, z = start[0] + 1e-3 * (k % 50), start[1] + 1e-3 * (k // 50), start[2]
        now = time.time()
        secs = int(now)
        msg = {
            "header": {"frame_id": "webxr", "stamp": {"secs": secs, "nsecs": int((now - secs) * 1e9)}},
            "pose": {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        }
        sent[(ROSLIBPY_HOLOGRAM, pos_key(x, y, z))] = time.time()
        topic.publish(roslibpy.Message(msg))
        time.sleep(max(0.0, t0 + (k + 1) / SEND_HZ - time.perf_counter()))


@contextlib.contextmanager
def move_subscriber(ws: Workspace, arrivals: dict[Any, float]) -> Iterator[None]:
    """Each hologram.move sample's first arrival, on zenoh's own thread."""

    def on_sample(sample: Any) -> None:
        now = time.time()
        f = decode_sample(str(sample.key_expr), sample.payload.to_bytes())
        if isinstance(f, HologramMove):
            arrivals.setdefault((f.hologram_id, pos_key(*f.pose.position)), now)

    sub = ws.bus.session.declare_subscriber(keys.pattern(ws.workspace, "hologram.move"), _direct(on_sample))
    try:
        yield
    finally:
        sub.undeclare()


def grab(page: Any, ws: Workspace, hologram_id: str) -> tuple[float, float, float]:
    """Walk to the hologram, look at it, E: held. Returns where it stood."""
    x, y, z = ws.start[hologram_id]
    page.evaluate("([x, y]) => window.sarwApp.debug.walkTo(x, y)", [x - 0.55, y])
    page.evaluate("([x, y, z]) => window.sarwApp.debug.lookAt(x, y, z)", [x, y, z + 0.12])
    wait_page(page, f"() => window.sarwApp.state.target === '{hologram_id}'", 5, f"{hologram_id} under the crosshair")
    page.keyboard.press("KeyE")
    wait_page(page, f"() => window.sarwApp.held === '{hologram_id}'", 10, f"{hologram_id} held")
    return (x, y, z)


def moves(page: Any, ws: Workspace, n: int, max_s: float) -> dict[str, Any]:
    """The page's moves and roslibpy's, at the same time, ms until the bus has
    each: ``n`` of roslibpy's at SEND_HZ, the page's until it has sent ``n``
    too or ``max_s`` has passed."""
    ros = roslibpy_client(ws.ws_port)
    try:
        got = call(ros, "/sarw/claim", {"hologram_id": ROSLIBPY_HOLOGRAM, "agent_id": ""})
        if got.get("granted") is not True:
            raise SystemExit(f"h2's claim of {ROSLIBPY_HOLOGRAM}: {got}")
        c = grab(page, ws, PAGE_HOLOGRAM)
        before = clock_offset(page)
        arrivals: dict[Any, float] = {}
        sent_r: dict[Any, float] = {}
        with move_subscriber(ws, arrivals):
            t_start = float(page.evaluate(SWING, [c[0], c[1], c[2] + 0.12]))
            t0 = time.monotonic()
            pub = threading.Thread(target=roslibpy_moves, args=(ros, ws.start[ROSLIBPY_HOLOGRAM], n, sent_r))
            pub.start()
            while True:
                time.sleep(1.0)
                sent = page.evaluate(SENT_SINCE, [PAGE_HOLOGRAM, t_start])
                if (sent >= n and not pub.is_alive()) or time.monotonic() - t0 > max_s:
                    break
            pub.join()
            t_stop = float(page.evaluate(STOP))
            carrying = page.evaluate("() => window.benchFrames")
            time.sleep(0.5)  # the last arrivals
        after = clock_offset(page)
        page.keyboard.press("KeyE")  # put it down
        # one offset, fixed at the navigation: the tighter of the two estimates
        offset, uncertainty = min(before, after, key=lambda e: e[1])
        sent_p: dict[Any, float] = {}
        sends = 0
        for m in page.evaluate("() => window.sarwApp.debug.sentMoves()"):
            if m["id"] == PAGE_HOLOGRAM and t_start <= m["t"] <= t_stop:
                sends += 1
                sent_p.setdefault((m["id"], pos_key(m["x"], m["y"], m["z"])), m["t"] / 1e3 - offset)
        out: dict[str, Any] = {"offset": offset, "uncertainty": uncertainty, "spread": abs(after[0] - before[0])}
        out["carrying"] = carrying
        out["page_hz"] = sends / ((t_stop - t_start) / 1e3)
        out["repeats"] = sends - len(sent_p)
        for name, sent_at in (("page", sent_p), ("roslibpy", sent_r)):
            lat = [(arrivals[k] - t) * 1e3 for k, t in sent_at.items() if k in arrivals]
            out[name] = lat
            out[f"{name}_missed"] = len(sent_at) - len(lat)
        return out
    finally:
        with contextlib.suppress(Exception):
            call(ros, "/sarw/release", {"hologram_id": ROSLIBPY_HOLOGRAM, "agent_id": ""})
        ros.close()


# --------------------------------------------------------------------------- main


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else "")
    ap.add_argument("--quick", action="store_true", help="fewer loads, moves and seconds (a smoke run)")
    ap.add_argument("--loads", type=int, default=None, help="counted page loads (default 8; --quick 3)")
    ap.add_argument(
        "--moves", type=int, default=None, help="moves of each, page and roslibpy (default 400; --quick 120)"
    )
    ap.add_argument("--fps-seconds", type=float, default=None, help="frames counted for (default 5; --quick 2)")
    ap.add_argument(
        "--max-move-seconds", type=float, default=None, help="the page's moves stop by then (default 40; --quick 12)"
    )
    args = ap.parse_args()
    loads = args.loads if args.loads is not None else (3 if args.quick else 8)
    n_moves = args.moves if args.moves is not None else (120 if args.quick else 400)
    fps_s = args.fps_seconds if args.fps_seconds is not None else (2.0 if args.quick else 5.0)
    max_move_s = args.max_move_seconds if args.max_move_seconds is not None else (12.0 if args.quick else 40.0)
    why = skip_reason()
    if why is not None:
        raise SystemExit(f"no browser to run in: {why}")
    n_holos = len(load_scenario(SCENARIO).holograms)
    headsets = [{"human_id": "h1", "token": TOKEN_H1}, {"human_id": "h2", "token": TOKEN_H2}]
    console: list[tuple[str, str]] = []
    with live_workspace(SCENARIO, referee=False, gateway={"headsets": headsets}) as ws, browser() as chromium:
        url = f"{app_url(ws)}?token={TOKEN_H1}"
        load = load_times(chromium, url, n_holos, loads, console)
        ctx = chromium.new_context(viewport=VIEWPORT)
        try:
            page = ctx.new_page()
            page.on("console", lambda m: console.append((m.type, m.text)))
            page.on("pageerror", lambda e: console.append(("pageerror", str(e))))
            page.goto(url)
            wait_ready(page, n_holos)
            renderer = page.evaluate(RENDERER)
            page.wait_for_timeout(500)
            fps = page.evaluate(COUNT_FRAMES, fps_s * 1000)
            page.set_viewport_size(MOVE_VIEWPORT)
            mv = moves(page, ws, n_moves, max_move_s)
        finally:
            ctx.close()
    errors = [t for k, t in console if k in ("error", "pageerror")]
    common = {"scenario": SCENARIO, "holograms": n_holos, "load": round(os.getloadavg()[0], 2)}
    line(
        "app_load_ms",
        float(np.median(load["page"])),
        "ms",
        p90_ms=pct(load["page"], 90),
        wall_median_ms=pct(load["wall"], 50),
        wall_p90_ms=pct(load["wall"], 90),
        runs=len(load["page"]),
        cache="none (a fresh browser context each run)",
        console_errors=len(errors),
        **common,
    )
    page_lat, ros_lat = mv["page"], mv["roslibpy"]
    p99, b99 = pct(page_lat, 99), pct(ros_lat, 99)
    line(
        "app_move_p99_ms",
        p99 if p99 is not None else float("nan"),
        "ms",
        p50_ms=pct(page_lat, 50),
        n=len(page_lat),
        missed=mv["page_missed"],
        page_send_hz=round(mv["page_hz"], 2),
        repeated_poses=mv["repeats"],
        viewport=f"{MOVE_VIEWPORT['width']}x{MOVE_VIEWPORT['height']}",
        baseline=b99,
        ratio=round(p99 / b99, 3) if p99 is not None and b99 else None,
        ratio_is="page / roslibpy",
        baseline_p50_ms=pct(ros_lat, 50),
        baseline_n=len(ros_lat),
        baseline_missed=mv["roslibpy_missed"],
        baseline_source="a roslibpy client (h2's headset, another hologram, the same topic and rate), same run",
        clock_offset_ms=round(mv["offset"] * 1e3, 3),
        clock_uncertainty_ms=round(mv["uncertainty"] * 1e3, 3),
        clock_spread_ms=round(mv["spread"] * 1e3, 3),
        **common,
    )
    carrying = mv["carrying"]
    line(
        "app_fps",
        fps["frames"] * 1000 / fps["ms"],
        "frames/s",
        frames=fps["frames"],
        seconds=round(fps["ms"] / 1000, 3),
        while_carrying=round(carrying["frames"] * 1000 / carrying["ms"], 2) if carrying["ms"] else None,
        while_carrying_viewport=f"{MOVE_VIEWPORT['width']}x{MOVE_VIEWPORT['height']}",
        renderer=renderer,
        viewport=f"{VIEWPORT['width']}x{VIEWPORT['height']}",
        headless=True,
        **common,
    )
    if errors:
        print(f"console errors: {errors[:5]}", file=sys.stderr)


if __name__ == "__main__":
    main()
