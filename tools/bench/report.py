"""Write ``docs/benchmarks.md`` from the measured figures in ``docs/bench/*.jsonl``.

    .venv/bin/python tools/bench/report.py            # write the page
    .venv/bin/python tools/bench/report.py --check    # exit 1 when the page is stale

Each ``docs/bench/<script>.jsonl`` holds the figures of ``tools/bench/<script>.py``,
one JSON object a line, in the fields the benchmarks print (``name``, ``value``,
``unit`` and, where it compares, ``baseline`` and ``ratio``, above 1 better)
plus what a reader needs beside the number:

* ``baseline_is`` (required with a baseline or a ratio): what the baseline is,
  and whether it ran in the same run;
* ``what``, ``case``, ``conditions``, ``command`` (the script's flags), ``budget``:
  what was measured, how, and the design target;
* ``value_max``, ``p50``, ``p50_max``, ``baseline_max``, ``baseline_p50``,
  ``baseline_p50_max``, ``ratio_max``: the range over several runs (the
  ``*_max`` is the upper end), ``ratio_approx`` for a ratio given as "about";
* ``result``, ``result_baseline``: an outcome that is not a number ("0 of 14 lost");
* ``note``: a paragraph under the script's table.

A line with another key, a missing field, or a baseline without ``baseline_is``
is refused with its file and line. The page is the only output; this script
reads nothing else and measures nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "docs" / "bench"
PAGE = REPO / "docs" / "benchmarks.md"

REQUIRED = {"name": str, "unit": str}
NUMBERS = {
    "value",
    "value_max",
    "p50",
    "p50_max",
    "baseline",
    "baseline_max",
    "baseline_p50",
    "baseline_p50_max",
    "ratio",
    "ratio_max",
}
TEXTS = {"case", "what", "conditions", "command", "budget", "baseline_is", "result", "result_baseline", "note"}
FLAGS = {"ratio_approx"}


class BadLine(ValueError):
    """A line of a ``docs/bench`` file that the page cannot be made from."""


def read(path: Path) -> list[dict[str, Any]]:
    """The figures of one file, each line checked."""
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        where = f"{path.name}:{n}"
        try:
            row = json.loads(line)
        except json.JSONDecodeError as e:
            raise BadLine(f"{where}: not JSON: {e}") from None
        if not isinstance(row, dict):
            raise BadLine(f"{where}: not a JSON object")
        unknown = set(row) - set(REQUIRED) - NUMBERS - TEXTS - FLAGS
        if unknown:
            raise BadLine(f"{where}: unknown fields {sorted(unknown)}")
        for key, typ in REQUIRED.items():
            if not isinstance(row.get(key), typ) or not row[key]:
                raise BadLine(f"{where}: {key!r} must be a non-empty string")
        if "value" not in row:
            raise BadLine(f"{where}: no 'value'")
        for key in NUMBERS & set(row):
            v = row[key]
            if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)):
                raise BadLine(f"{where}: {key!r} must be a number")
        for key in TEXTS & set(row):
            if not isinstance(row[key], str) or not row[key]:
                raise BadLine(f"{where}: {key!r} must be a non-empty string")
        for key in FLAGS & set(row):
            if not isinstance(row[key], bool):
                raise BadLine(f"{where}: {key!r} must be true or false")
        if ("baseline" in row or "ratio" in row or "result_baseline" in row) and "baseline_is" not in row:
            raise BadLine(f"{where}: a baseline needs 'baseline_is', saying what it is")
        rows.append(row)
    if not rows:
        raise BadLine(f"{path.name}: no figures")
    return rows


def _decimals(x: float) -> int:
    text = repr(float(x))
    return 0 if float(x).is_integer() or "e" in text else len(text.split(".")[1])


def _num(x: float, decimals: int | None = None) -> str:
    d = _decimals(x) if decimals is None else decimals
    return f"{x:,.{d}f}"


def _span(row: dict[str, Any], key: str) -> str:
    """``lo`` or ``lo-hi``, both ends with as many decimals as the finer one
    (JSON keeps no trailing zeros: 2.10 is read as 2.1)."""
    lo, hi = row.get(key), row.get(f"{key}_max")
    if lo is None:
        return ""
    if hi is None:
        return _num(lo)
    d = max(_decimals(lo), _decimals(hi))
    return f"{_num(lo, d)}-{_num(hi, d)}"


def _figure(row: dict[str, Any], prefix: str, result_key: str) -> str:
    v = _span(row, prefix or "value")
    text = f"{v} {row['unit']}" if v else ""
    p50 = _span(row, f"{prefix}_p50" if prefix else "p50")
    if p50:
        text += f" (p50 {p50})"
    if row.get(result_key):
        text = f"{text}, {row[result_key]}" if text else row[result_key]
    return text


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table(rows: list[dict[str, Any]]) -> list[str]:
    out = ["| benchmark | measured | baseline | ratio | budget |", "| --- | --- | --- | --- | --- |"]
    for r in rows:
        label = f"`{r['name']}`" + (f", {r['case']}" if "case" in r else "")
        how = "; ".join(x for x in (r.get("what"), r.get("command") and f"`{r['command']}`", r.get("conditions")) if x)
        if how:
            label += f" ({how})"
        base = _figure(r, "baseline", "result_baseline")
        if "baseline_is" in r:
            base = f"{base}: {r['baseline_is']}" if base else r["baseline_is"]
        ratio = _span(r, "ratio")
        if ratio and r.get("ratio_approx"):
            ratio = f"~{ratio}"
        cells = [label, _figure(r, "", "result"), base, ratio, r.get("budget", "")]
        out.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return out


def render(data: Path) -> str:
    """The page, from every ``*.jsonl`` in ``data``."""
    files = sorted(data.glob("*.jsonl"))
    if not files:
        raise BadLine(f"{data}: no *.jsonl files")
    lines = [
        "# Benchmarks",
        "",
        "<!-- written by tools/bench/report.py from docs/bench/*.jsonl: edit those and run it, not this file -->",
        "",
        "Every script in `tools/bench/` prints one JSON object per line: `name`, `value`, `unit` and, where it",
        "compares, `baseline` and `ratio`, oriented so that above 1 is better. The figures below are kept in",
        "`docs/bench/<script>.jsonl`, one line each, with what the baseline is and how it was measured;",
        "`.venv/bin/python tools/bench/report.py` writes this page from them, and `--check` (run by the test",
        "suite) fails when the page and its data disagree. All were measured on 2 cores; a row that names no",
        "conditions was measured once, with the machine otherwise idle. A range is the lowest and the highest of",
        "several runs.",
    ]
    for path in files:
        rows = read(path)
        script = path.stem
        lines += ["", f"## `{script}.py`", "", f"`.venv/bin/python tools/bench/{script}.py`", ""]
        lines += table(rows)
        notes = [r["note"] for r in rows if "note" in r]
        for note in notes:
            lines += ["", note]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 when the page is stale")
    ap.add_argument("--data", type=Path, default=DATA, help="the folder of *.jsonl files (docs/bench)")
    ap.add_argument("--out", type=Path, default=PAGE, help="the page (docs/benchmarks.md)")
    args = ap.parse_args(argv)
    try:
        text = render(args.data)
    except (BadLine, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    current = args.out.read_text() if args.out.is_file() else None
    if args.check:
        if current != text:
            print(f"stale: {args.out} (run .venv/bin/python tools/bench/report.py)", file=sys.stderr)
            return 1
        return 0
    if current != text:
        args.out.write_text(text)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
