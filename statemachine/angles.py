"""Heading arithmetic shared by the behaviours: wrapping and where each tile column looks."""

from __future__ import annotations

import numpy as np

from hal.types import wrap_angle


def difference(a: float, b: float) -> float:
    """Signed shortest turn from ``b`` to ``a`` in (-pi, pi]."""
    return wrap_angle(a - b)


def column_bearings(cols: int, hfov_rad: float) -> np.ndarray:
    """Bearing of each tile column's centre, CCW positive (col 0, the left one, is positive)."""
    centres = (np.arange(cols) + 0.5) / cols  # 0..1 across the image, left to right
    return (0.5 - centres) * hfov_rad


def row_weights(rows: int, decay: float) -> np.ndarray:
    """Normalised weights ``decay**r``: the near row (0) counts most, farther rows less."""
    weights = decay ** np.arange(rows, dtype=float)
    return weights / weights.sum()
