"""The docs stay true to the tree: the architecture page covers every layer
of the contract, deploy/README.md lists every device file, every page the
README names exists, docs/benchmarks.md is what its data writes, and nothing
points at a document outside the repository."""

from __future__ import annotations

import json
import re
import subprocess
import sys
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


def test_every_page_the_readme_names_exists() -> None:
    text = (REPO / "README.md").read_text()
    named = set(re.findall(r"`((?:docs|deploy|protocols)/[\w./-]+\.md)`", text))
    assert "docs/cli.md" in named and "docs/benchmarks.md" in named
    assert sorted(p for p in named if not (REPO / p).is_file()) == []
    assert len(text.splitlines()) < 200


def _report(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(REPO / "tools" / "bench" / "report.py"), *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_the_benchmarks_page_is_written_from_its_data(tmp_path: Path) -> None:
    run = _report("--check")
    assert run.returncode == 0, f"{run.stderr}run `.venv/bin/python tools/bench/report.py` to write docs/benchmarks.md"
    # and the check fails on a page that disagrees with the data
    stale = tmp_path / "benchmarks.md"
    stale.write_text((REPO / "docs" / "benchmarks.md").read_text().replace("154,000 claims/s", "155,000 claims/s"))
    assert _report("--check", "--out", str(stale)).returncode == 1


def test_every_benchmark_figure_says_what_its_baseline_is(tmp_path: Path) -> None:
    history = re.compile(r"\bbefore\b|\bthe old\b|used to|this (?:change|stop)|no longer|earlier|previous", re.I)
    files = sorted((REPO / "docs" / "bench").glob("*.jsonl"))
    assert {p.stem for p in files} <= {p.stem for p in (REPO / "tools" / "bench").glob("*.py")}
    for path in files:
        for n, line in enumerate(path.read_text().splitlines(), 1):
            row = json.loads(line)
            assert {"name", "value", "unit"} <= set(row), f"{path.name}:{n}"
            if "baseline" in row or "ratio" in row:
                assert row.get("baseline_is"), f"{path.name}:{n}: a baseline says what it is"
            assert not history.search(row.get("baseline_is", "")), f"{path.name}:{n}: {row['baseline_is']}"
    # a baseline without its description is refused
    bad = tmp_path / "bench"
    bad.mkdir()
    (bad / "x.jsonl").write_text('{"name": "x_ms", "value": 1, "unit": "ms", "baseline": 2, "ratio": 2}\n')
    run = _report("--data", str(bad), "--out", str(tmp_path / "out.md"))
    assert run.returncode == 2 and "x.jsonl:1" in run.stderr and "baseline_is" in run.stderr
