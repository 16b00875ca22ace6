"""The workspace model's file readers: everything in :mod:`sarw_edge.workspace`
that touches the file system is here, the rest parses what these read.

* scenarios: a built-in name (``paper-1h1r``, ``sarw_edge/data/scenarios``)
  or a YAML file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from sarw_edge.errors import ConfigError
from sarw_edge.workspace.scenario import Scenario, parse_scenario

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "data" / "scenarios"


def builtin_scenarios() -> list[str]:
    """The names of the scenarios shipped with sarw-edge."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def read_yaml(path: Path, field: str) -> Any:
    """A YAML file's contents; a missing, unreadable or malformed file is a
    :class:`ConfigError` naming it and ``field``."""
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(f"{field}: {str(path)!r}: cannot read: {err.strerror}", field=field) from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f"{field}: {path}: not valid YAML: {err}", field=field) from None


def load_scenario(name_or_path: str) -> Scenario:
    """A built-in scenario by name (``paper-1h1r``) or a YAML file by path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = SCENARIO_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        known = ", ".join(builtin_scenarios())
        raise ConfigError(f"scenario {name_or_path!r}: no such file (built in: {known})", field="scenario")
    return parse_scenario(read_yaml(path, "scenario"), where=path.name)
