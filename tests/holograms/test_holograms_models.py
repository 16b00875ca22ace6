"""Hologram models: loading, hashes, spheres, samples, limits, the cache."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from trimesh.nsphere import minimum_nsphere

from sarw_edge import holograms as h
from sarw_edge.data.models import game_model_bytes, load_game_models
from sarw_edge.errors import ModelError
from sarw_edge.holograms.sphere import _circum
from sarw_edge.protocol.frames import Header, ModelBlob


def _red_box() -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=(0.2, 0.1, 0.4))
    m.visual.face_colors = [200, 10, 20, 255]
    return m


@pytest.mark.parametrize("fmt", ["glb", "obj", "ply", "stl"])
def test_every_format_loads_with_colours(fmt: str) -> None:
    data = h.export_mesh(_red_box(), fmt)
    model = h.load_model(data, fmt)
    assert model.model_hash == h.content_hash(data)
    assert len(model.model_hash) == 64
    assert model.faces.shape == (12, 3)
    assert model.area == pytest.approx(2 * (0.02 + 0.08 + 0.04))
    cloud = model.samples(count=500)
    assert cloud.points.dtype == np.float32 and cloud.points.shape == (500, 3)
    if fmt == "stl":  # STL has no colours: the default grey
        assert np.all(cloud.colors == h.model.DEFAULT_COLOR)
    else:
        assert np.all(cloud.colors == (200, 10, 20))


def test_vertex_colours_are_interpolated() -> None:
    m = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces=[[0, 1, 2]], process=False)
    m.visual.vertex_colors = [[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255]]
    model = h.model_from_trimesh(m, "ply")
    cloud = model.samples(count=2000)
    # each channel is the barycentric weight of its vertex: they sum to about 255
    total = cloud.colors.astype(int).sum(axis=1)
    assert np.all(np.abs(total - 255) <= 2)
    # the red weight falls as x + y grows (red at the origin)
    s = cloud.points[:, 0] + cloud.points[:, 1]
    assert np.corrcoef(s, cloud.colors[:, 0])[0, 1] < -0.9


def test_samples_are_area_weighted_on_the_surface_and_cached() -> None:
    # two squares, areas 1 and 3: samples split 1:3
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [3, 0, 1], [3, 1, 1], [0, 1, 1]], float)
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    model = h.model_from_trimesh(trimesh.Trimesh(v, f, process=False), "ply")
    cloud = model.samples(count=8000)
    upper = float(np.mean(cloud.points[:, 2] > 0.5))
    assert upper == pytest.approx(0.75, abs=0.02)
    assert model.samples(count=8000) is cloud
    # density: samples per m^2
    dense = model.samples(density=1000.0)
    assert len(dense) == 4000
    assert dense.spacing == pytest.approx(np.sqrt(4.0 / 4000))
    # the same bytes give the same samples (seeded by the hash)
    again = h.load_model(model.data, "ply").samples(count=8000)
    assert np.array_equal(again.points, cloud.points)


def test_samples_lie_on_the_sphere_surface() -> None:
    model = h.model_from_trimesh(trimesh.creation.icosphere(subdivisions=4, radius=0.5))
    cloud = model.samples(count=3000)
    r = np.linalg.norm(cloud.points, axis=1)
    assert np.all(np.abs(r - 0.5) < 0.005)
    # outward normals
    assert np.all(np.sum(cloud.points * cloud.normals, axis=1) > 0)


def test_minimal_sphere_is_not_the_bounding_box_sphere() -> None:
    # a regular tetrahedron: the bbox sphere is larger than the circumsphere
    model = h.model_from_trimesh(trimesh.creation.box(extents=(1, 1, 1)))
    assert model.sphere.radius == pytest.approx(np.sqrt(3) / 2, rel=1e-9)
    tip = trimesh.creation.cone(radius=1.0, height=0.2, sections=64)
    s = h.model_from_trimesh(tip).sphere
    assert s.radius == pytest.approx(1.0, rel=1e-3)  # the base circle, centre in the base plane
    assert s.center[2] == pytest.approx(0.0, abs=1e-6)


def _brute_force(pts: np.ndarray) -> float:
    best = np.inf
    for k in range(1, 5):
        for idx in itertools.combinations(range(len(pts)), k):
            ball = _circum(pts[list(idx)])
            if ball is None:
                continue
            c, r = ball
            if r < best and np.all(np.linalg.norm(pts - c, axis=1) <= r * (1 + 1e-9) + 1e-12):
                best = r
    return float(best)


@settings(max_examples=25, deadline=None)
@given(st.integers(min_value=0, max_value=10_000), st.integers(min_value=2, max_value=9))
def test_minimal_sphere_matches_brute_force(seed: int, n: int) -> None:
    pts = np.random.default_rng(seed).normal(size=(n, 3))
    s = h.minimal_sphere(pts)
    assert np.all(s.contains(pts, 1e-7))
    assert s.radius == pytest.approx(_brute_force(pts), rel=1e-7)


def _sets() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    return {
        "random": rng.normal(size=(500, 3)),
        "random-few": rng.normal(size=(6, 3)),
        "flat": np.c_[rng.normal(size=(80, 2)), np.full(80, 0.3)],
        "flat-turned": np.c_[rng.normal(size=(80, 2)), np.zeros(80)] @ geometry_rotation().T,
        "one": np.array([[1.0, -2.0, 3.0]]),
        "two": np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 2.0]]),
        "duplicates": np.array([[0.0, 0.0, 0.0]] * 3 + [[1.0, 0.0, 0.0]] * 2),
        "line": np.outer(np.linspace(-1.0, 2.0, 9), [1.0, 2.0, 3.0]),
        "cube": trimesh.creation.box(extents=(1.0, 2.0, 3.0)).vertices,
        "sphere-shell": trimesh.creation.icosphere(subdivisions=3, radius=0.4).vertices + np.array([1.0, 1.0, 1.0]),
        "hull-of-a-model": trimesh.creation.cone(radius=0.3, height=0.5, sections=48).vertices,
    }


def geometry_rotation() -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec([0.3, -0.7, 0.2]).as_matrix()  # type: ignore[no-any-return]


@pytest.mark.parametrize("name", list(_sets()))
def test_minimal_sphere_equals_trimeshs(name: str) -> None:
    """The pivoting method against the library's minimum_nsphere (furthest-site
    Voronoi; slower, see sarw_edge/holograms/sphere.py) on random, flat, 1-2
    point, line, cube and shell sets."""
    pts = _sets()[name]
    s = h.minimal_sphere(pts)
    c, r = minimum_nsphere(pts)
    assert abs(s.radius - r) <= 1e-12 * max(1.0, r), (s.radius, r)
    assert np.allclose(s.center, c, atol=1e-9 * max(1.0, r))
    assert np.all(s.contains(pts, 1e-9))


def test_minimal_sphere_many_points_on_a_sphere() -> None:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(5000, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    s = h.minimal_sphere(p * 2.0 + [1, 2, 3])
    assert s.radius == pytest.approx(2.0, rel=1e-3)
    assert np.allclose(s.center, [1, 2, 3], atol=5e-3)


def test_bad_input_refused_with_the_field() -> None:
    with pytest.raises(ModelError, match="format"):
        h.load_model(b"xx", "fbx")
    with pytest.raises(ModelError) as err:
        h.load_model(b"\x00garbage" * 10, "glb")
    assert err.value.field == "data"
    with pytest.raises(ModelError, match="empty"):
        h.load_model(b"", "stl")
    big = trimesh.creation.icosphere(subdivisions=5)  # 20480 faces
    data = h.export_mesh(big, "ply")
    with pytest.raises(ModelError, match="faces: expected at most 1000") as e2:
        h.load_model(data, "ply", limits=h.ModelLimits(max_faces=1000))
    assert e2.value.cause == "model:size"
    with pytest.raises(ModelError, match="vertices"):
        h.load_model(data, "ply", limits=h.ModelLimits(max_vertices=100))
    with pytest.raises(ModelError, match="bytes"):
        h.load_model(data, "ply", limits=h.ModelLimits(max_bytes=100))
    with pytest.raises(ModelError, match="extent"):
        h.load_model(data, "ply", limits=h.ModelLimits(max_extent=0.5))


def test_cache_checks_hashes_and_evicts() -> None:
    cache = h.ModelCache(capacity=2)
    data = h.export_mesh(_red_box(), "glb")
    blob = ModelBlob(Header(), model_hash=h.content_hash(data), format="glb", data=data)
    m = cache.load_blob(blob)
    assert cache.get(m.model_hash) is m
    assert cache.load(data, "glb") is m
    bad = ModelBlob(Header(), model_hash="0" * 64, format="glb", data=data)
    with pytest.raises(ModelError, match="model_hash"):
        cache.load_blob(bad)
    for r in (0.1, 0.2):
        cache.put(h.model_from_trimesh(trimesh.creation.icosphere(radius=r)))
    assert len(cache) == 2 and m.model_hash not in cache


def test_game_models_are_checked_in_and_match_their_builders() -> None:
    models = load_game_models()
    assert set(models) == {"tomato", "roman_tomato", "bottle", "carrot", "apple", "cabbage"}
    for name, model in models.items():
        assert h.export_mesh(h.GAME_MESHES[name](), "glb") == game_model_bytes(name)
        assert model.size_bytes < 20_000
        assert 0.03 < model.sphere.radius < 0.2
        assert model.bounds[0][2] == pytest.approx(0.0, abs=1e-9)  # resting on z = 0
        assert len(model.samples(count=4096)) == 4096


def test_texture_colours_become_point_colours() -> None:
    from PIL import Image as PILImage

    m = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    texture = np.zeros((8, 16, 3), np.uint8)
    texture[:, :8] = (255, 0, 0)  # left half red
    texture[:, 8:] = (0, 0, 255)  # right half blue
    uv = np.column_stack([np.where(m.vertices[:, 0] > 0, 0.95, 0.05), np.full(len(m.vertices), 0.5)])
    m.visual = trimesh.visual.TextureVisuals(uv=uv, image=PILImage.fromarray(texture))
    model = h.model_from_trimesh(m, "glb")
    cloud = model.samples(count=3000)
    side = cloud.points[:, 0]
    assert np.all(cloud.colors[side < -0.499] == (255, 0, 0))  # the x = -0.5 face: red
    assert np.all(cloud.colors[side > 0.499] == (0, 0, 255))  # the x = +0.5 face: blue
