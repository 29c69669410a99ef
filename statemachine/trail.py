"""Trail: where the rover has driven, so a look-around can tell a way on from the way back.

Familiarity (the paper's memory) tells views seen before from new ones. In an open hall
every view around the rover has been seen after one look-around, so familiarity alone
no longer says which way is new, and the deviation reward after a trap then turns the
rover round to the way it came: measured on the paper's own scene, a 63 m mission
that drove 88 % of its path over its own track between two traps. The trail answers
the question from odometry instead: for each heading, the share of its first
``reach_m`` (sampled every ``step_m`` beyond ``radius_m``) that passes within
``radius_m`` of a point already driven. Positions are the odometry frame's, whose yaw
is the FC heading, so headings match the look-around's bins.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from statemachine.settings import Trail as TrailSettings

MAX_POINTS = 20_000  # 2 km at the default spacing; the oldest are dropped beyond it


class Trail:
    """Odometry positions every ``spacing_m`` of travel since the mission started."""

    def __init__(self, settings: TrailSettings) -> None:
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        self._points: list[tuple[float, float]] = []
        self._tree: cKDTree | None = None
        self.position: tuple[float, float] | None = None

    def __len__(self) -> int:
        return len(self._points)

    def add(self, x: float, y: float) -> None:
        """The rover is at (x, y); a point is kept once it is ``spacing_m`` from the last."""
        self.position = (x, y)
        if self._points:
            lx, ly = self._points[-1]
            if math.hypot(x - lx, y - ly) < self.settings.spacing_m:
                return
        self._points.append((x, y))
        if len(self._points) > MAX_POINTS:
            del self._points[0]
        self._tree = None

    def visited(self, headings: np.ndarray) -> np.ndarray:
        """Per heading (rad, odometry frame) the share of its ray from here over the trail.

        Zeros before any position is known or while the trail is one point (the start).
        """
        headings = np.asarray(headings, dtype=float)
        s = self.settings
        if self.position is None or len(self._points) < 2:
            return np.zeros(headings.shape)
        if self._tree is None:
            self._tree = cKDTree(np.asarray(self._points))
        ranges = np.arange(s.radius_m + s.step_m, s.reach_m + s.step_m / 2, s.step_m)
        x = self.position[0] + np.cos(headings)[:, None] * ranges[None, :]
        y = self.position[1] + np.sin(headings)[:, None] * ranges[None, :]
        samples = np.stack([x.ravel(), y.ravel()], axis=1)
        near, _ = self._tree.query(samples, distance_upper_bound=s.radius_m)
        return np.isfinite(near).reshape(x.shape).mean(axis=1)

    def penalty(self, heading: float | None, bearings: np.ndarray) -> np.ndarray | None:
        """``weight`` x the visited share of each bearing from ``heading``; None when unknown."""
        if heading is None or self.settings.weight == 0:
            return None
        return self.settings.weight * self.visited(heading + np.asarray(bearings, dtype=float))
