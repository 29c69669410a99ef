"""What every failsafe sees and says: one observation per control tick, one finding per check.

A failsafe is a small object with one job (ArduPilot-style: each failsafe is
its own unit with its own reason string). It looks at the :class:`Observation`
the supervisor assembled for this tick and returns a :class:`Finding` while its
cause is present, ``None`` when clear. Whether motion may resume when the cause
clears is the check's :class:`ResumeRule`; the supervisor's trip book applies it.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, ClassVar

import numpy as np

from hal.types import Attitude, EscTelemetry, LaserScan, Pose, WheelCommand


class ResumeRule(StrEnum):
    """How a trip ends."""

    AUTO = "auto"  # by itself once the cause has been clear for supervisor.resume_clear_s
    LATCHED = "latched"  # only by an explicit reset, and only when the cause is gone


@dataclass(frozen=True)
class Finding:
    """A check's verdict while its cause is present: a one-line reason and machine details."""

    reason: str
    details: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class BodyMotion:
    """The body velocity a wheel command produces (forward kinematics of its throttles)."""

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0

    @property
    def speed(self) -> float:
        return float(np.hypot(self.vx, self.vy))


@dataclass(frozen=True)
class ScanView:
    """A validated LiDAR scan as body-frame points, computed once per new scan.

    ``problem`` is set when the scan cannot be trusted as a kill-switch input
    (malformed, or too few valid returns); ``points`` then holds what was usable.
    """

    scan: LaserScan
    points: np.ndarray  # N x 2, body frame (x forward, y left), valid returns only
    valid_fraction: float
    problem: str | None = None

    @property
    def nearest(self) -> float | None:
        """Distance of the closest valid return from the rover centre."""
        if self.points.shape[0] == 0:
            return None
        return float(np.min(np.hypot(self.points[:, 0], self.points[:, 1])))

    def range_ahead(self, half_width: float) -> float | None:
        """Distance from the centre to the closest return straight ahead (x > 0) within
        ``half_width`` of the centre line: what the camera is facing, for the target
        success rule. ``None`` when that band holds no return."""
        x, y = self.points[:, 0], self.points[:, 1]
        band = (x > 0.0) & (np.abs(y) <= half_width)
        if not band.any():
            return None
        return float(np.min(x[band]))


@dataclass(frozen=True)
class Observation:
    """Everything the checks may look at in one tick; read once, before any check runs.

    ``errors`` maps a source ("lidar", "fc", "esc", "odometry", "command") to the
    message of a read that raised or returned malformed data this tick. ``period`` is
    the nominal control period, ``interval`` the measured time since the previous tick
    (``None`` for the first).
    """

    now: float
    period: float
    command: WheelCommand | None = None  # capped, about to be sent unless a check trips
    motion: BodyMotion = BodyMotion()
    command_received_at: float | None = None  # None before the first command
    lidar_present: bool = True
    scan: ScanView | None = None
    link_ok: bool | None = None
    attitude: Attitude | None = None
    telemetry: tuple[EscTelemetry | None, ...] | None = None
    pose: Pose | None = None
    errors: Mapping[str, str] = field(default_factory=dict)
    interval: float | None = None

    @property
    def tick_s(self) -> float:
        """How long a command sent now runs before a tick can stop it: the measured interval
        (a late loop is likely late again), never less than the period (a catch-up tick is
        followed by a normal one)."""
        return max(self.period, self.interval or 0.0)


class Failsafe(ABC):
    """One safety check. ``name`` identifies it in events, reasons and ``reset``."""

    name: ClassVar[str]
    rule: ClassVar[ResumeRule] = ResumeRule.AUTO

    @abstractmethod
    def check(self, obs: Observation) -> Finding | None:
        """The finding while the cause is present, ``None`` when clear."""

    def reset(self, obs: Observation | None) -> None:  # noqa: B027 - optional hook
        """Explicit operator reset of a latched trip, before the check is re-evaluated.

        Most checks have nothing to forget; ESC errors re-baseline the counters and
        the e-stop releases its latch.
        """


def all_finite(*values: object) -> bool:
    """True when every value is a real number that is finite (numpy scalars included)."""
    try:
        return all(math.isfinite(float(v)) for v in values)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False
