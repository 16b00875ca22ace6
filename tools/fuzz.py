"""Fuzz the project's decoders for long: any exception outside the project's
error classes (``sarw_edge.errors.SarwError``) is a finding.

    .venv/bin/python tools/fuzz.py                          # every target, 100,000 inputs each
    .venv/bin/python tools/fuzz.py msgpack json --inputs 2000000 --jobs 2
    .venv/bin/python tools/fuzz.py --seconds 600            # every target, 10 minutes each
    .venv/bin/python tools/fuzz.py --list

Targets are registered by name in ``sarw_testkit/fuzz.py`` (``@target``);
the suite runs each one briefly (``tests/test_fuzz.py``). Each job fuzzes with
its own seed (``--seed`` + job number), so a finding is replayed by target,
seed and input number: ``--replay TARGET SEED INDEX`` reruns that one input
and shows its traceback. Prints one JSON object per target (``name``,
``inputs``, ``refused``, ``failures``, ``inputs_per_s``), the failures' details
on stderr, and exits 1 when there are any.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
import time
from itertools import islice

from sarw_testkit.fuzz import TARGETS, Report, inputs, run


def _job(args: tuple[str, int, int, float]) -> Report:
    name, n, seed, seconds = args
    end = time.monotonic() + seconds if seconds > 0 else None
    return run(name, n, seed, (lambda: time.monotonic() >= end) if end is not None else None)


def fuzz(name: str, n: int, seed: int, jobs: int, seconds: float) -> tuple[list[Report], float]:
    per = -(-n // jobs)
    work = [(name, per, seed + j, seconds) for j in range(jobs)]
    t0 = time.perf_counter()
    if jobs == 1:
        reports = [_job(work[0])]
    else:
        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            reports = pool.map(_job, work)
    return reports, time.perf_counter() - t0


def replay(name: str, seed: int, index: int) -> int:
    data = next(islice(inputs(name, seed), index, None))
    print(f"input #{index} of {name} (seed {seed}): {len(data)} bytes: {data[:200].hex()}", file=sys.stderr)
    TARGETS[name].fn(data)  # raises: the traceback is the point
    print("no exception outside the project's errors (fixed?)", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("targets", nargs="*", help=f"targets (default: all of {', '.join(TARGETS)})")
    ap.add_argument("--inputs", type=int, default=100_000, help="inputs per target (default 100,000)")
    ap.add_argument("--seconds", type=float, default=0.0, help="stop each target after this long (0: no limit)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=1, help="processes per target")
    ap.add_argument("--list", action="store_true", help="list the targets")
    ap.add_argument("--replay", nargs=3, metavar=("TARGET", "SEED", "INDEX"), help="rerun one input")
    args = ap.parse_args(argv)
    if args.list:
        for name, entry in TARGETS.items():
            print(f"{name}: {(entry.fn.__doc__ or '').strip().splitlines()[0] if entry.fn.__doc__ else ''}")
        return 0
    if args.replay:
        return replay(args.replay[0], int(args.replay[1]), int(args.replay[2]))
    unknown = [t for t in args.targets if t not in TARGETS]
    if unknown:
        print(f"error: unknown target(s) {', '.join(unknown)} (known: {', '.join(TARGETS)})", file=sys.stderr)
        return 2
    if args.inputs <= 0 or args.jobs <= 0:
        print("error: --inputs and --jobs: expected a positive number", file=sys.stderr)
        return 2
    found = 0
    n = args.inputs if args.seconds <= 0 else 1 << 62
    for name in args.targets or list(TARGETS):
        reports, took = fuzz(name, n, args.seed, args.jobs, args.seconds)
        total = sum(r.inputs for r in reports)
        failures = sum(len(r.failures) for r in reports)
        found += failures
        row = {
            "name": name,
            "inputs": total,
            "refused": sum(r.rejected for r in reports),
            "failures": failures,
            "inputs_per_s": round(total / took) if took > 0 else 0,
        }
        print(json.dumps(row), flush=True)
        for r in reports:
            if not r.ok:
                print(r.describe(), file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
