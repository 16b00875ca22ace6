"""The headset app's pure modules (axes, picking and carrying, the rosbridge
client against a fake socket, meshes, URL handling), run in Chromium: the
checks are ``tests/browser/units.js``."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from sarw_testkit.browser import StandInSite

UNITS = (Path(__file__).parent / "units.js").read_text()


@pytest.fixture(scope="module")
def results(chromium: Any) -> Iterator[dict[str, str]]:
    with StandInSite({}) as site:
        page = chromium.new_page()
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(f"http://127.0.0.1:{site.port}/blank")
        out = page.evaluate(UNITS)
        page.close()
        assert errors == []
        yield out


NAMES = [
    "axes: ROS x forward, y left, z up are three's -z, -x, y",
    "axes: a rotation turns as M R M^-1, and back",
    "axes: MODEL_BASIS is M (a z-up model stands up in three)",
    "axes: a camera's heading in three is the head's yaw in ROS, looking along ROS x",
    "axes: pose messages both ways",
    "controls: picking within reach, nearest in angle; beyond reach is said so",
    "controls: a carried hologram keeps its offset in front of the head, upright",
    "controls: walking and looking",
    "rosbridge: backoff doubles, with jitter, up to the cap",
    "rosbridge: frames and fragments",
    "rosbridge: subscribe, publish, call, refusal, loss and reconnection",
    "xr: detected meshes as one shape_msgs/Mesh in ROS axes",
    "app: who, where, and what is shown of a URL",
    "app: the room's mesh as a spatial mesh, ROS axes as given",
]


def test_every_check_ran(results: dict[str, str]) -> None:
    assert sorted(results) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_module(results: dict[str, str], name: str) -> None:
    assert results.get(name) == "", results.get(name, "did not run")
