"""A live workspace for the headset app, and a real Chromium to open it in.

* :func:`live_workspace`: a zenoh router in this process (a test bus too),
  the coordinator with a scenario's holograms, a gateway serving one
  headset, and optionally the game's referee, each a real node process.
* :func:`app_url`: where the page is: the gateway itself (``GET /`` on its
  rosbridge port).
* :class:`StandInSite`: the app's files and ``config.json`` served the way
  the gateway serves them, with no gateway behind (a page with no gateway;
  the modules' unit tests).
* :func:`browser`: Chromium from Debian's package driven by Playwright,
  headless WebGL 2 through SwiftShader; :func:`skip_reason` says why not.

Used by ``tests/browser`` and ``tools/bench/headset_app.py``.
"""

from __future__ import annotations

import contextlib
import json
import math
import mimetypes
import re
import shutil
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from sarw_edge.bus.zenoh_bus import ZenohBus
from sarw_edge.data.models import game_model_bytes
from sarw_edge.geometry import quat_from_yaw
from sarw_edge.holograms.game import GAME_MESHES
from sarw_edge.holograms.model import content_hash
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Frame, GameEvent, HologramMove, HologramState, HologramStates
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.game import DropZone
from sarw_testkit.procs import REPO, free_port, listening, open_test_bus, process_log, spawn_node, stop_process
from sarw_testkit.procs import zenoh_router as _router

APP_DIR = REPO / "sarw_edge" / "data" / "headset_app"
CHROMIUM = "/usr/bin/chromium"
#: headless WebGL 2 through SwiftShader; --no-sandbox because tests run as root
CHROMIUM_ARGS = ["--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def skip_reason() -> str | None:
    """Why the browser tests cannot run here (None: they can)."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install playwright; never `playwright install`)"
    if not Path(CHROMIUM).exists() and shutil.which("chromium") is None:
        return "no Chromium (apt-get install -y chromium)"
    return None


@contextlib.contextmanager
def browser() -> Iterator[Any]:
    """A headless Chromium (Playwright's Browser)."""
    from playwright.sync_api import sync_playwright

    exe = CHROMIUM if Path(CHROMIUM).exists() else shutil.which("chromium")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS, headless=True)
        try:
            yield b
        finally:
            b.close()


# ---------------------------------------------------------------------- the workspace


@dataclass
class Workspace:
    """A running workspace: its bus, the gateway's port, what the bus carried."""

    bus: ZenohBus
    workspace: str
    human: str
    ws_port: int
    drop_zone: DropZone
    start: dict[str, tuple[float, float, float]]
    procs: list[Any]
    states: dict[str, HologramState] = field(default_factory=dict)
    versions: dict[str, tuple[int, int]] = field(default_factory=dict)
    moves: list[tuple[float, HologramMove]] = field(default_factory=list)
    events: list[GameEvent] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_states(self, _key: str, f: Frame) -> None:
        if isinstance(f, HologramStates):
            with self.lock:
                for s in f.states:
                    old = self.versions.get(s.hologram_id)
                    if old is None or (f.epoch, s.version) >= old:
                        self.states[s.hologram_id] = s
                        self.versions[s.hologram_id] = (f.epoch, s.version)

    def on_move(self, _key: str, f: Frame) -> None:
        if isinstance(f, HologramMove):
            self.moves.append((time.time(), f))

    def on_event(self, _key: str, f: Frame) -> None:
        if isinstance(f, GameEvent):
            self.events.append(f)

    def wait(self, cond: Any, timeout: float = 20.0) -> bool:
        """Drain the bus until ``cond()`` or ``timeout``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            self.bus.inbox.drain(timeout=0.02)
        return bool(cond())

    def logs(self) -> str:
        return "\n".join(f"--- {getattr(p, 'args', ['?'])[6]}\n{process_log(p)[-3000:]}" for p in self.procs)


def _wait_port(port: int, timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if listening(port):
            return True
        time.sleep(0.05)
    return False


@contextlib.contextmanager
def live_workspace(
    scenario: str = "compact-1h1r",
    human: str = "h1",
    workspace: str = "webapp",
    referee: bool = True,
    gateway: dict[str, Any] | None = None,
) -> Iterator[Workspace]:
    """The coordinator (the scenario's holograms), a gateway for ``human``'s
    headset and, with ``referee``, the game's referee: real processes on a
    zenoh router of this process. The page plays ``human``."""
    sc = load_scenario(scenario)
    holos = [
        {
            "id": h.id,
            "model": h.model,
            "position": list(h.position),
            "orientation": list(map(float, quat_from_yaw(math.radians(h.yaw_deg)))),
        }
        for h in sc.holograms
    ]
    port = free_port()
    ws_port = free_port()
    with _router(port, workspace), open_test_bus(port, workspace) as bus:
        procs: list[Any] = []
        ws = Workspace(bus, workspace, human, ws_port, sc.drop_zone, {h.id: h.position for h in sc.holograms}, procs)
        bus.subscribe(keys.pattern(workspace, "holograms.state"), ws.on_states)
        bus.subscribe(keys.pattern(workspace, "hologram.state"), ws.on_states)
        bus.subscribe(keys.pattern(workspace, "hologram.move"), ws.on_move)
        bus.subscribe(keys.pattern(workspace, "game.events"), ws.on_event)
        try:
            procs.append(
                spawn_node("coordinator", "coordinator", port, {"holograms": holos, "tick_hz": 50.0}, workspace)
            )
            gw = {"host": "127.0.0.1", "port": ws_port, "headsets": [{"human_id": human}], **(gateway or {})}
            procs.append(spawn_node("gateway", "gateway", port, gw, workspace))
            if referee:
                procs.append(
                    spawn_node(
                        "game-referee",
                        "referee",
                        port,
                        {"game": scenario, "start_delay_s": 0.5, "finish": False, "print_progress": False},
                        workspace,
                    )
                )
            assert _wait_port(ws_port), ws.logs()
            assert ws.wait(lambda: len(ws.states) >= len(holos), 30), ws.logs()
            yield ws
        finally:
            for p in procs:
                stop_process(p)


# ---------------------------------------------------------------------- where the page is


def gateway_serves_app(ws_port: int) -> bool:
    """Whether the gateway answers ``GET /`` with the app's page."""
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{ws_port}/", timeout=5) as r:
            return r.status == 200 and b"sarw" in r.read(4096).lower()
    except (urllib.error.URLError, OSError, ValueError):
        return False


def blank_page() -> bytes:
    """An empty page with the app's import map, to import its modules into."""
    html = (APP_DIR / "index.html").read_text()
    m = re.search(r'<script type="importmap">.*?</script>', html, re.S)
    assert m is not None, "index.html: no import map"
    return f'<!doctype html><html><head><link rel="icon" href="data:,">{m.group(0)}</head><body></body></html>'.encode()


class StandInSite:
    """The gateway's HTTP side as its contract says it (``GET /``,
    ``/app/<path>``, ``/app/config.json``, ``/models/<hash>.glb`` of the
    bundled models), for a gateway that does not serve it."""

    def __init__(self, config: dict[str, Any]) -> None:
        self.config = config
        self.models = {content_hash(b): b for b in (game_model_bytes(n) for n in GAME_MESHES)}
        site = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, format: str, *args: Any) -> None:
                pass

            def do_HEAD(self) -> None:
                self.answer(head=True)

            def do_GET(self) -> None:
                self.answer(head=False)

            def answer(self, head: bool) -> None:
                path = self.path.split("?", 1)[0]
                status, ctype, body, extra = site.route(path)
                self.send_response(status)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(body)))
                for k, v in extra:
                    self.send_header(k, v)
                self.end_headers()
                if not head:
                    self.wfile.write(body)

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.port = int(self.server.server_address[1])
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def route(self, path: str) -> tuple[int, str, bytes, list[tuple[str, str]]]:
        no_cache = [("Cache-Control", "no-cache")]
        if path == "/":
            path = "/app/index.html"
        if path == "/blank":  # a page with the app's import map and nothing else (unit tests of the modules)
            return 200, "text/html", blank_page(), no_cache
        if path == "/app/config.json":
            return 200, "application/json", json.dumps(self.config).encode(), no_cache
        if path.startswith("/models/") and path.endswith(".glb"):
            h = path[len("/models/") : -len(".glb")]
            if h in self.models:
                cache = [("ETag", f'"{h}"'), ("Cache-Control", "public, max-age=31536000, immutable")]
                return 200, "model/gltf-binary", self.models[h], cache
            return 404, "text/plain", b"unknown model\n", []
        if path.startswith("/app/") and ".." not in path:
            f = APP_DIR / path[len("/app/") :]
            if f.is_file():
                ctype = mimetypes.guess_type(f.name)[0] or "application/octet-stream"
                if f.suffix == ".js":
                    ctype = "text/javascript"
                return 200, ctype, f.read_bytes(), no_cache
        return HTTPStatus.NOT_FOUND, "text/plain", b"not found\n", []

    def __enter__(self) -> StandInSite:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.shutdown()
        self.server.server_close()


def app_url(ws: Workspace) -> str:
    """The page: the gateway's own ``GET /`` (it serves the app on its rosbridge port)."""
    url = f"http://127.0.0.1:{ws.ws_port}/"
    assert gateway_serves_app(ws.ws_port), f"the gateway does not serve the app at {url}\n{ws.logs()}"
    return url


def on_table(ws: Workspace, hologram_id: str) -> bool:
    """Whether the coordinator's table has ``hologram_id`` on the drop zone, held by nobody."""
    with ws.lock:
        s = ws.states.get(hologram_id)
    return s is not None and s.owner == "" and ws.drop_zone.contains(s.pose.position)
