"""Object-level VPT on scenes with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarw_edge.errors import GeometryError
from sarw_edge.protocol.frames import HologramState, Pose
from sarw_edge.vpt.fov import HOLOLENS1, HOLOLENS2
from sarw_edge.vpt.models import CasterCache, hologram_from_state
from sarw_edge.vpt.objects import ObjectParams, angles, object_vpt
from sarw_edge.vpt.scene import make_hologram
from tests.vpt.scenes import (
    TABLE_CENTER,
    ball,
    block,
    box,
    join,
    look_at,
    room_parts,
    room_with_table,
    sphere_model,
    static,
    yaw_pitch,
)

EYE = (0.0, 0.0, 1.6)


def test_straight_ahead_costs_the_minimum_and_behind_the_maximum() -> None:
    scene = static(join(*room_parts()))
    around = [
        ball(f"b{k}", (1.5 * math.cos(a), 1.5 * math.sin(a), 1.6))
        for k, a in enumerate(np.linspace(0, 2 * math.pi, 12, endpoint=False))
    ]
    objs = object_vpt(scene, EYE, np.eye(3), around)
    costs = [o.cost for o in objs]
    assert costs[0] == 0.0 and objs[0].angle_center == pytest.approx(0.0, abs=1e-9)
    assert int(np.argmax(costs)) == 6  # the one at 180 degrees
    assert objs[6].angle_center == pytest.approx(math.pi)
    # behind: pi minus the sphere's angular radius
    assert objs[6].angle_sphere == pytest.approx(math.pi - math.asin(0.1 / 1.5))
    assert objs[6].cost == pytest.approx(objs[6].angle_sphere / math.pi)
    # cost grows with the angle on each side
    assert costs[:7] == sorted(costs[:7])
    assert objs[0].in_fov and not objs[6].in_fov
    assert all(o.visible_fraction == 1.0 and not o.occluded for o in objs)
    assert objs[0].distance == pytest.approx(1.5)


def test_eye_inside_the_sphere_costs_nothing() -> None:
    a_c, a_s = angles(np.zeros(3), np.array([1.0, 0, 0]), np.array([[-0.1, 0, 0]]), np.array([0.5]))
    assert a_c[0] == pytest.approx(math.pi) and a_s[0] == 0.0


def test_a_hologram_behind_a_box_is_occluded_until_the_box_moves() -> None:
    target = ball("target", (2.0, 0.0, 1.6))
    room = room_parts()
    hidden = static(join(*room, box((0.2, 0.6, 0.6), (1.0, 0.0, 1.6))))
    moved = static(join(*room, box((0.2, 0.6, 0.6), (1.0, 1.5, 1.6))))
    (o,) = object_vpt(hidden, EYE, np.eye(3), [target])
    assert o.occluded and o.visible_fraction == 0.0 and o.in_fov
    (o,) = object_vpt(moved, EYE, np.eye(3), [target])
    assert not o.occluded and o.visible_fraction == 1.0


def test_another_hologram_occludes_and_its_own_mesh_does_not() -> None:
    scene = static(join(*room_parts()))
    target = ball("target", (2.0, 0.0, 1.6))
    wall = block("wall", (1.0, 0.0, 1.6), (0.05, 0.8, 0.8))
    objs = object_vpt(scene, EYE, np.eye(3), [target, wall])
    assert objs[0].occluded and objs[0].visible_fraction == 0.0
    assert not objs[1].occluded  # the target, behind it, does not hide it
    aside = block("wall", (1.0, 1.2, 1.6), (0.05, 0.8, 0.8))
    objs = object_vpt(scene, EYE, np.eye(3), [target, aside])
    assert not objs[0].occluded and objs[0].visible_fraction == 1.0


def test_half_hidden_hologram_and_the_threshold() -> None:
    scene = static(join(*room_parts()))
    target = ball("target", (2.0, 0.0, 1.6), radius=0.3, n_samples=256)
    # a thin virtual wall hiding the target's left half (y > 0) as seen from the eye
    half_wall = block("w", (1.0, 0.25, 1.6), (0.02, 0.5, 1.0))
    (o, _) = object_vpt(scene, EYE, np.eye(3), [target, half_wall])
    assert 0.3 < o.visible_fraction < 0.7
    (strict, _) = object_vpt(
        scene, EYE, np.eye(3), [target, half_wall], params=ObjectParams(samples=256, occluded_below=1.0)
    )
    assert strict.occluded  # the paper's rule: any blocked ray
    (lax, _) = object_vpt(
        scene, EYE, np.eye(3), [target, half_wall], params=ObjectParams(samples=256, occluded_below=0.1)
    )
    assert not lax.occluded


def test_under_the_table_blocked_standing_visible_crouching() -> None:
    scene = static(room_with_table())
    x, y = TABLE_CENTER
    under = ball("under", (x, y, 0.2), radius=0.08)
    standing = (0.0, 0.0, 1.7)
    (o,) = object_vpt(scene, standing, look_at(standing, under.center), [under])
    assert o.occluded and o.visible_fraction < 0.1 and o.in_fov
    crouching = (0.0, 0.0, 0.3)
    (o,) = object_vpt(scene, crouching, look_at(crouching, under.center), [under])
    assert not o.occluded and o.visible_fraction > 0.9


def test_a_hologram_resting_on_the_table_is_not_hidden_by_it() -> None:
    scene = static(room_with_table())
    x, y = TABLE_CENTER
    on_top = ball("cup", (x, y, 0.77 + 0.08), radius=0.08)
    (o,) = object_vpt(scene, EYE, look_at(EYE, on_top.center), [on_top])
    assert not o.occluded and o.visible_fraction > 0.5


def test_in_fov_uses_the_headset() -> None:
    scene = static(join(*room_parts()))
    # 18 degrees to the left: outside HoloLens 1 (15 deg half width), inside HoloLens 2 (21.5)
    a = math.radians(18.0)
    h = ball("h", (2.0 * math.cos(a), 2.0 * math.sin(a), 1.6), radius=0.01)
    assert not object_vpt(scene, EYE, np.eye(3), [h], HOLOLENS1)[0].in_fov
    assert object_vpt(scene, EYE, np.eye(3), [h], HOLOLENS2)[0].in_fov
    # a big hologram whose centre is out of view but whose edge is in it
    big = ball("big", (2.0 * math.cos(a), 2.0 * math.sin(a), 1.6), radius=0.3, n_samples=256)
    assert object_vpt(scene, EYE, np.eye(3), [big], HOLOLENS1)[0].in_fov


def test_from_a_hologram_state_and_model() -> None:
    model = sphere_model(0.1)
    casters = CasterCache()
    q = (0.0, 0.0, math.sin(0.4), math.cos(0.4))
    s = HologramState("h1", model.model_hash, Pose((1.5, 0.0, 1.6), q))
    h = hologram_from_state(s, model, casters, samples=64)
    h2 = hologram_from_state(HologramState("h2", model.model_hash, Pose((1.5, 1.0, 1.6), q)), model, casters)
    assert casters.built == 1 and h.caster is h2.caster
    np.testing.assert_allclose(h.center, np.asarray(model.sphere.center) @ h.R_map_model.T + [1.5, 0, 1.6])
    (o, _) = object_vpt(None, EYE, np.eye(3), [h, h2])
    assert o.angle_sphere == 0.0 and o.visible_fraction == 1.0


def test_no_holograms_and_bad_eyes() -> None:
    assert object_vpt(None, EYE, np.eye(3), []) == []
    with pytest.raises(GeometryError):
        object_vpt(None, (0, 0), np.eye(3), [])
    with pytest.raises(GeometryError):
        object_vpt(None, EYE, 2 * np.eye(3), [])
    with pytest.raises(GeometryError):
        make_hologram("x", np.eye(3), (0, 0), np.zeros(3), 0.1)


@settings(max_examples=25, deadline=None)
@given(
    yaw=st.floats(-math.pi, math.pi),
    pitch=st.floats(-1.4, 1.4),
    x=st.floats(-2.5, 2.5),
    y=st.floats(-2.5, 2.5),
    z=st.floats(0.1, 2.4),
    r=st.floats(0.01, 0.5),
)
def test_cost_is_normalised_and_the_sphere_angle_never_exceeds_the_centre_angle(
    yaw: float, pitch: float, x: float, y: float, z: float, r: float
) -> None:
    h = make_hologram("h", np.eye(3), (x, y, z), np.zeros(3), r)
    (o,) = object_vpt(None, EYE, yaw_pitch(yaw, pitch), [h])
    assert 0.0 <= o.cost <= 1.0
    assert 0.0 <= o.angle_sphere <= o.angle_center + 1e-12
    assert o.angle_center <= math.pi


def test_a_hologram_without_a_mesh_blocks_with_its_sphere() -> None:
    target = ball("target", (2.0, 0.0, 1.6))
    sphere_only = make_hologram("s", np.eye(3), (1.0, 0.0, 1.6), np.zeros(3), 0.3)
    aside = make_hologram("s", np.eye(3), (1.0, 0.5, 1.6), np.zeros(3), 0.3)
    assert object_vpt(None, EYE, np.eye(3), [target, sphere_only])[0].occluded
    assert not object_vpt(None, EYE, np.eye(3), [target, aside])[0].occluded
