#!/usr/bin/env bash
# The whole test suite. Sets up .venv first when it is missing (a fresh clone).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
  python3.11 -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -e '.[test]'
fi
export CI="${CI:-}"
exec .venv/bin/python -m pytest -q -p no:cacheprovider "$@"
