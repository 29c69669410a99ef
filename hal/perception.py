"""The per-frame perception result handed from the middlewares to the decision layer.

One type for both sources, CLIP and the simulation-only oracle, so the decision
layer cannot tell them apart; ``source`` says which one produced it so every log
and report can label oracle runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

PerceptionSource = Literal["clip", "oracle"]


@dataclass(frozen=True)
class Perception:
    """Score grids of one frame, each rows x cols (row 0 = near, row 1 = far; col 0 = left).

    - ``navigability``: [-1, 1], positive where free floor wins over obstacles.
    - ``target``: [-1, 1], positive where the target prompts win.
    - ``familiarity``: [0, 1], 1 where the tile matches a place already seen.
    - ``std``: per-tile pixel standard deviation (0..255 scale); low means feature-poor.
    """

    navigability: np.ndarray
    target: np.ndarray
    familiarity: np.ndarray
    std: np.ndarray
    stamp: float  # capture time of the frame
    seq: int = 0
    source: PerceptionSource = "clip"

    def __post_init__(self) -> None:
        shape = self.navigability.shape
        if len(shape) != 2:
            raise ValueError(f"Perception grids must be 2-D, got {shape}")
        for name in ("target", "familiarity", "std"):
            other = getattr(self, name).shape
            if other != shape:
                raise ValueError(f"Perception.{name} shape {other} differs from {shape}")

    @property
    def rows(self) -> int:
        return int(self.navigability.shape[0])

    @property
    def cols(self) -> int:
        return int(self.navigability.shape[1])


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


class PlaceMemory(Protocol):
    """A familiarity memory (the application's familiarity middleware): scores the tiles of
    a frame against the places seen and memorises them. The oracle takes one of these."""

    def score(self, frame: Embedded) -> np.ndarray: ...
