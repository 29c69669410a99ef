"""Cover the wall cells of a grid with few axis-aligned rectangles.

One box per cell would give PyBullet hundreds of thousands of bodies on a
warehouse map; merging each row's runs of wall cells and stacking identical
runs of consecutive rows gives a few thousand boxes that cover exactly the
same cells, in one pass over the grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Rect:
    """Cells ``ix0 <= ix < ix1``, ``iy0 <= iy < iy1`` of the grid."""

    ix0: int
    iy0: int
    ix1: int
    iy1: int

    @property
    def cells(self) -> int:
        return (self.ix1 - self.ix0) * (self.iy1 - self.iy0)


def row_runs(row: np.ndarray) -> list[tuple[int, int]]:
    """Half-open ``(start, stop)`` column ranges of the True runs in a boolean row."""
    padded = np.concatenate(([False], row.astype(bool), [False]))
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def merge_rectangles(mask: np.ndarray) -> list[Rect]:
    """Disjoint rectangles whose union is exactly the True cells of ``mask`` (H x W).

    A run continues a rectangle from the row below when it spans the same
    columns; otherwise the rectangle is closed and a new one starts.
    """
    if mask.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {mask.shape}")
    done: list[Rect] = []
    open_: dict[tuple[int, int], int] = {}  # (start, stop) -> first row
    for iy in range(mask.shape[0]):
        runs = set(row_runs(mask[iy]))
        for run in [r for r in open_ if r not in runs]:
            done.append(Rect(run[0], open_.pop(run), run[1], iy))
        for run in runs:
            open_.setdefault(run, iy)
    for run, iy0 in open_.items():
        done.append(Rect(run[0], iy0, run[1], mask.shape[0]))
    done.sort(key=lambda r: (r.iy0, r.ix0))
    return done


#: A rectangle's sides in the order :func:`sim_hal.world.meshes.add_box` builds them.
SIDES = ("-y", "+x", "+y", "-x")


def open_sides(rect: Rect, mask: np.ndarray) -> tuple[bool, bool, bool, bool]:
    """Which sides of ``rect`` (``SIDES`` order) face at least one cell that is not in ``mask``.

    A side whose every neighbouring cell is masked too lies inside the union of the
    rectangles (or on the grid's edge, facing out of the map): no view from a free
    cell can see it, so a renderer may leave it out.
    """
    h, w = mask.shape

    def faces_free(iy0: int, iy1: int, ix0: int, ix1: int) -> bool:
        if iy0 < 0 or ix0 < 0 or iy1 > h or ix1 > w:
            return False
        return not bool(mask[iy0:iy1, ix0:ix1].all())

    r = rect
    return (
        faces_free(r.iy0 - 1, r.iy0, r.ix0, r.ix1),
        faces_free(r.iy0, r.iy1, r.ix1, r.ix1 + 1),
        faces_free(r.iy1, r.iy1 + 1, r.ix0, r.ix1),
        faces_free(r.iy0, r.iy1, r.ix0 - 1, r.ix0),
    )


def rasterize(rects: list[Rect], shape: tuple[int, int]) -> np.ndarray:
    """The boolean grid covered by ``rects`` (used to check a cover)."""
    out = np.zeros(shape, dtype=bool)
    for r in rects:
        out[r.iy0 : r.iy1, r.ix0 : r.ix1] = True
    return out
