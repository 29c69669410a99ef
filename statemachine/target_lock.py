"""Target lock: steer to the tile column that sees the target (around what blocks it),
approach, decide success.

Success rule (docs/decision.md): the best target score of the near row's
column(s) straight ahead (those whose centre is within half a column of bearing 0,
where the LiDAR's forward range is measured) is at least ``success_threshold`` in
``success_frames`` consecutive frames and, when ``success_range_m`` is set and a
forward range is known, that range is at most ``success_range_m``. A bear seen beside
a shelf corner that stands within the range is not a success. The target counts as
lost when every tile of a frame scores below ``lost_threshold``; lost for
``lost_timeout_s`` ends the lock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hal.perception import Perception
from hal.types import MotionCommand
from statemachine.angles import ahead_columns, column_bearings, column_softmax
from statemachine.mixer import navigability_ahead, speed_share
from statemachine.settings import TargetLock as TargetLockSettings
from statemachine.ties import side
from statemachine.trail import discount


class TargetSighting:
    """Confirms a sighting: ``frames`` consecutive frames with a tile at or above ``threshold``."""

    def __init__(self, threshold: float, frames: int) -> None:
        self.threshold = threshold
        self.frames = frames
        self.streak = 0
        self.held_until = -math.inf

    def reset(self) -> None:
        self.streak = 0

    def hold_off(self, until: float) -> None:
        """Confirm nothing from frames captured before ``until`` (a retry after a trap)."""
        self.held_until = until
        self.streak = 0

    def update(self, p: Perception) -> bool:
        seen = float(p.target.max()) >= self.threshold and p.stamp >= self.held_until
        self.streak = self.streak + 1 if seen else 0
        return self.streak >= self.frames


def target_bearing(p: Perception, hfov_rad: float, floor: float) -> float | None:
    """Target bearing (rad, CCW positive): column centres weighted by score above ``floor``."""
    excess = np.maximum(p.target.max(axis=0) - floor, 0.0)
    if excess.sum() <= 0:
        return None
    return float(excess @ column_bearings(p.cols, hfov_rad) / excess.sum())


def approach_bearing(
    p: Perception, hfov_rad: float, s: TargetLockSettings, blocked: np.ndarray | None = None
) -> float:
    """Where to drive while the target is in view (rad, CCW positive), around what blocks it.

    Column score ``D_c = target_gain * (target_c - lost_threshold)+ + avoid_weight * nav_c``
    (target_c the column's best score, nav_c its near-row navigability), softmax at
    ``steer_temperature``: a clear target column wins, a blocked one loses to the free
    column beside it, so the rover steers past a shelf corner instead of into it. With
    ``avoid_weight`` 0 the caller drives straight at :func:`target_bearing` instead.
    ``blocked`` (per column, in [0, 1]: the trail's kill-switch marks) takes that share
    of a column's margin above a blocked, targetless column's off it: a bear seen
    through a shelf is not approached through the shelf twice.
    """
    excess = np.maximum(p.target.max(axis=0) - s.lost_threshold, 0.0)
    score = s.target_gain * excess + s.avoid_weight * p.navigability[0]
    if blocked is not None:
        score = discount(score, blocked, -s.avoid_weight)
    return column_softmax(score, hfov_rad, s.steer_temperature)[1]


@dataclass(frozen=True)
class LockStep:
    command: MotionCommand
    success: bool = False
    lost: bool = False
    reason: str = ""


class TargetLockBehaviour:
    """Fed every tick; a new frame updates the steering, ``None`` keeps the last command."""

    def __init__(
        self, settings: TargetLockSettings, hfov_rad: float, approach_speed: float
    ) -> None:
        self.settings = settings
        self.hfov = hfov_rad
        self.approach_speed = approach_speed
        self.begin(0.0)

    def begin(self, now: float) -> None:
        self.last_seen = now
        self.last_bearing = 0.0
        self.success_streak = 0
        self._command = MotionCommand(stamp=now)

    def near_ahead(self, p: Perception) -> float:
        """Best target score of the near row straight ahead."""
        return float(p.target[0, ahead_columns(p.cols)].max())

    def _success(self, p: Perception, forward_range: float | None) -> bool:
        s = self.settings
        near = self.near_ahead(p)
        self.success_streak = self.success_streak + 1 if near >= s.success_threshold else 0
        in_range = (
            s.success_range_m is None or forward_range is None or forward_range <= s.success_range_m
        )
        return self.success_streak >= s.success_frames and in_range

    def update(
        self,
        now: float,
        p: Perception | None,
        forward_range: float | None,
        blocked: np.ndarray | None = None,
    ) -> LockStep:
        """One tick; ``blocked`` per column as in :func:`approach_bearing`."""
        s = self.settings
        if p is not None:
            seen_at = target_bearing(p, self.hfov, s.lost_threshold)
            if seen_at is not None:
                bearing = (
                    seen_at if s.avoid_weight == 0 else approach_bearing(p, self.hfov, s, blocked)
                )
                self.last_seen = now
                self.last_bearing = seen_at  # a lost target is searched for where it was
                speed = self.approach_speed * max(math.cos(bearing), 0.0)
                if self.near_ahead(p) >= s.success_threshold:  # arriving: let success come
                    speed *= s.arrive_speed_fraction  # before the kill-switch's reach does
                elif s.ahead_min_navigability is not None:  # not the bear ahead: a post
                    ahead = navigability_ahead(p)
                    speed *= speed_share(ahead, s.ahead_min_navigability)
                self._command = MotionCommand(
                    vx=speed, yaw_rate=s.yaw_gain * bearing, stamp=now, source_stamp=p.stamp
                )
            else:
                turn = side(self.last_bearing) * s.search_yaw_rate_rad_s  # dead ahead: left
                self._command = MotionCommand(yaw_rate=turn, stamp=now, source_stamp=p.stamp)
            if self._success(p, forward_range):
                near = self.near_ahead(p)
                rng = "" if forward_range is None else f", forward range {forward_range:.2f} m"
                return LockStep(
                    MotionCommand(stamp=now, source_stamp=p.stamp),
                    success=True,
                    reason=f"near-row target ahead {near:.2f} >= {s.success_threshold} "
                    f"for {self.success_streak} frames{rng}",
                )
        unseen = now - self.last_seen
        if unseen >= s.lost_timeout_s:
            return LockStep(
                MotionCommand(stamp=now),
                lost=True,
                reason=f"target not seen for {unseen:.1f} s (>= {s.lost_timeout_s} s)",
            )
        return LockStep(self._command)
