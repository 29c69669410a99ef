"""ROS map_server maps -> occupancy grids: semantics, real maps, and errors that name the key."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rover_fw.cli.bench_table import BUNDLED_MAP
from sim_hal.world.occupancy import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    MapError,
    OccupancyMap,
    downsample_factor,
    load_map,
)
from sim_hal.world.places import load_places
from sim_hal.world.rectangles import SIDES, Rect, merge_rectangles, open_sides, rasterize, row_runs


def write_map(tmp: Path, pixels: np.ndarray, suffix: str = ".pgm", **keys: object) -> Path:
    """A map YAML + image in ``tmp``; ``keys`` override the YAML entries."""
    name = f"m{suffix}"
    assert cv2.imwrite(str(tmp / name), pixels)
    data: dict[str, object] = {
        "image": name,
        "resolution": 0.1,
        "origin": [1.0, 2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    data.update(keys)
    data = {k: v for k, v in data.items() if v is not None}
    path = tmp / "m.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_trinary_classifies_by_thresholds_and_flips_rows(tmp_path: Path) -> None:
    # top image row: black (occupied), gray 205 (unknown), white (free)
    img = np.array([[0, 205, 254], [254, 254, 254]], dtype=np.uint8)
    m = load_map(write_map(tmp_path, img))
    assert m.grid.shape == (2, 3)
    # row 0 of the grid is the image's bottom row
    assert m.grid[0].tolist() == [FREE, FREE, FREE]
    assert m.grid[1].tolist() == [OCCUPIED, UNKNOWN, FREE]
    assert m.resolution == 0.1 and m.origin == (1.0, 2.0, 0.0)


def test_negate_inverts_the_pixel_meaning(tmp_path: Path) -> None:
    img = np.array([[0, 255]], dtype=np.uint8)
    m = load_map(write_map(tmp_path, img, negate=1))
    assert m.grid[0].tolist() == [FREE, OCCUPIED]


def test_thresholds_are_honoured(tmp_path: Path) -> None:
    # occ = (255 - 128) / 255 = 0.498: unknown with default thresholds, free with free_thresh 0.5
    img = np.array([[128]], dtype=np.uint8)
    assert load_map(write_map(tmp_path, img)).grid[0, 0] == UNKNOWN
    assert (
        load_map(write_map(tmp_path, img, free_thresh=0.5, occupied_thresh=0.9)).grid[0, 0] == FREE
    )
    assert load_map(write_map(tmp_path, img, occupied_thresh=0.45)).grid[0, 0] == OCCUPIED


def test_raw_mode_reads_percent_occupancy(tmp_path: Path) -> None:
    img = np.array([[0, 100, 255, 50]], dtype=np.uint8)
    m = load_map(write_map(tmp_path, img, mode="raw"))
    assert m.grid[0].tolist() == [FREE, OCCUPIED, UNKNOWN, UNKNOWN]


def test_scale_mode_transparent_pixels_are_unknown(tmp_path: Path) -> None:
    img = np.zeros((1, 2, 4), dtype=np.uint8)
    img[..., 3] = (255, 0)  # second pixel transparent
    m = load_map(write_map(tmp_path, img, suffix=".png", mode="scale"))
    assert m.grid[0].tolist() == [OCCUPIED, UNKNOWN]


def test_colour_png_is_averaged(tmp_path: Path) -> None:
    img = np.zeros((1, 2, 3), dtype=np.uint8)
    img[0, 1] = (250, 255, 255)
    m = load_map(write_map(tmp_path, img, suffix=".png"))
    assert m.grid[0].tolist() == [OCCUPIED, FREE]


def test_origin_yaw_rotates_cells_into_the_world(tmp_path: Path) -> None:
    img = np.full((4, 4), 254, dtype=np.uint8)
    m = load_map(write_map(tmp_path, img, origin=[1.0, 2.0, math.pi / 2]))
    x, y = m.cell_center(0, 0)
    assert (x, y) == pytest.approx((1.0 - 0.05, 2.0 + 0.05))
    assert m.cell_of(float(x), float(y)) == (0, 0)
    assert m.cell_of(1.5, 2.0) is None  # +x of the origin is off this rotated map


MALFORMED = {
    "missing image key": ({"image": None}, "'image'"),
    "missing resolution": ({"resolution": None}, "'resolution'"),
    "negative resolution": ({"resolution": -0.05}, "'resolution'"),
    "origin of two numbers": ({"origin": [0, 0]}, "'origin'"),
    "origin not finite": ({"origin": [0.0, float("nan"), 0.0]}, "'origin'"),
    "bad mode": ({"mode": "binary"}, "'mode'"),
    "bad negate": ({"negate": 2}, "'negate'"),
    "thresholds crossed": ({"free_thresh": 0.9}, "free_thresh"),
    "missing image file": ({"image": "nowhere.pgm"}, "does not exist"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_map_names_the_key_and_line(tmp_path: Path, case: str) -> None:
    keys, expected = MALFORMED[case]
    path = write_map(tmp_path, np.zeros((2, 2), np.uint8), **keys)
    with pytest.raises(MapError) as err:
        load_map(path)
    assert expected in str(err.value)
    assert str(path) in str(err.value)


def test_unparseable_yaml_and_non_mapping(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: [unclosed\n")
    with pytest.raises(MapError, match=r"bad\.yaml:\d"):
        load_map(bad)
    bad.write_text("- just\n- a list\n")
    with pytest.raises(MapError, match="mapping"):
        load_map(bad)
    with pytest.raises(MapError, match="no such file"):
        load_map(tmp_path / "absent.yaml")


def test_undecodable_image(tmp_path: Path) -> None:
    path = write_map(tmp_path, np.zeros((2, 2), np.uint8))
    (tmp_path / "m.pgm").write_bytes(b"not an image")
    with pytest.raises(MapError, match="cannot decode"):
        load_map(path)


def test_every_shared_map_loads(shared_maps: list[Path]) -> None:
    maps = shared_maps
    assert len(maps) >= 5
    for path in maps:
        meta = yaml.safe_load(path.read_text())
        m = load_map(path)
        image = cv2.imread(str(path.parent / meta["image"]), cv2.IMREAD_UNCHANGED)
        assert m.grid.shape == image.shape[:2], path
        assert m.resolution == pytest.approx(meta["resolution"])
        assert m.origin == pytest.approx(tuple(meta["origin"]))
        counts = {v: int((m.grid == v).sum()) for v in (FREE, OCCUPIED, UNKNOWN)}
        assert counts[FREE] > 0.05 * m.grid.size and counts[OCCUPIED] > 0, (path, counts)


def test_the_map_whose_yaml_points_at_a_png(shared_data: Path) -> None:
    path = shared_data / "maps/aws_small_warehouse/005/map.yaml"
    m = load_map(path)
    assert m.meta["image"].endswith("map_rotated.png")
    assert m.size_m == pytest.approx((14.3, 21.15))


def test_bundled_demo_map_equals_the_shared_copy(shared_data: Path) -> None:
    ours = load_map(BUNDLED_MAP)
    theirs = load_map(shared_data / "maps/aws_small_warehouse/005/map.yaml")
    assert np.array_equal(ours.grid, theirs.grid) and ours.origin == theirs.origin
    assert (BUNDLED_MAP.parent / "NOTICE.md").read_text().count("MIT-0") >= 1


def test_bundled_places_lie_on_free_floor() -> None:
    m = load_map(BUNDLED_MAP)
    places = load_places(BUNDLED_MAP)
    assert {"start", "target"} <= set(places)
    for place in places.values():
        assert m.state_at(place.x, place.y) == FREE, place


def test_places_file_errors_name_the_place(tmp_path: Path) -> None:
    path = write_map(tmp_path, np.full((4, 4), 254, np.uint8))
    (tmp_path / "m.places.yaml").write_text("places:\n  dock: {x: 1}\n")
    with pytest.raises(MapError, match=r"m\.places\.yaml:2: place 'dock' needs x and y"):
        load_places(path)
    (tmp_path / "m.places.yaml").write_text("places:\n  dock: {x: 1, y: 2, z: 3}\n")
    with pytest.raises(MapError, match="unknown keys"):
        load_places(path)
    (tmp_path / "m.places.yaml").write_text("places:\n  dock: {x: 1, y: 2, yaw_deg: 90}\n")
    assert load_places(path)["dock"].yaw == pytest.approx(math.pi / 2)


def test_downsample_keeps_one_cell_walls() -> None:
    grid = np.zeros((8, 8), dtype=np.int8)
    grid[:, 3] = OCCUPIED  # a 1-cell wall
    grid[0, 0] = UNKNOWN
    m = OccupancyMap(grid, 0.02, (0.0, 0.0, 0.0))
    d = m.downsampled(2)
    assert d.grid.shape == (4, 4) and d.resolution == pytest.approx(0.04)
    assert (d.grid[:, 1] == OCCUPIED).all()
    assert d.grid[0, 0] == UNKNOWN and d.grid[3, 3] == FREE
    assert downsample_factor(0.02, 0.05) == 2
    assert downsample_factor(0.05, 0.05) == 1
    assert downsample_factor(0.03, 0.05) == 1


def test_row_runs() -> None:
    assert row_runs(np.array([1, 1, 0, 1, 0, 0, 1], bool)) == [(0, 2), (3, 4), (6, 7)]
    assert row_runs(np.zeros(4, bool)) == []


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 24), st.integers(1, 24), st.integers(0, 2**32 - 1), st.floats(0.05, 0.9))
def test_rectangles_cover_exactly_the_wall_cells(h: int, w: int, seed: int, density: float) -> None:
    mask = np.random.default_rng(seed).uniform(size=(h, w)) < density
    rects = merge_rectangles(mask)
    assert np.array_equal(rasterize(rects, mask.shape), mask)
    assert sum(r.cells for r in rects) == int(mask.sum())  # disjoint


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 16), st.integers(1, 16), st.integers(0, 2**32 - 1), st.floats(0.05, 0.9))
def test_a_side_is_open_exactly_when_a_free_cell_lies_beside_it(
    h: int, w: int, seed: int, density: float
) -> None:
    mask = np.random.default_rng(seed).uniform(size=(h, w)) < density
    free = np.pad(~mask, 1, constant_values=False)  # outside the grid counts as closed
    for r in merge_rectangles(mask):
        y0, y1, x0, x1 = r.iy0 + 1, r.iy1 + 1, r.ix0 + 1, r.ix1 + 1  # in the padded grid
        beside = {
            "-y": free[y0 - 1, x0:x1],
            "+x": free[y0:y1, x1],
            "+y": free[y1, x0:x1],
            "-x": free[y0:y1, x0 - 1],
        }
        assert open_sides(r, mask) == tuple(bool(beside[side].any()) for side in SIDES)


def test_only_the_sides_facing_free_cells_are_open() -> None:
    mask = np.zeros((5, 6), bool)
    mask[1:4, 1:3] = True  # a block, free all round
    mask[1:4, 3] = True  # and a second rectangle against its +x side
    mask[0:5, 5] = True  # a wall along the grid's +x edge
    assert open_sides(Rect(1, 1, 3, 4), mask) == (True, False, True, True)
    assert open_sides(Rect(5, 0, 6, 5), mask) == (False, False, False, True)


def test_rectangles_merge_solid_blocks_into_one() -> None:
    mask = np.zeros((50, 60), bool)
    mask[10:40, 5:55] = True
    assert len(merge_rectangles(mask)) == 1


def test_large_shared_map_merges_into_few_boxes(shared_data: Path) -> None:
    m = load_map(shared_data / "maps/aws_small_warehouse/002/map.yaml")
    d = m.downsampled(downsample_factor(m.resolution, 0.05))
    mask = d.blocked("occupied")
    rects = merge_rectangles(mask)
    assert len(rects) < mask.sum() / 100  # thousands of cells per box on this map
