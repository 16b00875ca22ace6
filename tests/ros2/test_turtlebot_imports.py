"""The simulated ROS 2 TurtleBot is a plain rclpy process: it imports none of
sarw-edge's node, bus, kinds, runtime or bridge code (only pure pieces)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from sarw_testkit.procs import REPO
from tests.ros2.netns import ros2_available

FORBIDDEN = ("sarw_edge.node", "sarw_edge.bus", "sarw_edge.kinds", "sarw_edge.runtime", "sarw_edge.ros2", "zenoh")


@pytest.mark.skipif(not ros2_available(), reason="needs the ros2 extra")
def test_the_turtlebot_imports_no_node_or_bus_code() -> None:
    code = "import sys, json, sarw_edge.sim.ros2_turtlebot; print(json.dumps(sorted(sys.modules)))"
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    mods = json.loads(r.stdout.splitlines()[-1])
    bad = [m for m in mods if m.startswith(FORBIDDEN)]
    assert bad == []
    assert "rclpy" in mods and "sarw_edge.sim.base" in mods
