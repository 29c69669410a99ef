"""Ties: how every choice of the behaviours treats scores that differ only by rounding.

Scores come out of BLAS and SIMD kernels whose rounding differs between machines
(AVX2 and AVX-512 sum in a different order), so two headings that are equally good
differ by ~1e-16 in the last bits, and which one a plain ``argmax`` picks depends on
the machine. A rover on a featureless floor then turned half way round on one
machine and drove straight on another. The rule here: scores within
:data:`SCORE_TOLERANCE` of the best are equally good, and of those the smallest turn
from the current heading wins (turns within :data:`ANGLE_TOLERANCE` of each other
are the same turn; then the left, CCW one, the look-around's direction of turn).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Scores (in [-1, 1]) closer than this to the best are as good as the best: far above
#: rounding (~1e-16, and the 1e-9 noise the tests add), far below any difference a
#: behaviour is meant to act on (~1e-2).
SCORE_TOLERANCE = 1e-6
#: Turns (rad) closer than this are the same turn (0.00006 deg; bins are degrees apart).
ANGLE_TOLERANCE = 1e-6


def level(scores: np.ndarray, tolerance: float = SCORE_TOLERANCE) -> np.ndarray:
    """``scores - max`` with everything within ``tolerance`` of the best raised to 0.

    Continuous in ``scores`` (noise of size e moves it by at most 2 e), so a softmax
    over it gives tied columns exactly equal weights; nan stays nan.
    """
    return np.minimum(scores - np.nanmax(scores) + tolerance, 0.0)


def nearest(turns: Sequence[float]) -> int:
    """Index of the smallest turn; of turns alike within ANGLE_TOLERANCE the left, then first."""
    values = np.asarray(turns, dtype=float)
    size = np.abs(values)
    near = np.flatnonzero(size <= size.min() + ANGLE_TOLERANCE)
    return int(near[np.argmax(values[near])])


def best(scores: Sequence[float], turns: Sequence[float]) -> int | None:
    """Index of the best score, ties going to :func:`nearest`; ``None`` if all are nan."""
    values = np.asarray(scores, dtype=float)
    if np.isnan(values).all():
        return None
    tied = np.flatnonzero(level(values) == 0.0)
    return int(tied[nearest(np.asarray(turns, dtype=float)[tied])])


def ranked(scores: Sequence[float], turns: Sequence[float]) -> list[int]:
    """Indices of the non-nan scores, best first, each step broken by :func:`best`."""
    values = np.asarray(scores, dtype=float).copy()
    order: list[int] = []
    while (i := best(values, turns)) is not None:
        order.append(i)
        values[i] = np.nan
    return order


def side(angle: float) -> float:
    """+1.0 for a turn to the left, -1.0 to the right; a turn within ANGLE_TOLERANCE goes left."""
    return -1.0 if angle < -ANGLE_TOLERANCE else 1.0
