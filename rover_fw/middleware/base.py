"""What every correlation middleware consumes and produces.

A middleware maps the N tile embeddings of one frame (plus the tiles' pixel std
and the frame's time) to one rows x cols score grid, in the tile order of
:class:`hal.tiles.Slicer` (row 0 near, column 0 left).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from hal.perception import Embedded

#: rows of the right-hand matrix per product in :func:`cosines`
COSINE_BLOCK = 64


def cosines(tiles: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """N x K dot products of unit vectors, in blocks of :data:`COSINE_BLOCK` columns.

    Blocking keeps each product below OpenBLAS's threading threshold: a two-thread
    6 x 512 x 512 product waits a scheduler slice whenever another process holds the
    second core (measured here: median 0.15 ms but p90 16 ms; blocked: p90 0.16 ms),
    which would add that jitter to every frame's correlation stage.
    """
    if len(vectors) <= COSINE_BLOCK:
        return tiles @ vectors.T
    out = np.empty((tiles.shape[0], len(vectors)), dtype=np.result_type(tiles, vectors))
    for start in range(0, len(vectors), COSINE_BLOCK):
        block = vectors[start : start + COSINE_BLOCK]
        np.matmul(tiles, block.T, out=out[:, start : start + len(block)])
    return out


class Middleware(ABC):
    """Embeddings of one frame -> one rows x cols score grid."""

    @abstractmethod
    def score(self, frame: Embedded) -> np.ndarray:
        """The rows x cols grid of this middleware's score for ``frame``."""
