"""What the study writes, as a user reads it: every file listed in
docs/cli.md, results.json rounded to what was measured, progress as plain lines
off a terminal, figures with units, legends, titles naming their trial, and
labels that keep off each other."""

from __future__ import annotations

import io
import json
import re
import sys
from pathlib import Path
from typing import Any

import pytest

from sarw_edge.apps.study.figures import fig_costs, fig_map
from sarw_edge.apps.study.study import STUDY_FILES, StudyConfig, Trial, progress_to, run_study
from sarw_edge.workspace.files import load_scenario

CLI_DOC = Path(__file__).resolve().parents[2] / "docs" / "cli.md"
SCENARIO = "compact-1h1r"


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("study")
    log = io.StringIO()  # not a terminal
    run_study(StudyConfig(trials=1, seed=7, scenario=SCENARIO, alignment=False), out, progress_to(log))
    return out, log.getvalue()


def test_every_file_the_study_writes_is_in_the_cli_doc(study: tuple[Path, str]) -> None:
    out, _ = study
    written = sorted(p.name for p in out.iterdir())
    assert written == sorted(STUDY_FILES)
    section = CLI_DOC.read_text().split("## The study", 1)[1].split("\n## ", 1)[0]
    for name in written:
        assert f"`{name}`" in section, name


def _decimals(x: float) -> int:
    text = repr(x)
    return len(text.split(".")[1]) if "." in text and "e" not in text else 0


def test_results_json_keeps_the_precision_measured(study: tuple[Path, str]) -> None:
    out, _ = study
    res = json.loads((out / "results.json").read_text())
    for g in ("human", "human_robot"):
        stats = res["groups"][g]
        assert all(_decimals(t) <= 1 for t in stats["times_s"]), stats  # the clock resolves 0.1 s here
        for k in ("mean_s", "median_s", "std_s"):
            assert _decimals(stats[k]) <= 2, (k, stats[k])
    assert _decimals(res["welch_t"]) <= 3 and _decimals(res["welch_df"]) <= 3
    assert len(re.sub(r"[^0-9]", "", f"{res['p_value']:e}".split("e")[0]).rstrip("0")) <= 3
    # no float in the file is longer than that (such as 161.69999999999496)
    assert not re.search(r"\d\.\d{7,}", (out / "results.json").read_text())


def test_progress_off_a_terminal_is_plain_lines(study: tuple[Path, str]) -> None:
    _, log = study
    assert "\r" not in log
    assert log.splitlines() == ["[0/2] human trial 1", "[1/2] human_robot trial 1", "[2/2] done"]

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty = Tty()
    report = progress_to(tty)
    report(1, 4, "x")
    report(4, 4, "done")
    assert tty.getvalue().startswith("\r[") and tty.getvalue().endswith("done\n")


def _trial(out: Path) -> Trial:
    rows = json.loads((out / "trials.json").read_text())
    return next(Trial(**{**r, "events": []}) for r in rows if r["group"] == "human_robot")


def _texts(ax: Any) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_the_map_has_units_a_full_legend_its_trial_and_no_overlapping_labels(
    study: tuple[Path, str], tmp_path: Path
) -> None:
    out, _ = study
    trial = _trial(out)
    sc = load_scenario(SCENARIO)
    labels = fig_map(tmp_path / "map.png", sc, trial)
    assert (tmp_path / "map.png").read_bytes()[:4] == b"\x89PNG"
    ax = labels[0].axes
    assert ax.get_xlabel() == "x (m, map)" and ax.get_ylabel() == "y (m, map)"
    assert f"Human+Robot trial {trial.index + 1} (seed {trial.seed})" in ax.get_title()
    legend = _texts(ax)
    for want in ("hologram at the start", "human at the start, facing", "human h1: path", "robot r1: path"):
        assert any(want in t for t in legend), (want, legend)
    assert any(t.startswith("furniture") for t in legend) and any(t.startswith("blocked") for t in legend)
    # every furniture name and hologram label is drawn, none on another
    names = [t.get_text() for t in labels]
    assert sorted(names) == sorted([f.name for f in sc.furniture] + [h.id for h in sc.holograms])
    boxes = [t.get_window_extent() for t in labels]
    clash = [(names[i], names[j]) for i in range(len(boxes)) for j in range(i) if boxes[i].overlaps(boxes[j])]
    assert clash == []


def test_the_costs_figure_names_its_trial(study: tuple[Path, str], tmp_path: Path, monkeypatch: Any) -> None:
    out, _ = study
    trial = _trial(out)
    import matplotlib.pyplot as plt

    seen: dict[str, Any] = {}
    monkeypatch.setattr(plt, "close", lambda fig: seen.setdefault("fig", fig))
    fig_costs(tmp_path / "c.png", trial.first_vpt["h1"], "human h1, Human+Robot trial 1 (seed 9)")
    ax = seen["fig"].axes[0]
    assert "Human+Robot trial 1 (seed 9)" in ax.get_title()
    assert ax.get_xlabel() == "hologram" and "viewing angle" in ax.get_ylabel()
    assert _texts(ax) == ["in sight", "occluded"]


def test_without_matplotlib_the_study_says_what_to_install(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: Any
) -> None:
    from sarw_edge.apps.study.cli import main

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib raises ImportError
    assert main(["study", "--trials", "1", "--scenario", SCENARIO, "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "sarw-edge[study]" in err and "Traceback" not in err
    assert not (tmp_path / "s" / "results.json").exists()  # said before any game ran
