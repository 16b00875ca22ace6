"""A screenshot of the headset app as a player sees it, in headless Chromium
(Debian's package, driven by Playwright; the browser tests' flags).

    sarw-edge up deploy/play.yaml &                       # the workspace
    .venv/bin/python tools/screenshot_app.py 'http://127.0.0.1:9090/?human=p1&mesh=room' docs/headset-app.png

It waits until the page is connected with every hologram shown, walks to
``--at X Y`` and looks at ``--look X Y Z`` (ROS axes of the page's world),
waits ``--settle`` seconds, then writes the PNG. Exits 1 with ``error: ...``
when the page does not get there.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sarw_testkit.browser import browser, skip_reason

REPO = Path(__file__).resolve().parents[1]

READY = (
    "() => window.sarwApp && window.sarwApp.connected && Object.keys(window.sarwApp.holograms).length > 0"
    " && Object.values(window.sarwApp.holograms).every(h => h.loaded && !h.stale)"
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("url")
    ap.add_argument("out", type=Path)
    ap.add_argument("--at", type=float, nargs=2, default=(-1.0, 1.5), metavar=("X", "Y"))
    ap.add_argument("--look", type=float, nargs=3, default=(1.0, -1.3, 0.8), metavar=("X", "Y", "Z"))
    ap.add_argument("--size", type=int, nargs=2, default=(1280, 720), metavar=("W", "H"))
    ap.add_argument("--settle", type=float, default=3.0, help="seconds to wait before the picture")
    a = ap.parse_args()
    why = skip_reason()
    if why is not None:
        print(f"error: {why}", file=sys.stderr)
        return 1
    with browser() as b:
        page = b.new_page(viewport={"width": a.size[0], "height": a.size[1]})
        page.goto(a.url)
        try:
            page.wait_for_function(READY, timeout=30000)
            page.evaluate("([x, y]) => window.sarwApp.debug.walkTo(x, y)", list(a.at))
            page.evaluate("([x, y, z]) => window.sarwApp.debug.lookAt(x, y, z)", list(a.look))
        except Exception as err:  # Playwright's timeout or a page error
            print(f"error: the page did not show the workspace: {err}", file=sys.stderr)
            return 1
        page.wait_for_timeout(a.settle * 1000)
        a.out.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(a.out))
        page.close()
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
