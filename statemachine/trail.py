"""Trail: where the rover has driven, so a look-around can tell a way on from the way back.

Familiarity (the paper's memory) tells views seen before from new ones. In an open hall
every view around the rover has been seen after one look-around, so familiarity alone
no longer says which way is new, and the deviation reward after a trap then turns the
rover round to the way it came: measured on the paper's own scene, a 63 m mission
that drove 88 % of its path over its own track between two traps. The trail answers
the question from odometry instead: for each heading, the share of its first
``reach_m`` (sampled every ``step_m`` beyond ``radius_m``) that passes within
``radius_m`` of a point already driven; that share times ``weight`` is the part of
the heading's margin above a wall that it loses. Positions are the odometry frame's, whose yaw
is the FC heading, so headings match the look-around's bins.

It also keeps where the kill-switch stopped the rover (:meth:`Trail.block`: a mark
``block_ahead_m`` along the blocked drive) and where navigate stalled (:meth:`Trail.mark`
along the heading). A heading whose ray passes within
``block_radius_m`` of a mark is blocked whatever the camera says: a blank wall that
CLIP (and the oracle's error model) takes for open floor stays the same wall when
the rover comes back, and the LiDAR, the last line of defence, stopped it there once.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from statemachine.settings import Trail as TrailSettings

MAX_POINTS = 20_000  # 2 km at the default spacing; the oldest are dropped beyond it


class Trail:
    """Odometry positions every ``spacing_m`` of travel since the mission started, and the
    marks where the kill-switch stopped the rover."""

    def __init__(self, settings: TrailSettings) -> None:
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        self._points: list[tuple[float, float]] = []
        self._marks: list[tuple[float, float]] = []
        self._trees: dict[str, cKDTree] = {}  # built on demand, dropped when points change
        self.position: tuple[float, float] | None = None

    def __len__(self) -> int:
        return len(self._points)

    @property
    def marks(self) -> int:
        return len(self._marks)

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
        self._trees.pop("points", None)

    def block(self, yaw: float, vx: float, vy: float) -> None:
        """The kill-switch stopped a drive along body (vx, vy) here: mark the spot ahead."""
        if math.hypot(vx, vy) > 0:
            self.mark(yaw + math.atan2(vy, vx))

    def mark(self, way: float) -> None:
        """The way ``way`` (odometry heading) from here led nowhere: mark the spot ahead."""
        if self.position is None:
            return
        ahead = self.settings.block_ahead_m
        x, y = self.position
        self._marks.append((x + ahead * math.cos(way), y + ahead * math.sin(way)))
        if len(self._marks) > MAX_POINTS:
            del self._marks[0]
        self._trees.pop("marks", None)

    def _tree(self, which: str) -> cKDTree:
        if which not in self._trees:
            self._trees[which] = cKDTree(
                np.asarray(self._points if which == "points" else self._marks)
            )
        return self._trees[which]

    def _near(self, which: str, headings: np.ndarray, start: float, radius: float) -> np.ndarray:
        """Per heading and ray sample (``start`` to ``reach_m``): within ``radius``?"""
        s = self.settings
        assert self.position is not None
        ranges = np.arange(start, s.reach_m + s.step_m / 2, s.step_m)
        x = self.position[0] + np.cos(headings)[:, None] * ranges[None, :]
        y = self.position[1] + np.sin(headings)[:, None] * ranges[None, :]
        samples = np.stack([x.ravel(), y.ravel()], axis=1)
        near, _ = self._tree(which).query(samples, distance_upper_bound=radius)
        return np.isfinite(near).reshape(x.shape)

    def visited(self, headings: np.ndarray) -> np.ndarray:
        """Per heading (rad, odometry frame) the share of its ray from here over the trail.

        Zeros before any position is known or while the trail is one point (the start).
        """
        headings = np.asarray(headings, dtype=float)
        if self.position is None or len(self._points) < 2:
            return np.zeros(headings.shape)
        s = self.settings
        return self._near("points", headings, s.radius_m + s.step_m, s.radius_m).mean(axis=1)

    def blocked(self, headings: np.ndarray) -> np.ndarray:
        """Per heading 1.0 where its ray passes within ``block_radius_m`` of a kill-switch mark."""
        headings = np.asarray(headings, dtype=float)
        if self.position is None or not self._marks:
            return np.zeros(headings.shape)
        s = self.settings
        near = self._near("marks", headings, s.step_m, s.block_radius_m)
        return near.any(axis=1).astype(float)

    def block_penalty(self, headings: np.ndarray) -> np.ndarray:
        """Per heading ``block_weight`` where it is blocked (:meth:`blocked`), else 0."""
        return self.settings.block_weight * self.blocked(headings)

    def penalty(self, headings: np.ndarray) -> np.ndarray:
        """Per heading, the share in [0, 1] of its margin above a wall that it loses:
        ``weight`` x the visited share + :meth:`block_penalty`, at most 1.

        Relative, not absolute, so the way back out of a dead end, the one way left,
        stays better than the walls around it (:func:`discount`).
        """
        headings = np.asarray(headings, dtype=float)
        share = self.settings.weight * self.visited(headings) + self.block_penalty(headings)
        return np.minimum(share, 1.0)


def discount(score: np.ndarray, penalty: np.ndarray, floor: float) -> np.ndarray:
    """``score`` less ``penalty`` times its margin above ``floor`` (the score of a wall)."""
    return score - penalty * np.maximum(score - floor, 0.0)
