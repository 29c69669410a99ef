"""Data types that cross the hardware boundary.

Every sample carries the time it was taken (``stamp``, seconds on the
:class:`hal.interfaces.Clock` that produced it) so that latency can be
measured end to end and stale data recognised by the consumers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np


class ColorOrder(StrEnum):
    """Channel order of a frame; explicit because OpenCV hands out BGR."""

    RGB = "rgb"
    BGR = "bgr"


@dataclass(frozen=True)
class Frame:
    """One camera image with its capture timestamp."""

    image: np.ndarray  # H x W x 3, uint8
    stamp: float
    color_order: ColorOrder = ColorOrder.RGB
    seq: int = 0

    def __post_init__(self) -> None:
        if self.image.ndim != 3 or self.image.shape[2] != 3:
            raise ValueError(f"Frame.image must be HxWx3, got shape {self.image.shape}")
        if self.image.dtype != np.uint8:
            raise ValueError(f"Frame.image must be uint8, got {self.image.dtype}")

    @property
    def height(self) -> int:
        return int(self.image.shape[0])

    @property
    def width(self) -> int:
        return int(self.image.shape[1])

    def rgb(self) -> np.ndarray:
        """The image in RGB order (a view when already RGB)."""
        return self.image if self.color_order is ColorOrder.RGB else self.image[:, :, ::-1]


@dataclass(frozen=True)
class MotionCommand:
    """Body-frame velocity request: x forward, y left (m/s), yaw rate CCW (rad/s)."""

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    stamp: float = 0.0
    source_stamp: float | None = None  # capture time of the frame that led to it

    def is_zero(self) -> bool:
        return self.vx == 0.0 and self.vy == 0.0 and self.yaw_rate == 0.0

    def speed(self) -> float:
        return math.hypot(self.vx, self.vy)


#: Wheel order used by every four-wheel container in the project.
WHEEL_NAMES: tuple[str, str, str, str] = ("front_left", "front_right", "rear_left", "rear_right")


@dataclass(frozen=True)
class WheelCommand:
    """Per-wheel throttle in [-1, 1], in :data:`WHEEL_NAMES` order.

    Throttle rather than rpm because both ESC protocols (DroneCAN RawCommand,
    VESC duty/rpm) scale from it and the safety cap is defined on it.
    """

    throttle: tuple[float, float, float, float]
    stamp: float = 0.0
    source_stamp: float | None = None

    def __post_init__(self) -> None:
        if len(self.throttle) != 4:
            raise ValueError(f"WheelCommand needs 4 throttles, got {len(self.throttle)}")
        for name, value in zip(WHEEL_NAMES, self.throttle, strict=True):
            if not math.isfinite(value) or abs(value) > 1.0:
                raise ValueError(f"WheelCommand.{name} throttle {value!r} outside [-1, 1]")

    @classmethod
    def stop(cls, stamp: float = 0.0) -> WheelCommand:
        return cls((0.0, 0.0, 0.0, 0.0), stamp=stamp)

    def is_zero(self) -> bool:
        return all(t == 0.0 for t in self.throttle)


@dataclass(frozen=True)
class EscTelemetry:
    """Status of one ESC as reported on the bus."""

    wheel: int  # index into WHEEL_NAMES
    rpm: float  # motor shaft rpm, signed (before the gearbox)
    voltage: float
    current: float
    temperature_c: float
    error_count: int
    stamp: float


def wrap_angle(angle: float) -> float:
    """``angle`` folded into (-pi, pi], the heading convention of :class:`Attitude`."""
    folded = math.remainder(angle, 2.0 * math.pi)
    return math.pi if folded == -math.pi else folded


@dataclass(frozen=True)
class Attitude:
    """Heading from the flight controller; yaw in radians, CCW positive, in (-pi, pi]."""

    roll: float
    pitch: float
    yaw: float
    yaw_rate: float
    stamp: float


@dataclass(frozen=True)
class ImuSample:
    """Raw IMU reading (m/s^2, rad/s) from the flight controller."""

    accel: tuple[float, float, float]
    gyro: tuple[float, float, float]
    stamp: float


@dataclass(frozen=True)
class LaserScan:
    """One LiDAR revolution: angles CCW from the sensor's forward axis (rad), ranges (m).

    A range of ``nan`` means no return; intensities are optional.
    """

    angles: np.ndarray
    ranges: np.ndarray
    stamp: float
    intensities: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.angles.shape != self.ranges.shape:
            raise ValueError(
                f"LaserScan angles {self.angles.shape} and ranges {self.ranges.shape} differ"
            )


@dataclass(frozen=True)
class Pose:
    """Planar pose in the odometry frame and the distance travelled so far."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    distance: float = 0.0
    stamp: float = 0.0
    covariance: tuple[float, ...] = field(default_factory=tuple)
