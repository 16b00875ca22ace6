"""Map sources: ROS map_server maps read with map_server's rules (on small
maps written here byte by byte, expected values worked out by hand), room
meshes, and game files."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from sarw_edge.errors import ConfigError
from sarw_edge.planning.grid import OccupancyGrid
from sarw_edge.workspace.files import (
    game_document,
    load_game,
    load_map,
    load_scenario,
    read_map_server,
    scenario_map,
    write_map_server,
)
from sarw_edge.workspace.maps import MapKind, RoomMap
from sarw_edge.workspace.world import room_mesh

#: one image row, six pixels, and their occupancy 1 - v / 255
ROW = [0, 254, 205, 100, 89, 90]


def pgm(path: Path, rows: list[list[int]], maxval: int = 255, comment: bool = False) -> Path:
    h, w = len(rows), len(rows[0])
    head = b"P5\n" + (b"# written by a test\n" if comment else b"") + f"{w} {h}\n{maxval}\n".encode()
    dtype = ">u2" if maxval > 255 else "u1"
    path.write_bytes(head + np.array(rows, dtype=dtype).tobytes())
    return path


def map_yaml(path: Path, image_file: str, **over: object) -> Path:
    doc = {
        "image": image_file,
        "resolution": 0.5,
        "origin": [0.0, 0.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    } | over
    lines = [f"{k}: {v if not isinstance(v, str) else repr(v)}" for k, v in doc.items() if v is not None]
    path.write_text("\n".join(lines) + "\n")
    return path


def values(tmp_path: Path, rows: list[list[int]], maxval: int = 255, **over: object) -> list[list[int]]:
    """The map's cells as image rows (top first), for comparing by eye."""
    pgm(tmp_path / "m.pgm", rows, maxval)
    om = read_map_server(map_yaml(tmp_path / "m.yaml", "m.pgm", **over))
    return np.asarray(om.values).T[::-1].tolist()  # type: ignore[no-any-return]


def test_trinary_thresholds_are_strict(tmp_path: Path) -> None:
    # occ: 1.0 > 0.65 occupied; 0.004 < 0.196 free; 0.19608 is not below 0.196: unknown;
    # 0.608 unknown; 0.651 > 0.65 occupied; 0.647 unknown
    assert values(tmp_path, [ROW]) == [[100, 0, -1, -1, 100, -1]]


def test_negate_swaps_black_and_white(tmp_path: Path) -> None:
    # occ = v / 255: 0 free, 0.996 and 0.804 occupied, 0.392 / 0.349 / 0.353 unknown
    assert values(tmp_path, [ROW], negate=1) == [[0, 100, 100, -1, -1, -1]]
    assert values(tmp_path, [ROW], negate=True) == [[0, 100, 100, -1, -1, -1]]


def test_scale_mode_maps_between_the_thresholds_linearly(tmp_path: Path) -> None:
    # 100: occ 0.60784 -> rint((0.60784 - 0.196) / 0.454 * 100) = rint(90.71) = 91; 90: occ 0.64706 -> 99.35 -> 99
    # 150: occ 0.41176 -> rint(47.52) = 48; 205: occ 0.19608 -> rint(0.017) = 0
    assert values(tmp_path, [[0, 254, 205, 100, 150, 90]], mode="scale") == [[100, 0, 0, 91, 48, 99]]


def test_raw_mode_takes_the_shade_as_the_value(tmp_path: Path) -> None:
    # round(v / 255 * 255) when in 0..100, else unknown; negate plays no part
    assert values(tmp_path, [[0, 1, 50, 100, 101, 255]], mode="raw") == [[0, 1, 50, 100, -1, -1]]
    assert values(tmp_path, [[0, 1, 50, 100, 101, 255]], mode="raw", negate=1) == [[0, 1, 50, 100, -1, -1]]


def test_a_pgms_maxval_scales_its_samples(tmp_path: Path) -> None:
    # maxval 100: 0 black (occupied), 100 white (free), 50 mid grey (occ 0.5: unknown)
    assert values(tmp_path, [[0, 100, 50]], maxval=100) == [[100, 0, -1]]
    # 16 bits: 65535 white, 0 black, 20000 (occ 0.695 > 0.65) occupied
    assert values(tmp_path, [[65535, 0, 20000]], maxval=65535) == [[0, 100, 100]]


def test_ascii_pgm_with_comments_and_a_png_with_alpha(tmp_path: Path) -> None:
    (tmp_path / "a.pgm").write_text("P2\n# a comment\n3 1\n# another\n255\n0 254 100\n")
    om = read_map_server(map_yaml(tmp_path / "a.yaml", "a.pgm"))
    assert om.values[:, 0].tolist() == [100, 0, -1]
    # colour: the mean of the channels; alpha: unknown in scale mode where not opaque
    bgra = np.array([[[0, 0, 0, 255], [254, 254, 254, 255], [0, 0, 255, 255], [254, 254, 254, 0]]], dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "c.png"), bgra)
    om = read_map_server(map_yaml(tmp_path / "c.yaml", "c.png", mode="scale"))
    # [0, 0, 255]: shade 1/3, occ 0.667 > 0.65 occupied; the transparent pixel unknown
    assert om.values[:, 0].tolist() == [100, 0, 100, -1]
    # trinary: alpha joins the mean of four: black 0.25 -> occ 0.75 occupied; [0, 0, 255, 255] 0.5 -> unknown;
    # the transparent white pixel 0.747 -> occ 0.253 unknown
    om = read_map_server(map_yaml(tmp_path / "t.yaml", "c.png"))
    assert om.values[:, 0].tolist() == [100, 0, -1, -1]


def test_the_lower_left_pixel_is_the_origin_and_yaw_turns_the_grid(tmp_path: Path) -> None:
    # 3 wide, 2 high; only the top-left pixel is black: map cell (0, 1)
    pgm(tmp_path / "y.pgm", [[0, 254, 254], [254, 254, 254]])
    om = read_map_server(map_yaml(tmp_path / "y.yaml", "y.pgm", origin=[1.0, 2.0, 0.0]))
    assert om.values.shape == (3, 2) and om.values[0, 1] == 100 and om.values.sum() == 100
    g = om.grid()
    assert not g.is_free_xy(1.25, 2.75) and g.is_free_xy(1.25, 2.25)  # cell (0, 1) centre, cell (0, 0) centre
    assert g.bounds == (1.0, 2.0, 2.5, 3.0)
    # turned a quarter: the grid's x axis is map's y; cell (0, 1) centre (0.25, 0.75) -> (-0.75, 0.25) + origin
    om = read_map_server(map_yaml(tmp_path / "y.yaml", "y.pgm", origin=[1.0, 2.0, math.pi / 2]))
    g = om.grid()
    assert g.cell_of(0.25, 2.25) == (0, 1) and not g.is_free_xy(0.25, 2.25)
    assert g.cell_of(1.25, 2.75) == (1, -1) and not g.is_free_xy(1.25, 2.75)  # outside the grid
    assert g.is_free_xy(0.75, 2.25)  # cell (0, 0)
    np.testing.assert_allclose(g.bounds, (0.0, 2.0, 1.0, 3.5), atol=1e-12)
    np.testing.assert_allclose(g.centre_of([[0, 1]])[0], (0.25, 2.25), atol=1e-12)


def test_a_turned_grid_plans_as_is(tmp_path: Path) -> None:
    from sarw_edge.planning.planner import planner_by_name

    # a 10 x 10 room at 0.5 m with a wall across the middle and a gap at the far end, turned 30 degrees
    rows = [[254] * 10 for _ in range(10)]
    for x in range(8):
        rows[5][x] = 0
    pgm(tmp_path / "w.pgm", rows)
    yaw = math.radians(30)
    om = read_map_server(map_yaml(tmp_path / "w.yaml", "w.pgm", origin=[1.0, -2.0, yaw]))
    g = om.grid()
    start, goal = g.centre_of([[1, 1]])[0], g.centre_of([[1, 8]])[0]
    path = planner_by_name("astar").plan(g, (start[0], start[1]), (goal[0], goal[1]))
    cells = g.cells_of(path.waypoints)
    assert g.free(cells).all()
    # it went round the wall's end, through the gap at x = 8..9
    assert max(int(c[0]) for c in g.cells_of(_dense(path.waypoints))) >= 8


def _dense(p: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
    t = np.linspace(0, 1, 50)[:, None]
    return np.concatenate([a + t * (b - a) for a, b in itertools.pairwise(p)])


@pytest.mark.parametrize(
    ("over", "field"),
    [
        ({"negate": None}, "negate"),
        ({"resolution": 0}, "resolution"),
        ({"origin": [0.0, 0.0]}, "origin"),
        ({"mode": "'fancy'"}, "mode"),
        ({"free_thresh": 0.7}, "free_thresh"),
        ({"occupied_thresh": 1.5}, "occupied_thresh"),
        ({"image": "'nope.pgm'"}, "image"),
    ],
)
def test_a_bad_map_yaml_names_its_field(tmp_path: Path, over: dict[str, object], field: str) -> None:
    pgm(tmp_path / "m.pgm", [ROW])
    path = map_yaml(tmp_path / "m.yaml", "m.pgm", **over)
    with pytest.raises(ConfigError) as err:
        read_map_server(path)
    assert err.value.field == field and str(path) in str(err.value), str(err.value)


def test_a_broken_image_is_named(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(b"P5\n3 1\n255\n")  # no pixels
    with pytest.raises(ConfigError, match=r"m\.pgm.*not a readable image") as err:
        read_map_server(map_yaml(tmp_path / "m.yaml", "m.pgm"))
    assert err.value.field == "image"


def test_map_saver_round_trip(tmp_path: Path) -> None:
    g = scenario_map(load_scenario("compact-1h1r")).grid(0.1, (0.05, 0.6))
    write_map_server(g, tmp_path / "room.yaml")
    back = load_map(str(tmp_path / "room.yaml"))
    assert back.kind is MapKind.MAP_SERVER
    h = back.grid(0.5, (0.0, 1.0))  # resolution and band play no part: the map is used as is
    assert (h.origin, h.resolution, h.yaw) == (g.origin, g.resolution, g.yaw)
    assert np.array_equal(h.occupied, g.occupied)


@pytest.mark.parametrize("suffix", [".ply", ".obj", ".glb"])
def test_a_room_mesh_file_gives_the_grid_of_its_triangles(tmp_path: Path, suffix: str) -> None:
    sc = load_scenario("compact-1h1r")
    mesh = room_mesh(sc)
    path = tmp_path / f"room{suffix}"
    if suffix == ".glb":  # glTF is y-up: write it so, as an exporter would
        y_up = mesh.copy()
        y_up.vertices = mesh.vertices @ np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]]).T
        y_up.export(path)
    else:
        mesh.export(path)
    m = load_map(str(path))
    assert m.kind is MapKind.MESH
    v = mesh.vertices
    if suffix != ".obj":  # PLY and GLB hold single precision (the room's walls lie on cell borders)
        v = v.astype(np.float32).astype(np.float64)
    want = OccupancyGrid.from_mesh(RoomMap.of_mesh(v, mesh.faces, "x").bounds, 0.1, v, mesh.faces, (0.05, 0.6))
    got = m.grid(0.1, (0.05, 0.6))
    assert got.origin == want.origin and got.shape == want.shape
    # cell for cell, but for a triangle sample on a cell border that OBJ's 8 decimals move
    assert (got.occupied != want.occupied).sum() <= 4
    assert got.occupied.any() and not got.occupied.all()
    wrong = load_map(str(path), mesh_up="y" if suffix != ".glb" else "z").grid(0.1, (0.05, 0.6))
    assert wrong.shape != want.shape  # the up axis matters: the test would see it


def test_map_sources_that_are_not_maps(tmp_path: Path) -> None:
    (tmp_path / "x.yaml").write_text("just: text\n")
    (tmp_path / "x.png").write_bytes(b"")
    (tmp_path / "bad.ply").write_text("ply\nnonsense\n")
    for name, match in [
        ("x.yaml", "expected a map_server map"),
        ("x.png", "expected a built-in scenario name"),
        ("bad.ply", "not a readable mesh"),
        ("missing.yaml", "no such file"),
    ]:
        with pytest.raises(ConfigError, match=match) as err:
            load_map(str(tmp_path / name))
        assert err.value.field == "map" and name in str(err.value)
    with pytest.raises(ConfigError, match="no such file"):
        load_map("no-such-scenario")


def test_a_game_file_round_trips_and_a_scenario_bundles_its_game(tmp_path: Path) -> None:
    import yaml

    sc = load_scenario("paper-1h1r")
    assert sc.game.drop_zone.name == "table" and sc.game.hologram_ids == {h.id for h in sc.holograms}
    path = tmp_path / "game.yaml"
    path.write_text(yaml.safe_dump(game_document(sc.game)))
    g = load_game(str(path))
    assert g == sc.game
    assert load_game("paper-1h1r") == sc.game
    # a drop zone keeps the table's geometry: its slots lie on it
    assert all(g.drop_zone.contains(g.slot(k)) for k in range(g.n_slots))
    doc = game_document(sc.game)
    for bad, field in [
        ({**doc, "holograms": []}, "holograms"),
        ({**doc, "holograms": doc["holograms"][:1] * 2}, "holograms"),
        ({**doc, "drop_zone": {**doc["drop_zone"], "size": [0, 1]}}, "drop_zone.size"),
        ({**doc, "slots": -1}, "slots"),
        ({**doc, "prize": 1}, "prize"),
    ]:
        path.write_text(yaml.safe_dump(bad))
        with pytest.raises(ConfigError) as err:
            load_game(str(path))
        assert (err.value.field or "").endswith(field), (field, str(err.value))
