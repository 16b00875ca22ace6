"""IncrementalObjects: the same rows as object_vpt, recomputing less."""

from __future__ import annotations

import math

import numpy as np

from sarw_edge.vpt.objects import IncrementalObjects, object_vpt
from tests.vpt.scenes import ball, join, room_parts, static, yaw_pitch


def _same(a: list, b: list) -> None:
    assert [o.hologram_id for o in a] == [o.hologram_id for o in b]
    for x, y in zip(a, b, strict=True):
        assert x == y, (x, y)


def test_incremental_rows_equal_full_ones_through_moves_turns_and_steps() -> None:
    scene = static(join(*room_parts()))
    rng = np.random.default_rng(3)
    # a crowd of balls in front of the eye, many hiding others
    pos = {
        f"b{i}": (float(rng.uniform(0.6, 2.8)), float(rng.uniform(-1.5, 1.5)), float(rng.uniform(1.2, 2.0)))
        for i in range(30)
    }
    holos = {hid: ball(hid, p, radius=0.15, n_samples=16) for hid, p in pos.items()}
    inc = IncrementalObjects()
    eye = np.array([-2.0, 0.0, 1.6])
    R = yaw_pitch(0.0)
    for step in range(40):
        kind = step % 4
        if kind == 0:  # a few holograms move
            for hid in rng.choice(sorted(holos), 3, replace=False):
                x, y, z = pos[hid]
                pos[hid] = (x + float(rng.normal(0, 0.3)), y + float(rng.normal(0, 0.3)), z)
                holos[hid] = ball(hid, pos[hid], radius=0.15, n_samples=16)
        elif kind == 1:  # the head turns
            R = yaw_pitch(float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(-0.3, 0.3)))
        elif kind == 2 and step % 8 == 2:  # the eye steps
            eye = eye + np.array([0.1, float(rng.normal(0, 0.1)), 0.0])
        elif kind == 3 and step == 19:  # one goes away, one comes
            holos.pop("b0")
            holos["new"] = ball("new", (1.0, 0.0, 1.6), radius=0.15, n_samples=16)
        order = [holos[h] for h in sorted(holos)]
        _same(inc.update(scene, eye, R, order), object_vpt(scene, eye, R, order))
    assert inc.partial > inc.full
    assert inc.rows_computed < 40 * 30 / 2  # far fewer rows than recomputing everything


def test_a_turn_alone_recomputes_no_visibility() -> None:
    scene = static(join(*room_parts()))
    holos = [ball(f"b{i}", (1.5, -1.0 + 0.5 * i, 1.6)) for i in range(5)]
    inc = IncrementalObjects()
    eye = np.array([0.0, 0.0, 1.6])
    inc.update(scene, eye, yaw_pitch(0.0), holos)
    rows = inc.rows_computed
    got = inc.update(scene, eye, yaw_pitch(1.0), holos)
    assert inc.rows_computed == rows
    _same(got, object_vpt(scene, eye, yaw_pitch(1.0), holos))
