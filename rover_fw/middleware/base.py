"""What every correlation middleware consumes and produces.

A middleware maps the N tile embeddings of one frame (plus the tiles' pixel std
and the frame's time) to one rows x cols score grid, in the tile order of
:class:`rover_fw.perception.slicer.Slicer` (row 0 near, column 0 left).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Embedded:
    """One frame after inference: unit embeddings and per-tile std."""

    embeddings: np.ndarray  # N x D float32 unit vectors
    std: np.ndarray  # N pixel std (0..255)
    rows: int
    cols: int
    stamp: float
    seq: int = 0

    def __post_init__(self) -> None:
        n = self.rows * self.cols
        if self.embeddings.ndim != 2 or self.embeddings.shape[0] != n:
            raise ValueError(
                f"embeddings must be {n} x D for a {self.rows}x{self.cols} grid, "
                f"got {self.embeddings.shape}"
            )
        if self.std.shape != (n,):
            raise ValueError(f"std must have {n} entries, got shape {self.std.shape}")

    def grid(self, values: np.ndarray) -> np.ndarray:
        """N per-tile values as the rows x cols float32 grid."""
        return np.asarray(values, dtype=np.float32).reshape(self.rows, self.cols)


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
