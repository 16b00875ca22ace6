#!/usr/bin/env bash
# The whole test suite. Creates .venv and installs the project with its test
# extra first when that is missing (a fresh clone, or a venv made without it).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
fi
if ! .venv/bin/python -c "import sarw_edge, pytest, hypothesis, roslibpy, zenoh_cli, skimage, ai_edge_litert, rclpy" >/dev/null 2>&1; then
  .venv/bin/python -m pip install -q -e '.[test]'
fi
# DDS traffic of the ROS 2 tests stays on this host (the tests also use private network namespaces)
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
exec .venv/bin/python -m pytest -q -p no:cacheprovider "$@"
