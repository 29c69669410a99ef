"""Checks of the decision layer's inputs: a bad grid or pose is named, never driven on."""

from __future__ import annotations

import math

import numpy as np

from hal.perception import Perception
from hal.types import Attitude, Pose

_RANGES = {
    "navigability": (-1.0, 1.0),
    "target": (-1.0, 1.0),
    "familiarity": (0.0, 1.0),
    "std": (0.0, math.inf),
}
_SLACK = 1e-6  # float noise from the correlation arithmetic


def perception_problem(p: Perception) -> str | None:
    """What is wrong with ``p`` (non-finite or out-of-range scores), or None when usable."""
    if not isinstance(p, Perception):
        return f"expected Perception, got {type(p).__name__}"
    if p.rows < 1 or p.cols < 1:
        return f"empty perception grid {p.rows}x{p.cols}"
    if not math.isfinite(p.stamp):
        return f"perception stamp {p.stamp!r} is not finite"
    for name, (low, high) in _RANGES.items():
        grid = np.asarray(getattr(p, name), dtype=float)
        if not np.isfinite(grid).all():
            return f"perception.{name} holds non-finite values"
        if grid.min() < low - _SLACK or grid.max() > high + _SLACK:
            return f"perception.{name} outside [{low}, {high}]: {grid.min():.3g}..{grid.max():.3g}"
    return None


def pose_problem(pose: Pose) -> str | None:
    values = {"x": pose.x, "y": pose.y, "yaw": pose.yaw, "distance": pose.distance}
    bad = [k for k, v in values.items() if not math.isfinite(v)]
    return f"pose {', '.join(bad)} not finite" if bad else None


def attitude_problem(attitude: Attitude) -> str | None:
    if not (math.isfinite(attitude.yaw) and math.isfinite(attitude.stamp)):
        return f"attitude yaw {attitude.yaw!r} / stamp {attitude.stamp!r} not finite"
    return None
