"""The docs stay true to the tree: the architecture page covers every layer
of the contract, deploy/README.md lists every device file, and nothing points
at a document outside the repository."""

from __future__ import annotations

import re
from pathlib import Path

from tests.test_layers import LAYERS

REPO = Path(__file__).resolve().parents[1]


def test_the_architecture_page_names_every_package_of_the_layer_contract() -> None:
    text = (REPO / "docs" / "architecture.md").read_text()
    for _layer, pkgs in LAYERS:
        for pkg in pkgs - {""}:
            name = f"`{pkg}.py`" if pkg in ("cli", "__main__", "errors", "params") else f"`{pkg}/`"
            assert name in text, f"docs/architecture.md: the layer table misses {name}"
    for section in ("## Layers", "## Frames and conventions", "## Devices", "hologram move", "VPT update"):
        assert section in text
    assert "protocols/SPEC.md" in text


def test_deploy_readme_lists_every_device_file() -> None:
    text = (REPO / "deploy" / "README.md").read_text()
    table = text.split("## The example files", 1)[1]
    listed = set(re.findall(r"^\| `([\w.-]+\.yaml)` \|", table, re.M))
    assert listed == {p.name for p in (REPO / "deploy").glob("*.yaml")}


def test_nothing_points_outside_the_repository() -> None:
    bad = re.compile(r"DESIGN\.md|\bnotes/[\w-]+\.md|\.\./shared|notes on ")
    hits = []
    for top in ("sarw_edge", "tests", "tools", "deploy", "protocols", "docs", "README.md"):
        root = REPO / top
        for path in [root] if root.is_file() else root.rglob("*"):
            if path.suffix in (".py", ".md", ".yaml", ".json") and path != Path(__file__):
                hits += [f"{path.relative_to(REPO)}: {m.group(0)}" for m in bad.finditer(path.read_text())]
    assert hits == []
