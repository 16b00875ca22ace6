"""The scale harness: a small configuration (2 humans, 3 robots, 20
holograms) holds what must hold at any scale, under the lockstep driver and
live over real processes; the pure pieces (fan-out bookkeeping, fits, the
room) on known inputs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from sarw_edge.apps.scale.config import ScaleConfig
from sarw_edge.apps.scale.curves import fit_exponent
from sarw_edge.apps.scale.figures import fanout, figures
from sarw_edge.apps.scale.layout import deployment
from sarw_edge.apps.scale.room import room_side, scenario
from sarw_testkit.procs import sarw_edge

SMALL = ScaleConfig(humans=2, robots=3, holograms=20, seconds=3.0, warmup_s=2.0, workers=2)
#: resident memory a node of the small configuration stays under (measured
#: here: 140 to 215 MB; numpy, trimesh and zenoh are most of it)
RSS_BOUND_MB = 400.0


def _holds(f: dict[str, Any]) -> None:
    """What must hold at any scale."""
    # every human gets VPT updates
    assert f["humans_without_vpt"] == [], f["vpt_hz_per_human"]
    assert all(r > 0 for r in f["vpt_hz_per_human"].values())
    # no hologram has two owners
    assert f["checks"]["conflicts"] == 0
    # every move reaches every watched subscriber (the probe on the bus, the
    # headset apps through their gateway), in order
    assert f["moves"] > 0
    assert f["moves_missed"] == 0 and f["moves_out_of_order"] == 0
    assert f["checks"]["out_of_order"] == 0
    assert f["errors"] == []


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], dict[str, Any]]:
    from sarw_edge.apps.scale.lockstep_run import run_lockstep

    cap, nodes = run_lockstep(SMALL, tmp_path_factory.mktemp("scale"))
    return figures(cap), nodes


def test_small_configuration_under_lockstep(lockstep: tuple[dict[str, Any], dict[str, Any]]) -> None:
    f, nodes = lockstep
    _holds(f)
    # simulated time waits for every node: each human gets every update
    assert f["vpt_hz_min"] == pytest.approx(SMALL.vpt_hz, rel=0.05)
    # every node keeping a hologram table ends at the versions last published
    assert f["checks"]["stale_tables"] == 0
    assert f["checks"]["headset_bad_messages"] == 0
    kinds = {n.KIND for n in nodes.values()}
    assert {"coordinator", "vpt-worker", "gateway", "robot-agent", "sim-human", "sim-robot"} <= kinds
    assert f["vpt_workers"] == 2 and f["gateways"] == 1
    # every deployment node was metered, and the bus counted
    for k in ("coordinator", "vpt-worker", "gateway", "robot-agent"):
        assert f["cpu_pct_by_kind"][k] > 0
    assert f["bus_msgs_per_s"] > 0 and f["bus_bytes_per_s"] > f["bus_msgs_per_s"]
    assert f["claims"] > 0  # the coordinator's claim latency was measured


def test_small_configuration_live(tmp_path: Path) -> None:
    from sarw_edge.apps.scale.live_run import run_live

    # shorter than under lockstep: starting 13 processes is most of its time
    f = figures(run_live(SMALL.with_(seconds=2.0, warmup_s=1.0), tmp_path, start_timeout_s=240.0))
    _holds(f)
    assert f["move_p99_ms"] is not None and f["move_p99_ms"] > 0
    assert f["claims"] > 0 and f["claim_p99_ms"] is not None
    # memory per node stays under its bound, for every node of the deployment
    assert set(f["rss_mb_max_by_kind"]) >= {"coordinator", "vpt-worker", "gateway", "robot-agent"}
    assert f["rss_mb_max"] < RSS_BOUND_MB, f["rss_mb_max_by_kind"]


def test_fanout_counts_every_subscriber_and_finds_misses_and_reordering() -> None:
    a, b, c = (1.0, 0.0, 0.0), (2.0, 0.0, 0.0), (3.0, 0.0, 0.0)
    published = {"h": [(1, a, 10.0), (2, b, 10.1), (3, c, 10.2)]}
    moves = {("h", a): (9.99, "r1"), ("h", b): (10.09, "r1"), ("h", c): (10.19, "r1")}
    subs = {
        "probe": {"h": [(a, 10.0), (b, 10.1), (c, 10.2)]},
        "app-h1": {"h": [(a, 10.005), (c, 10.25), (b, 10.3)]},  # b late, after c
        "app-h2": {"h": [(a, 10.001), (b, 10.101)]},  # never got c
    }
    every, each, missed, ooo = fanout(published, moves, subs, t_from=0.0)
    assert missed == 1 and ooo == 1
    assert len(every) == 2  # a and b reached all three
    assert every[0] == pytest.approx(15.0) and every[1] == pytest.approx(210.0)
    assert each["probe"] == pytest.approx([10.0, 10.0, 10.0])
    # a move sent after the window (still on its way when the run ends) is not a miss
    every, _, missed, _ = fanout(published, moves, subs, t_from=0.0, t_to=10.1)
    assert missed == 0 and len(every) == 2


def test_fitted_exponents() -> None:
    xs = [1.0, 2.0, 4.0, 8.0]
    fit = fit_exponent(xs, [3.0 * x**2 for x in xs])
    assert fit is not None and fit.exponent == pytest.approx(2.0)
    flat = fit_exponent(xs, [5.0, 5.0, None, 5.0])
    assert flat is not None and flat.exponent == pytest.approx(0.0) and flat.points == 3
    assert fit_exponent([1.0], [1.0]) is None


def test_rooms_grow_to_fit_and_the_deployment_is_complete() -> None:
    assert room_side(ScaleConfig(humans=1, robots=1, holograms=6)) == 8.0
    big = ScaleConfig(humans=8, robots=8, holograms=100, workers=3)
    assert room_side(big) >= 16.0
    sc = scenario(big)
    assert len(sc.humans) == 8 and len(sc.robots) == 8 and len(sc.holograms) == 102  # and the probe's two
    specs = deployment(big, sc, "x.yaml")
    kinds = [s.kind for s in specs]
    assert kinds.count("vpt-worker") == 3 and kinds.count("gateway") == 2
    assert kinds.count("robot-agent") == 8 and "sim-headset" not in kinds
    served = [h["human_id"] for s in specs if s.kind == "gateway" for h in s.params["headsets"]]
    assert sorted(served) == sorted(h.id for h in sc.humans)


def test_cli_refuses_a_bad_configuration() -> None:
    r = sarw_edge("sim", "scale", "run", "--humans", "0")
    assert r.returncode == 2 and "error: humans" in r.stderr and "Traceback" not in r.stderr
