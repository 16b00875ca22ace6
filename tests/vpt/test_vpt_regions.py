"""Scene-level VPT: region classes of known voxels, and the cache."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarw_edge.protocol.frames import RegionCode
from sarw_edge.vpt.raycast import Backend, embree_available
from sarw_edge.vpt.regions import RegionMap, RegionParams, VoxelGrid, floor_projection, full_regions, room_grid
from sarw_edge.vpt.scene import StaticScene
from tests.vpt.scenes import TABLE_CENTER, ball, room_with_table, static, yaw_pitch

STANDING = (0.5, 0.0, 1.7)
CROUCHING = (0.5, 0.0, 0.35)


@pytest.fixture(scope="module")
def scene() -> StaticScene:
    return static(room_with_table())


@pytest.fixture(scope="module")
def grid(scene: StaticScene) -> VoxelGrid:
    return room_grid(scene, 0.1)


def code_at(grid: VoxelGrid, codes: np.ndarray, p: tuple[float, float, float]) -> RegionCode:
    idx, inside = grid.index_of([p])
    assert inside[0]
    return RegionCode(int(codes.reshape(-1)[idx[0]]))


def test_known_voxels_get_their_region(scene: StaticScene, grid: VoxelGrid) -> None:
    r = full_regions(grid, scene, STANDING, np.eye(3))  # facing +x, towards the table
    x, y = TABLE_CENTER
    assert code_at(grid, r.grid, (1.0, 0.0, 1.65)) is RegionCode.FOCUS  # straight ahead
    assert code_at(grid, r.grid, (-2.5, 0.0, 1.65)) is RegionCode.TRANSITION  # behind the head
    assert code_at(grid, r.grid, (0.5, 2.0, 1.0)) is RegionCode.TRANSITION  # to the left
    assert code_at(grid, r.grid, (x, y, 0.25)) is RegionCode.BLOCKED  # under the table
    assert code_at(grid, r.grid, (x, y, 0.75)) is RegionCode.OCCUPIED  # the table top
    assert code_at(grid, r.grid, (0.0, 0.0, 0.0)) is RegionCode.OCCUPIED  # the floor


def test_under_the_table_becomes_visible_from_a_crouch(scene: StaticScene, grid: VoxelGrid) -> None:
    x, y = TABLE_CENTER
    r = full_regions(grid, scene, CROUCHING, np.eye(3))
    assert code_at(grid, r.grid, (x, y, 0.25)) in (RegionCode.FOCUS, RegionCode.TRANSITION)


def test_outside_the_mapped_space_is_unknown(scene: StaticScene) -> None:
    big = VoxelGrid.covering((-4.0, -4.0, -0.5), (4.0, 4.0, 3.0), 0.1)
    r = full_regions(big, scene, STANDING, np.eye(3))
    assert code_at(big, r.grid, (3.7, 0.0, 1.0)) is RegionCode.UNKNOWN
    assert code_at(big, r.grid, (0.0, 0.0, 2.9)) is RegionCode.UNKNOWN
    empty = full_regions(big, StaticScene.empty(), STANDING, np.eye(3))
    assert (empty.grid == RegionCode.UNKNOWN).all()


def test_a_hologram_blocks_the_voxels_behind_it(scene: StaticScene, grid: VoxelGrid) -> None:
    wall = ball("w", (1.5, 0.0, 1.7), radius=0.3)
    rm = RegionMap(grid, scene)
    rm.set_holograms([wall])
    r = rm.update(STANDING, np.eye(3))
    assert code_at(grid, r.grid, (2.5, 0.0, 1.75)) is RegionCode.BLOCKED
    assert (
        code_at(grid, r.grid, (1.0, 0.0, 2.3)) is RegionCode.FOCUS
        or code_at(grid, r.grid, (1.0, 0.0, 2.3)) is RegionCode.TRANSITION
    )
    caster = rm.scene.caster
    # carrying it away recasts the hologram layer only: the static caster stays
    rm.set_holograms([ball("w", (1.5, 2.0, 1.7), radius=0.3)])
    r2 = rm.update(STANDING, np.eye(3))
    assert r2.cast and rm.scene.caster is caster
    assert code_at(grid, r2.grid, (2.5, 0.0, 1.75)) is RegionCode.FOCUS
    again = rm.update(STANDING, np.eye(3))
    assert not again.cast


def test_floor_projection_takes_the_most_visible_class() -> None:
    g = np.array(
        [
            [
                [RegionCode.BLOCKED, RegionCode.TRANSITION, RegionCode.FOCUS],
                [RegionCode.UNKNOWN, RegionCode.OCCUPIED, RegionCode.BLOCKED],
            ]
        ],
        dtype=np.uint8,
    )
    f = floor_projection(g)
    assert f.tolist() == [[RegionCode.FOCUS, RegionCode.BLOCKED]]
    assert floor_projection(np.full((1, 1, 2), RegionCode.UNKNOWN, np.uint8))[0, 0] == RegionCode.UNKNOWN


def test_move_threshold_decides_when_to_recast(scene: StaticScene, grid: VoxelGrid) -> None:
    rm = RegionMap(grid, scene, params=RegionParams(move_threshold=0.05))
    assert rm.update(STANDING, np.eye(3)).cast
    small = (STANDING[0] + 0.04, STANDING[1], STANDING[2])
    r = rm.update(small, np.eye(3))
    assert not r.cast and tuple(r.eye) == STANDING
    far = (STANDING[0] + 0.5, STANDING[1], STANDING[2])
    r = rm.update(far, np.eye(3))
    assert r.cast and tuple(r.eye) == far
    assert (rm.casts, rm.turns) == (2, 1)


@settings(max_examples=12, deadline=None)
@given(yaw=st.floats(-math.pi, math.pi), pitch=st.floats(-1.2, 1.2))
def test_after_a_pure_head_turn_the_cache_equals_a_full_recomputation(yaw: float, pitch: float) -> None:
    R = yaw_pitch(yaw, pitch)
    turned = _CACHED.update(STANDING, R)
    assert not turned.cast
    # from scratch: a new map casts every ray again (the voxel classes that do
    # not depend on the eye are shared, to keep the numpy fallback quick)
    fresh_map = RegionMap(_GRID, _SCENE, static=_CACHED.static)
    fresh_map.set_holograms(_HOLOS)
    fresh = fresh_map.update(STANDING, R)
    assert fresh.cast
    np.testing.assert_array_equal(turned.grid, fresh.grid)
    np.testing.assert_array_equal(turned.floor, fresh.floor)


_SCENE = static(room_with_table())
_GRID = room_grid(_SCENE, 0.15)
_HOLOS = [ball("a", (0.5, 0.5, 1.2), radius=0.2)]
_CACHED = RegionMap(_GRID, _SCENE)
_CACHED.set_holograms(_HOLOS)
_CACHED.update(STANDING, np.eye(3))


def test_the_cache_equals_a_recomputation_from_nothing() -> None:
    R = yaw_pitch(0.8, 0.2)
    np.testing.assert_array_equal(
        _CACHED.update(STANDING, R).grid, full_regions(_GRID, _SCENE, STANDING, R, _HOLOS).grid
    )


@pytest.mark.skipif(not embree_available(), reason="embreex not installed")
def test_backends_give_the_same_region_map() -> None:
    mesh = room_with_table()
    grid = VoxelGrid.covering((-3.0, -3.0, 0.0), (3.0, 3.0, 2.5), 0.2)
    holos_e = [ball("a", (0.5, 0.5, 1.2), radius=0.2, backend=Backend.EMBREE)]
    holos_n = [ball("a", (0.5, 0.5, 1.2), radius=0.2, backend=Backend.NUMPY)]
    e = full_regions(grid, static(mesh, Backend.EMBREE), STANDING, np.eye(3), holos_e)
    n = full_regions(grid, static(mesh, Backend.NUMPY), STANDING, np.eye(3), holos_n)
    assert (e.grid != n.grid).sum() <= 2  # float32 vs float64 at grazing voxels
    assert (e.grid == RegionCode.BLOCKED).sum() > 20


def test_humans_in_one_room_share_the_static_voxel_classes(scene: StaticScene, grid: VoxelGrid) -> None:
    from sarw_edge.vpt.regions import RegionStatic

    static = RegionStatic.build(grid, scene)
    a = RegionMap(grid, scene, static=static)
    b = RegionMap(grid, scene, static=static)
    assert a.static is b.static is static
    np.testing.assert_array_equal(
        a.update(STANDING, np.eye(3)).grid, full_regions(grid, scene, STANDING, np.eye(3)).grid
    )
    np.testing.assert_array_equal(
        b.update(CROUCHING, np.eye(3)).grid, full_regions(grid, scene, CROUCHING, np.eye(3)).grid
    )
