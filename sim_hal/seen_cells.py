"""Ground truth for familiarity: which map cells each tile saw, and when (simulation only).

The simulator knows where every pixel lands, so it can tell whether a tile looks at
a place explored earlier without any descriptor. A tile's *view* is the histogram of
the coarse map cells its pixels land on (:class:`CellGrid`: square cells whose edges
sit half a wall cell off every wall face, so no rendered surface point lies on an
edge). :class:`SeenViews` keeps the views of every tile scored so far; a tile looks
at a seen place when a tile of a frame at least ``gap_frames`` earlier had a view
with cosine at least ``min_cosine`` to its own (nearly the same cells in nearly the
same proportions). The gap keeps the frames just before (the same view 0.1 s on) out,
as the familiarity middleware's ``settle_s`` does. :func:`roc_auc` rates a score
against that.
"""

from __future__ import annotations

import bisect

import numpy as np
import scipy.sparse as sp
from scipy.stats import rankdata

from sim_hal.world.occupancy import OccupancyMap

BLOCK_ROWS = 64  # views are stacked into sparse blocks of at least this many rows


class CellGrid:
    """Square cells of about ``cell_m`` (a whole number of wall cells) over ``grid``."""

    def __init__(self, grid: OccupancyMap, cell_m: float) -> None:
        self.grid = grid
        self.factor = max(1, round(cell_m / grid.resolution))
        self.cell_m = self.factor * grid.resolution
        self.shape = (
            grid.height // self.factor + 2,  # rows (y); + 2: the half-cell shift and a margin
            grid.width // self.factor + 2,
        )
        self.size = self.shape[0] * self.shape[1]

    def flat(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Flat cell index of world points (clipped to the grid: the map is walled in)."""
        lx, ly = self.grid.world_to_local(x, y)
        half = 0.5 * self.grid.resolution
        ix = np.clip(np.floor((lx + half) / self.cell_m).astype(np.int64), 0, self.shape[1] - 1)
        iy = np.clip(np.floor((ly + half) / self.cell_m).astype(np.int64), 0, self.shape[0] - 1)
        return iy * self.shape[1] + ix


class SeenViews:
    """Every scored tile's cell histogram, by camera frame, for the seen/unseen truth."""

    def __init__(self, cells: CellGrid, gap_frames: int, min_cosine: float) -> None:
        self.cells = cells
        self.gap_frames = gap_frames
        self.min_cosine = min_cosine
        # By cell columns, so a query reads only its cells; oldest first, each at least twice
        # the rows of the next, so a long mission has few blocks (a query costs per block).
        self._blocks: list[sp.csc_matrix] = []
        self._pending: list[sp.csr_matrix] = []
        self._seqs: list[int] = []  # camera frame of every stored row, in order

    def views(self, tiles: list[np.ndarray]) -> sp.csr_matrix:
        """Unit cell histograms (one row per tile) of each tile's flat cell indices."""
        n, size = len(tiles), self.cells.size
        rows = np.repeat(np.arange(n, dtype=np.int64), [t.size for t in tiles])
        flat = np.concatenate(tiles) if tiles else np.zeros(0, np.int64)
        keys, counts = np.unique(rows * size + flat, return_counts=True)  # sorted: row, then cell
        row = keys // size
        counts = counts.astype(np.float64)
        norms = np.sqrt(np.bincount(row, counts * counts, minlength=n))  # exact: integer sums
        inverse = 1.0 / np.where(norms > 0, norms, 1.0)
        indptr = np.searchsorted(row, np.arange(n + 1))
        return sp.csr_matrix((counts * inverse[row], keys % size, indptr), shape=(n, size))

    def best_cosine(self, views: sp.csr_matrix, seq: int) -> np.ndarray:
        """Per tile, its best cosine with a view at least ``gap_frames`` frames before ``seq``."""
        old = bisect.bisect_right(self._seqs, seq - self.gap_frames)  # rows old enough
        best = np.zeros(views.shape[0])
        cells = np.unique(views.indices)  # only the columns of the cells these tiles saw
        if old == 0 or cells.size == 0:
            return best
        mine = views[:, cells].toarray().T
        blocks = [*self._blocks]
        if self._pending:
            blocks.append(sp.csc_matrix(sp.vstack(self._pending)))
        start = 0
        for block in blocks:
            cos = block[:, cells] @ mine  # rows x tiles
            best = np.maximum(best, cos[: old - start].max(axis=0, initial=0.0))
            start += block.shape[0]
            if start >= old:
                break
        return best

    def seen(self, views: sp.csr_matrix, seq: int) -> np.ndarray:
        """Which tiles look at a seen place: best earlier cosine at least ``min_cosine``."""
        return self.best_cosine(views, seq) >= self.min_cosine

    def add(self, views: sp.csr_matrix, seq: int) -> None:
        """Keep the views of frame ``seq`` (frames come in order)."""
        self._pending.append(views)
        self._seqs.extend([seq] * views.shape[0])
        if sum(b.shape[0] for b in self._pending) >= BLOCK_ROWS:
            block = sp.vstack(self._pending)
            self._pending = []
            while self._blocks and self._blocks[-1].shape[0] < 2 * block.shape[0]:
                block = sp.vstack([self._blocks.pop(), block])  # rows stay in frame order
            self._blocks.append(sp.csc_matrix(block))


def roc_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve of ``scores`` for boolean ``labels`` (Mann-Whitney U).

    Tied scores share their average rank, so a tie counts one half; NaN when one
    class is empty.
    """
    s = np.asarray(scores, dtype=np.float64).ravel()
    y = np.asarray(labels, dtype=bool).ravel()
    pos, neg = int(y.sum()), int((~y).sum())
    if pos == 0 or neg == 0:
        return float("nan")
    ranks = rankdata(s)
    return float((ranks[y].sum() - pos * (pos + 1) / 2.0) / (pos * neg))
