"""Heading arithmetic shared by the behaviours: wrapping and where each tile column looks."""

from __future__ import annotations

import numpy as np

from hal.types import wrap_angle
from statemachine.ties import level


def difference(a: float, b: float) -> float:
    """Signed shortest turn from ``b`` to ``a`` in (-pi, pi]."""
    return wrap_angle(a - b)


def column_bearings(cols: int, hfov_rad: float) -> np.ndarray:
    """Bearing of each tile column's centre, CCW positive (col 0, the left one, is positive)."""
    centres = (np.arange(cols) + 0.5) / cols  # 0..1 across the image, left to right
    return (0.5 - centres) * hfov_rad


def ahead_columns(cols: int) -> np.ndarray:
    """The columns straight ahead: centre within half a column of bearing 0 (1 or 2 of them).

    Column c's bearing is (cols - 1 - 2c) / (2 cols) of the field of view and half a column
    is 1 / (2 cols) of it, so the field of view cancels and the test is on integers.
    """
    return np.abs(cols - 1 - 2 * np.arange(cols)) <= 1


def column_softmax(
    score: np.ndarray, hfov_rad: float, temperature: float
) -> tuple[np.ndarray, float]:
    """Softmax weights of the column scores at ``temperature`` and their bearing (rad).

    Columns tied with the best (``ties.level``) weigh exactly the same, and the sum pairs
    mirrored columns (= weights @ bearings, as bearings mirror about the centre) so it is
    exactly 0 when the weights are symmetric, which a dot product's rounding is not.
    """
    logits = level(score) / temperature
    weights = np.exp(logits) / np.exp(logits).sum()
    bearing = float((weights - weights[::-1]) @ column_bearings(len(score), hfov_rad)) / 2.0
    return weights, bearing


def row_weights(rows: int, decay: float) -> np.ndarray:
    """Normalised weights ``decay**r``: the near row (0) counts most, farther rows less."""
    weights = decay ** np.arange(rows, dtype=float)
    return weights / weights.sum()
