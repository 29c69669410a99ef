"""The per-frame perception result handed from the middlewares to the decision layer.

One type for both sources, CLIP and the simulation-only oracle, so the decision
layer cannot tell them apart; ``source`` says which one produced it so every log
and report can label oracle runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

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
