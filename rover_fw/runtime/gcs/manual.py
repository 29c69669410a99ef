"""MANUAL_CONTROL -> body velocity, and the firmware-side deadman.

Axes follow the MAVLink convention for a ground vehicle seen from the
driver's seat: x = forward (+1000 full forward), y = right (+1000 full right),
r = yaw clockwise (+1000 full right turn); INT16_MAX marks an axis as unused.
Our :class:`MotionCommand` is y left and yaw CCW, hence the sign changes.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from hal.types import MotionCommand

AXIS_FULL = 1000
AXIS_UNUSED = 32767  # INT16_MAX: "this axis is invalid" in the MAVLink spec


class ManualControlError(ValueError):
    """A MANUAL_CONTROL axis outside [-1000, 1000] (and not the unused marker)."""


@dataclass(frozen=True)
class ManualScale:
    """Full-stick speeds; the supervisor's throttle cap still applies after these."""

    max_speed_m_s: float
    max_yaw_rate_rad_s: float


def _axis(name: str, value: int) -> float:
    if value == AXIS_UNUSED:
        return 0.0
    if not -AXIS_FULL <= value <= AXIS_FULL:
        raise ManualControlError(
            f"MANUAL_CONTROL.{name}={value} outside [-{AXIS_FULL}, {AXIS_FULL}]"
        )
    return value / AXIS_FULL


def motion_from_axes(x: int, y: int, r: int, scale: ManualScale, stamp: float) -> MotionCommand:
    """The body velocity a MANUAL_CONTROL (x, y, r) asks for."""
    fx, fy, fr = _axis("x", x), _axis("y", y), _axis("r", r)
    return MotionCommand(
        vx=fx * scale.max_speed_m_s,
        vy=0.0 - fy * scale.max_speed_m_s,  # 0.0 - x: no negative zero
        yaw_rate=0.0 - fr * scale.max_yaw_rate_rad_s,
        stamp=stamp,
    )


def axes_from_motion(cmd: MotionCommand, scale: ManualScale) -> tuple[int, int, int]:
    """Inverse of :func:`motion_from_axes`, clamped to full stick (used by teleop and tests)."""

    def clamp(v: float) -> int:
        return max(-AXIS_FULL, min(AXIS_FULL, round(v * AXIS_FULL)))

    return (
        clamp(cmd.vx / scale.max_speed_m_s),
        clamp(-cmd.vy / scale.max_speed_m_s),
        clamp(-cmd.yaw_rate / scale.max_yaw_rate_rad_s),
    )


class ManualInput:
    """Newest accepted manual command; older than ``timeout_s`` it reads as zero.

    Thread-safe: the link thread writes, the control loop reads. ``expire``
    reports the moment a command goes stale exactly once, so the link can push
    a zero to the runtime as well as the runtime pulling zeros by itself.
    """

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self._lock = threading.Lock()
        self._command = MotionCommand()
        self._received: float | None = None

    def accept(self, command: MotionCommand, now: float) -> None:
        with self._lock:
            self._command = command
            self._received = now

    def clear(self) -> None:
        """Forget the command (e-stop, leaving manual): reads zero until the next one."""
        with self._lock:
            self._command = MotionCommand()
            self._received = None

    def command(self, now: float) -> MotionCommand:
        """The command to drive with now: zero when none is fresh."""
        with self._lock:
            if self._received is None or now - self._received > self.timeout_s:
                return MotionCommand(stamp=now)
            return self._command

    def expire(self, now: float) -> bool:
        """True once when a non-zero command has just gone stale (it is then forgotten)."""
        with self._lock:
            if self._received is None or now - self._received <= self.timeout_s:
                return False
            stale_nonzero = not self._command.is_zero()
            self._command = MotionCommand()
            self._received = None
            return stale_nonzero
