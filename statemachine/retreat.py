"""Retreat recovery: when traps keep catching the rover in one spot, drive back out along its trail.

In a pocket of clutter every way the camera sees reads blocked (obstacles within about
a metre all round): the mixer creeps, the trap detector fires, the back-up moves 0.3 m
and the look-around picks another blocked way, trap after trap at the same spot (on
the paper's scene 10 of 22 failed missions spent their last 120 s or more within
1.5 m of where they ended). The way in is the one way the rover knows it fits through:
it drove it. Like Nav2's recoveries this is a behaviour of its own, run from the
trapped state: after ``trap.retreat_after_traps`` traps within ``trap.retreat_radius_m``
of each other it follows its odometry trail backwards (pure pursuit, facing the way it
drives, so the camera looks where the body goes) until it is ``trap.retreat_distance_m``
from where it was trapped, then the recovery look-around starts there. The supervisor
judges every command as always; a kill-switch halt ends the retreat, as it ends a
back-up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hal.types import MotionCommand, wrap_angle
from statemachine.settings import Trap
from statemachine.trail import Trail

LOOKAHEAD_M = 0.3  # pure pursuit: steer for the first trail point this far ahead
ARRIVED_M = 0.15  # the last point counts as reached this close
TURN_FIRST_RAD = math.radians(45)  # farther off than this, turn in place before driving
YAW_GAIN = 2.0  # rad/s per rad of bearing to the pursued point


@dataclass(frozen=True)
class RetreatStep:
    command: MotionCommand
    done: bool = False
    reason: str = ""


class Retreat:
    """Counts where traps happen; when they pin the rover, drives it back along its trail."""

    def __init__(self, settings: Trap, trail: Trail, omni: bool) -> None:
        self.settings = settings
        self.trail = trail
        self.omni = omni
        self.active = False
        self._traps: list[tuple[float, float]] = []
        self._path: list[tuple[float, float]] = []
        self._started = 0.0
        self._blocked = False

    @property
    def enabled(self) -> bool:
        return self.settings.retreat_after_traps > 0

    def forget(self) -> None:
        """A new mission: no traps counted, nothing to retreat along."""
        self._traps.clear()
        self.cancel()

    def cancel(self) -> None:
        self.active = False

    def trapped(self) -> bool:
        """Count a trap where the rover stands; True when the last ``retreat_after_traps``
        traps all lie within ``retreat_radius_m`` of here (and a way back is known)."""
        s, here = self.settings, self.trail.position
        if not self.enabled or here is None:
            return False
        self._traps.append(here)
        recent = self._traps[-s.retreat_after_traps :]
        if len(recent) < s.retreat_after_traps:
            return False
        near = all(math.dist(here, p) <= s.retreat_radius_m for p in recent)
        return near and bool(self.trail.way_back(s.retreat_distance_m, s.retreat_radius_m))

    def begin(self, now: float) -> None:
        """Start along the trail back to ``retreat_distance_m`` from here; traps count anew."""
        s = self.settings
        self._path = self.trail.way_back(s.retreat_distance_m, s.retreat_radius_m)
        self.trail.mark()  # the pocket leads nowhere: the look-arounds after keep out of it
        self._traps.clear()
        self._started = now
        self._blocked = False
        self.active = bool(self._path)

    def block(self) -> None:
        """The kill-switch halted the retreat: it ends there."""
        self._blocked = self.active

    def update(self, now: float, heading: float | None) -> RetreatStep:
        """The command toward the next trail point, or ``done``."""
        s, here = self.settings, self.trail.position
        elapsed = now - self._started
        if self._blocked:
            return self._end(f"retreat halted by the kill-switch after {elapsed:.1f} s")
        if elapsed >= s.retreat_timeout_s:
            return self._end(f"retreat timed out after {elapsed:.1f} s")
        if here is None or heading is None:
            return RetreatStep(MotionCommand())
        while len(self._path) > 1 and math.dist(here, self._path[0]) < LOOKAHEAD_M:
            del self._path[0]
        goal = self._path[0]
        if len(self._path) == 1 and math.dist(here, goal) < ARRIVED_M:
            return self._end(f"retreated along the trail in {elapsed:.1f} s")
        bearing = wrap_angle(math.atan2(goal[1] - here[1], goal[0] - here[0]) - heading)
        yaw_rate = YAW_GAIN * bearing
        if abs(bearing) > TURN_FIRST_RAD:
            return RetreatStep(MotionCommand(yaw_rate=yaw_rate))
        speed = s.retreat_speed_m_s
        if self.omni:  # straight for the point while the camera turns to face it
            return RetreatStep(
                MotionCommand(
                    vx=speed * math.cos(bearing), vy=speed * math.sin(bearing), yaw_rate=yaw_rate
                )
            )
        return RetreatStep(MotionCommand(vx=speed * math.cos(bearing), yaw_rate=yaw_rate))

    def _end(self, reason: str) -> RetreatStep:
        self.active = False
        return RetreatStep(MotionCommand(), True, reason)
