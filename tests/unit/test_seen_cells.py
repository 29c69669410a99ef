"""Familiarity ground truth: coarse map cells, the seen-views tracker and the ROC AUC."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sim_hal.seen_cells import CellGrid, SeenViews, roc_auc
from sim_hal.world.occupancy import OccupancyMap


def grid(res: float = 0.05, size: tuple[int, int] = (40, 60)) -> OccupancyMap:
    """An empty map of ``size`` (rows, columns) cells with its corner at (-1, -1)."""
    return OccupancyMap(np.zeros(size, dtype=np.int8), res, (-1.0, -1.0, 0.0))


def test_cells_are_whole_wall_cells_with_edges_off_every_wall_face() -> None:
    cells = CellGrid(grid(), 0.52)
    assert cells.factor == 10 and cells.cell_m == pytest.approx(0.5)
    # wall faces lie on the map's cell edges (x = -1 + k * 0.05): a point a hair either
    # side of one is in the same coarse cell, whichever face it is
    faces = -1.0 + 0.05 * np.arange(60)
    for eps in (1e-9, -1e-9):
        assert np.array_equal(
            cells.flat(faces + eps, np.zeros(60)), cells.flat(faces, np.zeros(60))
        )
    # edges sit half a wall cell off the faces: at x = -1 - 0.025 + k * 0.5
    left, right = cells.flat(np.array([-0.5 - 0.026, -0.5 - 0.024]), np.zeros(2))
    assert right == left + 1
    far = cells.flat(np.array([100.0, -100.0]), np.array([100.0, -100.0]))
    assert far.min() >= 0 and far.max() < cells.size  # clipped onto the grid


def views_of(tracker: SeenViews, *tiles: list[int]) -> object:
    return tracker.views([np.asarray(t, dtype=np.int64) for t in tiles])


def test_a_view_counts_as_seen_only_from_frames_at_least_the_gap_before() -> None:
    seen = SeenViews(CellGrid(grid(), 0.5), gap_frames=30, min_cosine=0.85)
    wall = [5, 5, 6, 6, 7]
    seen.add(views_of(seen, wall, [20, 21]), seq=10)
    for seq in range(11, 40):  # the same view a moment later is not "explored before"
        assert not seen.seen(views_of(seen, wall), seq).any()
        seen.add(views_of(seen, wall), seq)
    assert seen.seen(views_of(seen, wall), 40).all()  # frame 10 is 30 frames back
    best = seen.best_cosine(views_of(seen, wall, [20, 21, 22], [30], []), 41)
    assert best[0] == pytest.approx(1.0)
    assert best[1] == pytest.approx(2 / np.sqrt(6))  # two of three cells: cosine 0.82, unseen
    assert best[2] == 0.0 and best[3] == 0.0  # other cells, and a tile that saw nothing
    assert list(seen.seen(views_of(seen, wall, [20, 21, 22]), 41)) == [True, False]


def test_views_spill_over_into_more_blocks() -> None:
    seen = SeenViews(CellGrid(grid(), 0.5), gap_frames=1, min_cosine=0.85)
    for seq in range(300):  # 600 rows: merged blocks and some pending
        seen.add(views_of(seen, [seq % 20], [seq % 20 + 1]), seq)
    assert seen.seen(views_of(seen, [3], [25]), 300).tolist() == [True, False]
    early = seen.best_cosine(views_of(seen, [3]), 2)  # only frames 0 and 1 count
    assert early[0] == 0.0


def test_merged_blocks_give_every_earlier_view_and_no_later_one() -> None:
    """Over a mission's worth of frames (blocks merging as they fill), the best cosine is
    the brute-force maximum over the views at least the gap before, and a cell seen only
    later than that is not seen."""
    seen = SeenViews(CellGrid(grid(), 0.5), gap_frames=7, min_cosine=0.85)
    rng = np.random.default_rng(5)
    size = seen.cells.size
    kept: list[np.ndarray] = []  # dense rows, with the frame of each
    frames: list[int] = []
    for seq in range(400):  # 2,400 rows: blocks of 64 merged up to 1,024 and more
        corner = int(rng.integers(0, size - 8))
        tiles = [corner + rng.integers(0, 8, size=int(rng.integers(0, 12))) for _ in range(6)]
        views = seen.views(tiles)
        dense = views.toarray()
        old = np.array(kept)[np.array(frames) <= seq - 7] if kept else np.zeros((0, size))
        expected = (old @ dense.T).max(axis=0, initial=0.0) if len(old) else np.zeros(6)
        assert np.allclose(seen.best_cosine(views, seq), expected, atol=1e-12), seq
        seen.add(views, seq)
        kept.extend(dense)
        frames.extend([seq] * 6)


def brute_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Share of (positive, negative) pairs ordered right, ties counting one half."""
    pos, neg = scores[labels], scores[~labels]
    wins = sum(1.0 if p > n else 0.5 if p == n else 0.0 for p, n in itertools.product(pos, neg))
    return wins / (len(pos) * len(neg))


def test_roc_auc_is_the_mann_whitney_statistic_with_ties_counted_half() -> None:
    labels = np.array([True, True, False, False])
    assert roc_auc(np.array([0.9, 0.8, 0.1, 0.2]), labels) == 1.0
    assert roc_auc(np.array([0.1, 0.2, 0.9, 0.8]), labels) == 0.0
    assert roc_auc(np.ones(4), labels) == 0.5  # one score for all: chance
    rng = np.random.default_rng(3)
    scores = np.round(rng.uniform(size=60), 1)  # coarse: many ties, as the familiarity's 0s and 1s
    labels = rng.uniform(size=60) < 0.3
    assert roc_auc(scores, labels) == pytest.approx(brute_auc(scores, labels))
    assert np.isnan(roc_auc(scores, np.zeros(60, dtype=bool)))
