"""A scripted person playing the game through the headset app's real page,
in headless Chromium (Debian's package, driven by Playwright), as a player at
a laptop would: walk to the nearest free hologram that is not on the table,
look at it, press E, walk to the table, look at its middle, press E again;
accept what a robot offers; until the referee has ended ``--games`` games.

    sarw-edge up deploy/play.yaml &
    .venv/bin/python tools/play_browser.py 'http://127.0.0.1:9090/?human=p1&mesh=room' --games 2

Prints a line per step and, per game, one JSON object: ``game``, ``seconds``
(from its start event, or from the page's joining for a game under way, to
its end event, as the page heard them), ``result``
(the end event's detail) and ``collected`` (hologram -> the agent that put
it on the table). Exits 1 with ``error: ...`` when the page stops making
progress for ``--stall-s``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from sarw_testkit.browser import browser, skip_reason

REPO = Path(__file__).resolve().parents[1]

#: how far (m, on the floor) from a hologram the player stands to grab it
STAND_OFF_M = 0.55


class Stalled(Exception):
    pass


class Player:
    def __init__(self, page: Any, zone: dict[str, Any], stall_s: float) -> None:
        self.page = page
        self.zone = zone
        self.stall_s = stall_s

    def state(self) -> dict[str, Any]:
        out: dict[str, Any] = self.page.evaluate("() => window.sarwApp.state")
        return out

    def wait(self, js: str, timeout_s: float) -> bool:
        try:
            self.page.wait_for_function(js, timeout=timeout_s * 1000)
            return True
        except Exception:  # Playwright's timeout
            return False

    def walk_to(self, x: float, y: float) -> None:
        self.page.evaluate("([x, y]) => window.sarwApp.debug.walkTo(x, y)", [x, y])

    def look_at(self, x: float, y: float, z: float) -> None:
        self.page.evaluate("([x, y, z]) => window.sarwApp.debug.lookAt(x, y, z)", [x, y, z])

    def on_table(self, pos: list[float]) -> bool:
        z = self.zone
        inside = abs(pos[0] - z["center"][0]) <= z["size"][0] / 2 and abs(pos[1] - z["center"][1]) <= z["size"][1] / 2
        return inside and pos[2] >= z["height"] - 0.05

    def accept_offers(self) -> None:
        for o in self.state()["offers"]:
            btn = self.page.locator("#offers button").first
            if btn.count():
                print(f"accepting {o['hologram_id']} from {o['from_agent']}")
                btn.click()
                self.wait("() => window.sarwApp.held !== null", 5)
                return

    def next_target(self) -> tuple[str, list[float]] | None:
        st = self.state()
        head = st["head"]
        free = [
            (math.dist(head[:2], h["position"][:2]), hid, h["position"])
            for hid, h in st["holograms"].items()
            if not h["owner"] and not self.on_table(h["position"])
        ]
        if not free:
            return None
        _, hid, pos = min(free)
        return hid, pos

    def fetch(self, hid: str, pos: list[float]) -> bool:
        """Walk to a hologram and grab it; False when it was refused or gone."""
        head = self.state()["head"]
        d = math.dist(head[:2], pos[:2]) or 1.0
        ux, uy = (head[0] - pos[0]) / d, (head[1] - pos[1]) / d
        self.walk_to(pos[0] + ux * STAND_OFF_M, pos[1] + uy * STAND_OFF_M)
        self.look_at(pos[0], pos[1], pos[2] + 0.05)
        if not self.wait(f"() => window.sarwApp.state.target === {json.dumps(hid)}", 3):
            return False
        self.page.keyboard.press("KeyE")
        return self.wait(f"() => window.sarwApp.held === {json.dumps(hid)}", 5)

    def deliver(self) -> None:
        """Carry what is held to the table and put it down: a carried hologram
        keeps its distance along the view, so stand where the table's middle
        is that far from the eyes, look at it, and correct by what is seen."""
        cx, cy = self.zone["center"]
        top = self.zone["height"] + 0.02
        for _ in range(4):
            st = self.state()
            held = st["held"]
            if held is None or held not in st["holograms"]:
                return
            head, pos = st["head"], st["holograms"][held]["position"]
            if self.on_table(pos) and math.dist(pos[:2], (cx, cy)) < 0.2:
                break
            reach = math.dist(head, pos)
            dz = head[2] - top
            stand = math.sqrt(max(reach * reach - dz * dz, 0.04))
            d = math.dist(head[:2], (cx, cy)) or 1.0
            ux, uy = (head[0] - cx) / d, (head[1] - cy) / d
            self.walk_to(cx + ux * stand, cy + uy * stand)
            self.look_at(cx, cy, top)
            self.page.wait_for_timeout(400)
        self.page.keyboard.press("KeyE")
        self.wait("() => window.sarwApp.held === null", 5)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("url")
    ap.add_argument("--games", type=int, default=1, help="games to play to their end")
    ap.add_argument("--stall-s", type=float, default=120.0, help="give up after this long without an event")
    ap.add_argument("--screenshot", type=Path, help="a PNG of the page when the last game ends")
    a = ap.parse_args()
    why = skip_reason()
    if why is not None:
        print(f"error: {why}", file=sys.stderr)
        return 1
    with browser() as b:
        page = b.new_page(viewport={"width": 640, "height": 400})
        page.goto(a.url)
        page.wait_for_function(
            "() => window.sarwApp && window.sarwApp.connected && Object.keys(window.sarwApp.holograms).length > 0",
            timeout=30000,
        )
        zone = page.evaluate("() => fetch('/app/config.json').then(r => r.json()).then(c => c.drop_zone)")
        if not zone:
            print(
                "error: the gateway gives no drop zone for this headset (its params.game, world map)", file=sys.stderr
            )
            return 1
        p = Player(page, zone, a.stall_s)
        seen = 0
        ended = 0
        started_at = time.monotonic()  # a game under way when the page joined counts from here
        collected: dict[str, str] = {}
        last_event = time.monotonic()
        while ended < a.games:
            events = p.state()["events"]
            for text in events[seen:]:
                last_event = time.monotonic()
                print(f"event: {text}")
                kind, *rest = text.split()
                if kind == "start":
                    started_at, collected = time.monotonic(), {}
                elif kind == "collected" and len(rest) >= 2:
                    collected[rest[0]] = rest[1]
                elif kind == "end":
                    ended += 1
                    secs = round(time.monotonic() - started_at, 1)
                    result = " ".join(rest)
                    print(json.dumps({"game": ended, "seconds": secs, "result": result, "collected": collected}))
            seen = len(events)
            if time.monotonic() - last_event > a.stall_s:
                print(f"error: no game event for {a.stall_s:.0f} s", file=sys.stderr)
                return 1
            p.accept_offers()
            if p.state()["held"]:
                p.deliver()
                continue
            target = p.next_target()
            if target is None:
                page.wait_for_timeout(500)  # the rest are held by the robot, or the game is over
                continue
            if p.fetch(*target):
                print(f"grabbed {target[0]}")
                p.deliver()
            else:
                page.wait_for_timeout(300)
        if a.screenshot:
            page.screenshot(path=str(a.screenshot))
        page.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
