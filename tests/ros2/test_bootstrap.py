"""The ROS wheels' .pth bootstrapper re-executes every interpreter of the venv
(ROS or not) with its own LD_LIBRARY_PATH: the project's native libraries
still load after it. Its start-up cost is measured by tools/bench/ros2.py."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

import pytest

from sarw_testkit.procs import REPO


@pytest.mark.skipif(
    importlib.util.find_spec("ros_wheels_bootstrapper") is None, reason="the ros2 extra is not installed"
)
def test_cv2_embree_and_zenoh_load_after_the_bootstrap_re_exec() -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    code = (
        "import os, cv2, embreex, zenoh, numpy, rclpy\n"
        "from sarw_edge.vpt.raycast import embree_available\n"
        "print(os.environ.get('_ROS_WHEELS_BOOTSTRAP_COMPLETE'), embree_available(), cv2.imdecode is not None)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["1", "True", "True"]  # re-executed once, embree and OpenCV working
