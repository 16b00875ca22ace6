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
if ! .venv/bin/python -c "import sarw_edge, pytest, hypothesis, roslibpy, zenoh_cli, skimage, ai_edge_litert, rclpy, playwright" >/dev/null 2>&1; then
  .venv/bin/python -m pip install -q -e '.[test]'
fi
# the headset app's browser tests drive Debian's Chromium (skipped, with the reason, where it cannot be had)
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing Debian's chromium for the browser tests"
    (apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium) >/dev/null 2>&1 ||
      echo "chromium did not install: the browser tests will be skipped"
  fi
fi
# DDS traffic of the ROS 2 tests stays on this host (the tests also use private network namespaces)
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
exec .venv/bin/python -m pytest -q -p no:cacheprovider "$@"
