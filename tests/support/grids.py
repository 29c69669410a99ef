"""Perception grids built from a few numbers, so a test states only the tiles it cares about."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hal.perception import Perception

#: What a grid value may be: one number for every tile, one row (near and far alike), or
#: the whole rows x cols grid.
GridValue = float | Sequence[float] | Sequence[Sequence[float]] | np.ndarray

SHAPE = (2, 3)  # the firmware's default tiling: near and far row, three columns


def _shape(values: tuple[GridValue, ...]) -> tuple[int, int]:
    for value in values:
        array = np.asarray(value, dtype=float)
        if array.ndim == 2:
            return (int(array.shape[0]), int(array.shape[1]))
        if array.ndim == 1:
            return (SHAPE[0], int(array.shape[0]))
    return SHAPE


def _grid(value: GridValue, shape: tuple[int, int]) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    return np.array(np.broadcast_to(array, shape), dtype=float)


def perception(
    stamp: float = 0.0,
    *,
    nav: GridValue = 0.6,
    target: GridValue = -0.5,
    fam: GridValue = 0.0,
    std: GridValue = 50.0,
    seq: int = 0,
) -> Perception:
    """A frame's grids: free floor (0.6), no target (-0.5), nothing familiar, enough texture.

    The shape follows the first grid given as a row or 2-D array (2 x 3 otherwise).
    """
    shape = _shape((nav, target, fam, std))
    return Perception(
        navigability=_grid(nav, shape),
        target=_grid(target, shape),
        familiarity=_grid(fam, shape),
        std=_grid(std, shape),
        stamp=stamp,
        seq=seq,
    )
