"""The simulated human alone: its traits, and that it finds and collects
everything in a room it has never seen (no coordinator: claims granted)."""

from __future__ import annotations

import math

import numpy as np

from sarw_edge.sim.human import ClaimIntent, HoloView, HumanAgent, MoveIntent, ReleaseIntent
from sarw_edge.sim.traits import HumanTraits, sample_traits
from sarw_edge.workspace.files import load_scenario
from sarw_edge.workspace.world import World


def test_traits_are_drawn_within_their_published_ranges_and_seeded() -> None:
    a = [sample_traits(np.random.default_rng(s)) for s in range(50)]
    assert all(1.1 <= t.walk_speed <= 1.6 for t in a)
    assert all(math.radians(70) <= t.head_rate <= math.radians(90) + 1e-12 for t in a)
    assert all(1.3 < t.eye_height < 1.85 for t in a)
    assert sample_traits(np.random.default_rng(3)) == sample_traits(np.random.default_rng(3))
    assert len({t.grab_time for t in a}) == 50


def play_alone(name: str, seed: int, limit: float = 900.0) -> tuple[float, HumanAgent, dict[str, HoloView]]:
    w = World.build(load_scenario(name))
    rng = np.random.default_rng(seed)
    spec = w.scenario.humans[0]
    h = HumanAgent(spec.id, w, sample_traits(rng), spec.start, math.radians(spec.yaw_deg), rng)
    table = {hid: HoloView(w.start_pose(hid)) for hid in w.models}
    t = 0.0
    while t < limit:
        t += 0.2
        for it in h.step(t, table):
            if isinstance(it, ClaimIntent):
                table[it.hologram_id].owner = h.id
                h.on_claim(it.hologram_id, True, t, table)
            elif isinstance(it, MoveIntent):
                table[it.hologram_id].T_map_hologram = it.T_map_hologram
            elif isinstance(it, ReleaseIntent):
                table[it.hologram_id].T_map_hologram = it.T_map_hologram
                table[it.hologram_id].owner = ""
                h.on_released(it.hologram_id, True, t, table)
        if all(w.on_table(v.T_map_hologram[:3, 3]) and not v.owner for v in table.values()):
            break
    return t, h, table


def test_a_human_alone_collects_everything() -> None:
    t, h, table = play_alone("compact-1h1r", 1)
    assert t < 900.0
    assert sorted(h.collected) == sorted(table)


def test_the_human_never_walks_through_furniture_and_respects_its_limits() -> None:
    _, h, _ = play_alone("compact-1h1r", 2)
    tr = np.array(h.trace)
    step = np.hypot(np.diff(tr[:, 1]), np.diff(tr[:, 2])) / np.maximum(np.diff(tr[:, 0]), 1e-9)
    assert step.max() <= h.traits.walk_speed + 1e-6
    grid = h.world.walk_grid(0.2)  # a little less than the body radius: the path's snap tolerance
    assert all(grid.is_free_xy(float(x), float(y)) for _, x, y in tr[::5])


def test_default_traits_are_the_tables_central_values() -> None:
    t = HumanTraits()
    assert t.walk_speed == 1.36 and math.isclose(math.degrees(t.head_rate), 80.0)
