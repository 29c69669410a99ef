"""Motion mixer: the per-tile scores of one frame -> a body velocity (the navigate behaviour).

The paper's rule in numbers: prefer navigable, less familiar tiles, avoid
feature-poor (low std) tiles whose scores are unreliable, and keep to the middle
of the free space. The formula is in docs/decision.md; the names below follow it.
Column scores within ``ties.SCORE_TOLERANCE`` of the best count as the best, so on
a featureless floor every column weighs exactly the same and the bearing is 0
whatever the rounding (``ties``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hal.perception import Perception
from hal.settings import Geometry
from hal.types import MotionCommand
from statemachine.angles import ahead_columns, column_bearings, column_softmax, row_weights
from statemachine.settings import Mixer
from statemachine.trail import discount


@dataclass(frozen=True)
class MixerTrace:
    """Intermediate values of one mix, for the mission log and the tests."""

    column_score: np.ndarray  # D_c
    column_navigability: np.ndarray  # N_c
    weights: np.ndarray  # softmax p_c
    bearing: float  # theta*, rad, CCW positive
    navigability: float  # g: navigability of the chosen way
    ahead: float  # near-row navigability straight ahead (the worst of the middle columns)
    balance: float  # beta in [-1, 1], positive: more free space on the left


def navigability_ahead(p: Perception) -> float:
    """Near-row navigability straight ahead, where the body drives: the worse middle column."""
    return float(p.navigability[0, ahead_columns(p.cols)].min())


def speed_share(navigability: float, stop: float) -> float:
    """Share of the cruise speed: 0 at or below ``stop``, rising linearly to 1 at 1."""
    return float(np.clip((navigability - stop) / (1.0 - stop), 0.0, 1.0))


class MotionMixer:
    """Scores -> (vx, vy, yaw rate); 3-DOF on an omni base, 2-DOF (vy = 0) on a differential one."""

    def __init__(self, settings: Mixer, geometry: Geometry, cruise_speed: float) -> None:
        self.settings = settings
        self.omni = geometry.drive == "omni_x"
        self.hfov = math.radians(geometry.camera_hfov_deg)
        self.cruise_speed = cruise_speed
        self.last_trace: MixerTrace | None = None

    def tile_scores(self, p: Perception) -> np.ndarray:
        """d = nav - a_f * fam - a_s * lowstd per tile."""
        s = self.settings
        if s.std_low > 0:
            low_std = np.clip((s.std_low - p.std) / s.std_low, 0.0, 1.0)
        else:
            low_std = np.zeros_like(p.std, dtype=float)
        return p.navigability - s.familiarity_weight * p.familiarity - s.std_penalty * low_std

    def trace(self, p: Perception, penalty: np.ndarray | None = None) -> MixerTrace:
        """The mix's intermediate values; ``penalty`` (per column, in [0, 1]) takes that
        share of D_c's margin above a wall's score (nav -1, familiar, no texture) off it."""
        s = self.settings
        w = row_weights(p.rows, s.row_decay)
        score = w @ self.tile_scores(p)
        if penalty is not None:
            score = discount(score, penalty, -1.0 - s.familiarity_weight - s.std_penalty)
        nav = w @ p.navigability
        weights, bearing = column_softmax(score, self.hfov, s.temperature)
        bearings = column_bearings(p.cols, self.hfov)
        free = np.maximum(nav, 0.0)
        left, right = free[bearings > 0].sum(), free[bearings < 0].sum()
        balance = float((left - right) / (left + right)) if left + right > 0 else 0.0
        return MixerTrace(
            column_score=score,
            column_navigability=nav,
            weights=weights,
            bearing=bearing,
            navigability=float(weights @ nav),
            ahead=navigability_ahead(p),
            balance=balance,
        )

    def mix(self, p: Perception, stamp: float, penalty: np.ndarray | None = None) -> MotionCommand:
        """The command for frame ``p``; the limiter still applies the throttle cap afterwards.

        ``penalty`` per column (e.g. the trail's, :mod:`statemachine.trail`) steers away
        from columns without slowing down: speed follows the chosen way's navigability.
        """
        s = self.settings
        t = self.trace(p, penalty)
        self.last_trace = t
        go = speed_share(t.navigability, s.min_navigability)
        if s.ahead_min_navigability is not None:  # the body drives forward, into what is ahead
            go = min(go, speed_share(t.ahead, s.ahead_min_navigability))
        speed = self.cruise_speed * go * max(math.cos(t.bearing), 0.0)
        if self.omni:
            vy = s.centering_gain * t.balance * speed
            yaw_rate = s.yaw_gain * t.bearing
        else:
            vy = 0.0
            column_width = self.hfov / p.cols
            yaw_rate = s.yaw_gain * (t.bearing + s.centering_gain * t.balance * column_width)
        return MotionCommand(vx=speed, vy=vy, yaw_rate=yaw_rate, stamp=stamp, source_stamp=p.stamp)
