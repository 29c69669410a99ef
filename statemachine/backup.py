"""Back-up recovery: after a trap the supervisor kept halting, back away a short distance.

The rover that was stopped by the LiDAR kill-switch stands with the obstacle inside
its halt corridor; a look-around from there shows the camera a wall at arm's length
and the heading chosen from it starts right at the obstacle again. Like Nav2's
``BackUp`` recovery, this drives a fixed distance (odometry) at a low speed against
the direction of the motion that was blocked, then hands over to the recovery
look-around. It uses no LiDAR: the supervisor still judges every command, and returns
behind the centre never block moving away from them, so backing away from the
obstacle that halted the rover is allowed unless something stands behind it. Then
the kill-switch halts the back-up and, as Nav2's ``BackUp`` fails on a collision
ahead, the back-up ends there: resumed after each halt it ran into the same thing
every 0.55 s until its timeout, a burst of kill-switch halts for nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hal.types import MotionCommand
from statemachine.settings import Trap

#: Below this the blocked command did not translate and there is no direction to undo.
MIN_SPEED_M_S = 1e-3


@dataclass(frozen=True)
class BackUpStep:
    command: MotionCommand
    done: bool = False
    reason: str = ""


def away_from(vx: float, vy: float, omni: bool) -> tuple[float, float] | None:
    """Unit body direction opposite the blocked translation ``(vx, vy)``, or ``None``.

    A differential base cannot slide, so it backs straight along its axis, against
    the sign of ``vx``.
    """
    speed = math.hypot(vx, vy)
    if speed < MIN_SPEED_M_S:
        return None
    if not omni:
        if abs(vx) < MIN_SPEED_M_S:
            return None
        return (-math.copysign(1.0, vx), 0.0)
    return (-vx / speed, -vy / speed)


class BackUp:
    """One back-up at a time: ``begin`` it, feed every tick, it reports when it is done."""

    def __init__(self, settings: Trap) -> None:
        self.settings = settings
        self.active = False
        self._direction = (0.0, 0.0)
        self._started = 0.0
        self._from_distance = 0.0
        self._blocked = False
        self.travelled = 0.0

    @property
    def enabled(self) -> bool:
        return self.settings.backup_distance_m > 0

    def begin(self, now: float, distance: float, direction: tuple[float, float]) -> None:
        """Start backing along unit ``direction`` (body frame) from odometry ``distance``."""
        self.active = True
        self._direction = direction
        self._started = now
        self._from_distance = distance
        self._blocked = False
        self.travelled = 0.0

    def cancel(self) -> None:
        self.active = False

    def block(self) -> None:
        """The kill-switch halted the back-up: something stands behind too, so it ends."""
        self._blocked = self.active

    def update(self, now: float, distance: float) -> BackUpStep:
        """The back-up command, or ``done`` once far enough or out of time."""
        s = self.settings
        self.travelled = max(distance - self._from_distance, 0.0)
        elapsed = now - self._started
        if self._blocked:
            self.active = False
            reason = f"back-up halted by the kill-switch at {self.travelled:.2f} m"
            return BackUpStep(MotionCommand(), True, reason)
        if self.travelled >= s.backup_distance_m:
            self.active = False
            return BackUpStep(
                MotionCommand(), True, f"backed up {self.travelled:.2f} m in {elapsed:.1f} s"
            )
        if elapsed >= s.backup_timeout_s:
            self.active = False
            return BackUpStep(
                MotionCommand(),
                True,
                f"back-up timed out after {elapsed:.1f} s at {self.travelled:.2f} m "
                f"(of {s.backup_distance_m} m)",
            )
        ux, uy = self._direction
        speed = s.backup_speed_m_s
        return BackUpStep(MotionCommand(vx=ux * speed, vy=uy * speed))
