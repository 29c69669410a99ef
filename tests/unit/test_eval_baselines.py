"""Classic baselines and the evaluation grid on small hand-made maps with known answers."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from rover_fw.eval.baselines import METHODS, BaselineSettings, wave_front
from rover_fw.eval.grid import EvalGrid, Pair, PointError, load_grid, load_manifest
from rover_fw.eval.trial import TrialResult
from sim_hal.world.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyMap

RES = 0.05
SETTINGS = BaselineSettings()


def room(width_m: float, height_m: float, *walls: tuple[float, float, float, float]) -> EvalGrid:
    """A walled room at 5 cm; ``walls`` are extra (x0, y0, x1, y1) rectangles in metres."""
    w, h = round(width_m / RES), round(height_m / RES)
    grid = np.full((h, w), FREE, dtype=np.int8)
    grid[[0, -1], :] = OCCUPIED
    grid[:, [0, -1]] = OCCUPIED
    for x0, y0, x1, y1 in walls:
        grid[round(y0 / RES) : round(y1 / RES), round(x0 / RES) : round(x1 / RES)] = OCCUPIED
    return EvalGrid(OccupancyMap(grid, RES, (0.0, 0.0, 0.0)))


def trial(
    grid: EvalGrid,
    method: str,
    a: tuple[float, float],
    b: tuple[float, float],
    *,
    seed: int = 0,
    settings: BaselineSettings = SETTINGS,
    **options: object,
) -> TrialResult:
    return METHODS[method](Pair("A", "B", a, b).spec(method, seed, **options), grid, settings)


def around_disc(a: tuple[float, float], b: tuple[float, float], o: tuple[float, float],
                rho: float) -> float:  # fmt: skip
    """Shortest a -> b wrapping the far side of a disc (centre o, radius rho) between them."""
    da, db = math.dist(a, o), math.dist(b, o)
    between = math.acos(np.dot(np.subtract(a, o), np.subtract(b, o)) / (da * db))
    wrap = 2 * math.pi - between - math.acos(rho / da) - math.acos(rho / db)
    return math.sqrt(da**2 - rho**2) + math.sqrt(db**2 - rho**2) + rho * wrap


def path_length(points: list[tuple[float, float]]) -> float:
    return sum(math.dist(p, q) for p, q in itertools.pairwise(points))


def driven_in_free_space(grid: EvalGrid, result: TrialResult, slack_m: float = RES) -> bool:
    """Every stored move keeps the radius less one cell from walls (stored points are
    rounded to the millimetre, which may cross into the next cell); the last leg of a
    success, straight on to the target, is not driven."""
    looser = EvalGrid(grid.occupancy, grid.radius_m - slack_m)
    pts = np.asarray(result.trajectory[:-1] if result.success else result.trajectory)
    return bool(looser.segments_free(pts[:-1], pts[1:]).all())


# --- grid -------------------------------------------------------------------------------


def test_cells_and_metres_round_trip_and_unknown_is_a_wall() -> None:
    g = np.full((40, 60), FREE, dtype=np.int8)
    g[20, 30] = UNKNOWN
    grid = EvalGrid(OccupancyMap(g, 0.1, (-3.0, 2.0, 0.0)), radius_m=0.25)
    assert grid.to_cell(-3.0 + 0.35, 2.0 + 0.95) == (3, 9)
    x, y = grid.to_xy(3, 9)
    assert (float(x), float(y)) == pytest.approx((-2.65, 2.95))
    centre = grid.to_xy(30, 20)
    assert grid.walls[20, 30]
    assert not grid.free_at(*centre)  # the unknown cell, inflated
    assert not grid.free_at(float(centre[0]) + 0.2, float(centre[1]))  # within the radius
    assert grid.free_at(float(centre[0]) + 0.3, float(centre[1]))
    assert not grid.free_at(-10.0, 0.0)  # off the map


def test_a_zero_width_diagonal_gap_is_closed() -> None:
    g = np.full((10, 10), FREE, dtype=np.int8)
    grid = EvalGrid(OccupancyMap(g, 1.0, (0.0, 0.0, 0.0)), radius_m=0.0)
    free = grid.free.copy()
    free[4, 5] = free[5, 4] = False  # two wall cells touching at one corner
    from rover_fw.eval.grid import close_diagonal_gaps

    closed = close_diagonal_gaps(free)
    assert not closed[4, 4] or not closed[5, 5]
    assert closed.sum() < free.sum()


def test_geodesic_around_an_l_corner_matches_the_taut_string() -> None:
    # L-shaped corridor: 1.45 m wide along the bottom, 1.45 m wide up the east side
    grid = room(9.0, 8.0, (0.0, 1.5, 7.5, 8.0))
    a, b = (1.0, 1.0), (8.0, 7.0)
    # the string wraps the disc of the robot radius round the inner corner's wall cell
    taut = around_disc(a, b, (7.5 - RES / 2, 1.5 + RES / 2), 0.25)
    assert grid.geodesic_m(a, b) == pytest.approx(taut, rel=0.005)
    path = grid.shortest_path(a, b)
    assert path is not None and path[0] == a and path[-1] == b
    assert all(grid.segment_free(p, q) for p, q in itertools.pairwise(path))


def test_geodesic_to_a_target_inside_a_wall_needs_reach() -> None:
    grid = room(6.0, 4.0)
    a, b = (1.0, 2.0), (5.9, 2.0)  # b is 0.1 m from the east wall's inner face
    with pytest.raises(PointError):
        grid.geodesic_m(a, b)
    # reach 0.5 m: drive to the free point nearest b, then the last leg
    assert grid.geodesic_m(a, b, reach_m=0.5) == pytest.approx(4.9, abs=0.06)


def test_manifest_gives_every_ordered_pair_of_different_names(tmp_path: Path) -> None:
    path = tmp_path / "manifest.yaml"
    path.write_text("SRC:\n  A: [0, 0]\n  B: [1, 0]\n  C: [2, 0]\nDST:\n  A: [0, 1]\n  B: [1, 1]\n")
    pairs = load_manifest(path).pairs()
    assert [(p.source, p.target) for p in pairs] == [("A", "B"), ("B", "A"), ("C", "A"), ("C", "B")]
    assert pairs[0].source_xy == (0.0, 0.0) and pairs[0].target_xy == (1.0, 1.0)
    spec = pairs[0].spec("wall_bounce", 3, heading_deg=90)
    assert spec.options == (("heading_deg", 90),) and spec.seed == 3


def test_a_manifest_selects_the_pairs_named_and_names_any_it_does_not_pair(
    tmp_path: Path,
) -> None:
    path = tmp_path / "manifest.yaml"
    path.write_text("SRC:\n  A: [0, 0]\n  B: [1, 0]\nDST:\n  A: [0, 1]\n  B: [1, 1]\n")
    manifest = load_manifest(path)
    assert [(p.source, p.target) for p in manifest.select(["B:A", "A:B"])] == [
        ("A", "B"),
        ("B", "A"),
    ]  # file order, whatever the order asked
    with pytest.raises(
        ValueError, match=r"no pair 'A:A', 'A-B' in the manifest; its pairs are A:B, B:A"
    ):
        manifest.select(["A:A", "A-B", "B:A"])


# --- trajectory baselines ---------------------------------------------------------------


def test_bug2_around_one_square_obstacle_takes_the_analytic_path() -> None:
    # 2 m square centred on the m-line; in free space the robot centre keeps 0.25 m
    # (less half a cell: distances are to wall-cell centres) from it
    grid = room(12.0, 8.0, (5.0, 3.0, 7.0, 5.0))
    a, b = (1.0, 4.0), (11.0, 4.0)
    h, r = 1.0, 0.25 - RES / 2
    # m-line to the hit point, half the rounded square (4h + pi r), m-line on to b
    analytic = (b[0] - a[0]) + 2 * h + (math.pi - 2) * r
    for method in ("bug2_left", "bug2_right"):
        result = trial(grid, method, a, b)
        assert result.success, result.reason
        assert result.path_length_m == pytest.approx(analytic, rel=0.02)
        assert result.path_length_m >= grid.geodesic_m(a, b) - 1e-6


def test_bug1_goes_round_then_leaves_from_the_closest_point() -> None:
    grid = room(12.0, 8.0, (5.0, 3.0, 7.0, 5.0))
    a, b = (1.0, 4.0), (11.0, 4.0)
    result = trial(grid, "bug1_left", a, b)
    assert result.success, result.reason
    # m-line to the hit point, a full loop (8h + 2 pi r), half back, then on to b
    h, r = 1.0, 0.25 - RES / 2
    loop = 8 * h + 2 * math.pi * r
    expected = (b[0] - a[0]) - 2 * (h + r) + 1.5 * loop
    assert result.path_length_m == pytest.approx(expected, rel=0.03)


def test_bugs_fail_by_loop_detection_on_an_enclosed_target() -> None:
    # the target sits inside a closed box: no way in
    grid = room(10.0, 8.0, (5.0, 2.0, 8.0, 2.2), (5.0, 5.8, 8.0, 6.0), (5.0, 2.0, 5.2, 6.0),
                (7.8, 2.0, 8.0, 6.0))  # fmt: skip
    a, b = (1.5, 4.0), (6.5, 4.0)
    assert math.isinf(grid.geodesic_m(a, b, reach_m=0.5))
    for method in ("bug0_left", "bug0_right", "bug1_left", "bug1_right", "bug2_left",
                   "bug2_right"):  # fmt: skip
        result = trial(grid, method, a, b)
        assert not result.success
        assert "limit" not in result.reason, (method, result.reason)
        assert result.extra["travel_m"] < 60, (method, result.extra)
        assert math.isinf(result.path_length_m)


def test_bug1_closes_its_loop_round_a_pillar_shorter_than_loop_min_steps() -> None:
    # a 0.2 m pillar on the m-line: its C-space loop, 2 pi 0.35 m = 22 steps, is shorter
    # than loop_min_steps (25); counting steps, the loop never closed and the second lap
    # ended as "circling" (a 0.2 m pillar of the Nav2 depot map)
    grid = room(10.0, 6.0, (4.9, 2.9, 5.1, 3.1))
    a, b = (1.0, 3.0), (9.0, 3.0)
    rho = 0.1 + 0.25 - RES / 2  # pillar half-width + radius, less half a cell
    assert 2 * math.pi * rho < SETTINGS.loop_min_steps * SETTINGS.step_m
    for method in ("bug1_left", "bug1_right"):
        result = trial(grid, method, a, b)
        assert result.success, (method, result.reason)
        # m-line to the hit point, one loop and half of one back, then on to b
        loop = 2 * math.pi * rho
        assert result.path_length_m == pytest.approx(8.0 - 2 * rho + 1.5 * loop, rel=0.08)
        assert driven_in_free_space(grid, result), method


def test_bug2_leaves_where_the_m_line_clips_a_corner_within_a_step_of_the_hit_point() -> None:
    # the m-line (slope 0.3, down to the west) grazes the box's north-west corner: it
    # enters the C-space obstacle at the hit point and leaves it less than a step further
    # on. Turning left, the robot goes the long way round the box and meets that leave
    # point just before the hit point; it used to give up there (back within two steps
    # of the hit point, then its own track: a failure on the Nav2 depot map)
    grid = room(10.0, 8.0, (5.0, 3.0, 7.0, 5.0))
    a = (8.0, 6.115)
    b = (1.0, a[1] - 2.1)
    assert not grid.segment_free(a, b)
    result = trial(grid, "bug2_left", a, b)
    assert result.success, result.reason
    # once round the box (its C-space boundary: 2 x (2 + 2) + 2 pi r) on top of the m-line
    r = 0.25 - RES / 2
    assert result.path_length_m == pytest.approx(math.dist(a, b) + 8.0 + 2 * math.pi * r, rel=0.05)
    assert driven_in_free_space(grid, result)
    right = trial(grid, "bug2_right", a, b)  # the short way: leaves at once
    assert right.success and right.path_length_m < math.dist(a, b) + 0.5


def test_straight_line_methods_drive_the_shortest_path_in_an_empty_room() -> None:
    grid = room(10.0, 6.0)
    a, b = (1.0, 1.0), (9.0, 5.0)
    for method in ("bug0_left", "bug1_right", "bug2_left"):
        result = trial(grid, method, a, b)
        assert result.success
        assert result.path_length_m == pytest.approx(math.dist(a, b), abs=1e-9)
        assert result.trajectory[-1] == b
        assert result.extra["reach_m"] == pytest.approx(math.dist(a, b) - SETTINGS.goal_radius_m)
    near = trial(grid, "random_walk", (5.0, 3.0), (5.3, 3.0))  # starts inside the goal radius
    assert near.success and near.path_length_m == pytest.approx(0.3)
    assert near.extra["reach_m"] == 0.0


def test_random_walk_success_grows_with_the_distance_limit() -> None:
    grid = room(8.0, 6.0, (3.0, 0.0, 3.3, 4.0), (5.5, 2.0, 5.8, 6.0))
    a, b = (1.0, 1.0), (7.0, 5.0)
    limits = (15.0, 60.0, 400.0)
    success = {
        limit: [
            trial(
                grid, "random_walk", a, b, seed=seed, settings=BaselineSettings(max_travel_m=limit)
            ).success
            for seed in range(24)
        ]
        for limit in limits
    }
    for low, high in itertools.pairwise(limits):
        # the same seeded walk cut shorter: a success under a limit stays one under a larger
        assert all(h or not lo for lo, h in zip(success[low], success[high], strict=True))
    assert sum(success[limits[0]]) < sum(success[limits[-1]])
    long_walk = trial(grid, "random_walk", a, b)
    assert long_walk.success and long_walk.path_length_m == pytest.approx(
        path_length(long_walk.trajectory), abs=0.01
    )


def test_walks_stay_in_free_space_and_repeat_with_the_seed() -> None:
    grid = room(8.0, 6.0, (3.0, 0.0, 3.3, 4.0))
    a, b = (1.0, 1.0), (7.0, 5.0)
    for method in ("random_walk", "wall_bounce", "bug0_left", "bug1_right", "bug2_left"):
        first, again = trial(grid, method, a, b, seed=5), trial(grid, method, a, b, seed=5)
        assert first.trajectory == again.trajectory
        assert driven_in_free_space(grid, first), method


def test_wall_bounce_reflects_off_a_wall_like_a_mirror() -> None:
    grid = room(10.0, 6.0)
    # heading 45 degrees from (1, 1): up to the top wall, then down at -45 degrees
    settings = BaselineSettings(max_travel_m=12.0)
    result = trial(grid, "wall_bounce", (1.0, 1.0), (9.5, 5.5), settings=settings, heading_deg=45)
    assert result.extra["heading_deg"] == 45
    pts = result.trajectory
    assert pts[1][0] == pytest.approx(1.0 + (pts[1][1] - 1.0), abs=0.02)
    d_in = np.subtract(pts[1], pts[0])
    d_out = np.subtract(pts[2], pts[1])
    assert math.degrees(math.atan2(d_out[1], d_out[0])) == pytest.approx(
        -math.degrees(math.atan2(d_in[1], d_in[0])), abs=2.0
    )


# --- wave front -------------------------------------------------------------------------


def test_wave_front_first_arrival_is_within_5_percent_of_the_geodesic_on_an_l_corridor() -> None:
    # L-shaped corridor 1.2 m wide: 14 m east, then 10 m north
    grid = room(15.0, 11.0, (0.0, 1.4, 13.6, 11.0))
    a, b = (0.8, 0.75), (14.3, 10.2)
    geodesic = grid.geodesic_m(a, b)
    first = wave_front.first_arrival_m(grid, a, b, SETTINGS)
    assert first == pytest.approx(geodesic, rel=0.05)


def test_wave_front_run_reports_arrival_distribution() -> None:
    grid = room(6.0, 4.0, (3.0, 0.0, 3.2, 2.6))
    a, b = (1.0, 1.0), (5.0, 1.0)
    result = trial(grid, "wave_front", a, b)
    assert result.success
    first = result.extra["first_arrival_m"]
    assert 0 < first <= result.extra["travel_mean_m"] == result.path_length_m
    assert result.extra["travel_std_m"] > 0
    assert result.extra["coverage"] == pytest.approx(1.0, abs=2 * SETTINGS.vanish_threshold)
    mass = np.asarray(result.extra["arrival_mass"])
    bins = np.asarray(result.extra["arrival_bins_m"])
    assert mass.sum() == pytest.approx(1.0, abs=1e-3)
    assert np.sum(mass * bins) / mass.sum() == pytest.approx(result.path_length_m, abs=0.1)
    assert first >= grid.geodesic_m(a, b) * 0.8


# --- PERC (the paper's scene) -----------------------------------------------------------


@pytest.fixture(scope="module")
def perc(shared_data: Path) -> tuple[EvalGrid, list[Pair]]:
    folder = shared_data / "maps" / "robosim2d_perc"
    return load_grid(folder / "world.yaml"), load_manifest(folder / "manifest.yaml").pairs()


def test_perc_manifest_and_grid(perc: tuple[EvalGrid, list[Pair]]) -> None:
    grid, pairs = perc
    assert len(pairs) == 20
    for pair in pairs:
        assert grid.free_at(*pair.source_xy)
        geo = grid.geodesic_m(pair.source_xy, pair.target_xy, SETTINGS.goal_radius_m)
        assert math.dist(pair.source_xy, pair.target_xy) - 1e-6 <= geo < 20


def test_perc_bug2_and_wave_front_on_one_pair(perc: tuple[EvalGrid, list[Pair]]) -> None:
    grid, pairs = perc
    pair = next(p for p in pairs if (p.source, p.target) == ("C", "NW"))
    geo = grid.geodesic_m(pair.source_xy, pair.target_xy, SETTINGS.goal_radius_m)
    bug = METHODS["bug2_left"](pair.spec("bug2_left"), grid, SETTINGS)
    assert bug.success and geo - 0.1 <= bug.path_length_m < 1.2 * geo
    first = wave_front.first_arrival_m(grid, pair.source_xy, pair.target_xy, SETTINGS)
    assert first == pytest.approx(geo, rel=0.15)
