"""The fuzzing stays: every decoder of outside input gets a
short run of mutated and random inputs; none may raise anything but the
project's own errors. ``tools/fuzz.py`` runs the same targets for millions."""

from __future__ import annotations

import time
import warnings

import pytest

from sarw_testkit.fuzz import TARGETS, run

#: inputs every target gets; inputs per target at most, within a wall-clock cap for the slow parsers
MIN_INPUTS = 64
INPUTS = 1500
CAP_S = 0.75


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_no_input_raises_outside_the_project_errors(name: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpy's and trimesh's warnings on garbage are not failures
        # a fixed count first, whatever the machine's speed; then more while the cap allows
        base = run(name, MIN_INPUTS, seed=11)
        end = time.monotonic() + CAP_S
        rep = run(name, INPUTS, seed=12, deadline=lambda: time.monotonic() >= end)
    assert base.ok, base.describe()
    assert base.inputs == MIN_INPUTS and base.rejected > 0
    assert rep.ok, rep.describe()


def test_the_tool_reports_a_finding_with_its_replay() -> None:
    from sarw_testkit import fuzz

    @fuzz.target("broken", corpus=lambda: [b"\x00"])
    def broken(data: bytes) -> None:
        if data[:1] == b"\x00":
            raise KeyError("a bug")

    try:
        rep = run("broken", 50)
        assert not rep.ok
        (f,) = rep.failures.values()
        assert f.kind == "KeyError" and f.first_index == 0 and "a bug" in f.traceback
        assert "input #0 (seed 0) 00" in rep.describe()
    finally:
        del fuzz.TARGETS["broken"]
