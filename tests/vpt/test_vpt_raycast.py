"""The two ray casting backends, and the static scene's decimation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarw_edge.errors import GeometryError
from sarw_edge.vpt.raycast import EmbreeCaster, NumpyCaster, embree_available, make_caster
from sarw_edge.vpt.scene import StaticScene, decimate
from tests.vpt.scenes import box, join, room_with_table

needs_embree = pytest.mark.skipif(not embree_available(), reason="embreex not installed")


def _rays(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    o = np.column_stack([rng.uniform(-2.5, 2.5, n), rng.uniform(-2.5, 2.5, n), rng.uniform(0.1, 2.4, n)])
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n), rng.uniform(-0.5, 3.0, n)])
    return o, d, t


def test_numpy_hits_a_wall_at_the_known_distance() -> None:
    v, f = join(box((0.1, 4, 4), (2.05, 0, 0)))
    c = NumpyCaster(v, f)
    t = c.first_hit_distance(np.zeros(3), [[1.0, 0, 0], [-1.0, 0, 0], [0.0, 1.0, 0]])
    assert t[0] == pytest.approx(2.0)
    assert np.isinf(t[1]) and np.isinf(t[2])
    assert c.occluded(np.zeros(3), [[3.0, 0, 0], [1.9, 0, 0], [2.0, 0, 0]], margin=0.01).tolist() == [
        True,
        False,
        False,
    ]


@needs_embree
def test_backends_agree_on_random_rays_in_a_furnished_room() -> None:
    v, f = room_with_table()
    e, n = EmbreeCaster(v, f), NumpyCaster(v, f)
    o, d, t = _rays(3000)
    te, tn = e.first_hit_distance(o, d), n.first_hit_distance(o, d)
    assert np.array_equal(np.isinf(te), np.isinf(tn))
    hit = np.isfinite(te)
    assert np.max(np.abs(te[hit] - tn[hit])) < 1e-4
    oe, on = e.occluded(o, t, 0.02), n.occluded(o, t, 0.02)
    # float32 vs float64 may only differ for segments ending within a hair of a surface
    differ = np.flatnonzero(oe != on)
    assert len(differ) <= 3
    assert 0.2 < oe.mean() < 0.9


def test_empty_mesh_blocks_nothing() -> None:
    c = make_caster(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    assert c.face_count == 0
    assert not c.occluded(np.zeros(3), [[1.0, 0, 0]]).any()
    assert np.isinf(c.first_hit_distance(np.zeros(3), [[1.0, 0, 0]])).all()


def test_bad_mesh_is_refused_naming_the_field() -> None:
    with pytest.raises(GeometryError) as err:
        make_caster(np.zeros((3, 3)), [[0, 1, 5]])
    assert err.value.field == "faces"
    with pytest.raises(GeometryError) as err:
        make_caster([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    assert err.value.field == "vertices"


def test_decimation_keeps_the_bound_and_the_walls() -> None:
    import trimesh

    m = trimesh.creation.box((4, 4, 2.5)).subdivide_to_size(0.05)
    _, f = decimate(m.vertices, m.faces, 2000)
    assert len(f) <= 2000 < len(m.faces)
    scene = StaticScene.build(m.vertices, m.faces, max_faces=2000)
    assert scene.source_faces == len(m.faces) and len(scene.faces) <= 2000
    # a ray from the centre still stops at the wall, within a decimation cell
    t = scene.caster.first_hit_distance(np.zeros(3), [[1.0, 0, 0], [0, 0, 1.0]])
    assert t[0] == pytest.approx(2.0, abs=0.3) and t[1] == pytest.approx(1.25, abs=0.3)
    np.testing.assert_allclose(scene.bounds, [[-2, -2, -1.25], [2, 2, 1.25]], atol=0.3)


@settings(max_examples=20, deadline=None)
@given(n_faces=st.integers(1, 300), seed=st.integers(0, 10_000))
def test_hierarchy_and_backends_agree_on_triangle_soups(n_faces: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-2, 2, (n_faces, 1, 3))
    v = (centers + rng.normal(scale=0.3, size=(n_faces, 3, 3))).reshape(-1, 3)
    f = np.arange(3 * n_faces).reshape(-1, 3)
    o = rng.uniform(-3, 3, (200, 3))
    d = rng.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    flat = NumpyCaster(v, f, leaf=1, group=1).first_hit_distance(o, d)  # every triangle, every ray
    tree = NumpyCaster(v, f).first_hit_distance(o, d)
    np.testing.assert_array_equal(np.isinf(flat), np.isinf(tree))
    np.testing.assert_allclose(flat[np.isfinite(flat)], tree[np.isfinite(tree)], rtol=1e-9)
    if embree_available():
        emb = EmbreeCaster(v, f).first_hit_distance(o, d)
        same = np.isinf(emb) == np.isinf(tree)
        assert same.mean() >= 0.98  # float32 grazing hits may differ
        both = np.isfinite(emb) & np.isfinite(tree)
        assert np.count_nonzero(np.abs(emb[both] - tree[both]) > 1e-3) <= 2
