"""Trapped: settle, back away from what halted the rover, then the recovery look-around.

Stands still for ``trap.settle_s``. A trap less than ``trap.retrace_m`` of travel after
the last recovery means the heading that recovery chose led nowhere: the rover stands
in a pocket where every way reads blocked (measured on the paper's scene: a rover
that turned between two such headings, trap after trap, for 170 s without moving
2 cm). An omni rover then retraces: it drives ``retrace_m`` toward where its trail
last was that far away (:meth:`statemachine.trail.Trail.way_back`), the way it came,
so the next look-around starts outside the pocket. Otherwise, when the supervisor
halted a drive within the last ``trap.window_s``, it backs up against the blocked
translation (:mod:`statemachine.backup`). Then it fires ``recover`` with the trap
heading, which the look-around steers away from.
"""

from __future__ import annotations

import math

from hal.types import MotionCommand
from statemachine.backup import BackUp, away_from
from statemachine.modes.base import Change, Fire, Mode, Tick
from statemachine.settings import Trap
from statemachine.trail import Trail


class TrappedMode(Mode):
    """Settle, the planned back-up or retrace if any, then ``recover``."""

    def __init__(
        self, settings: Trap, backup: BackUp, trail: Trail, omni: bool, fire: Fire
    ) -> None:
        self.settings = settings
        self.backup = backup
        self.trail = trail
        self.omni = omni
        self.fire = fire
        self.trap_heading: float | None = None
        self._trapped_at = 0.0
        self._blocked: tuple[float, tuple[float, float]] | None = None  # (when, way out)
        self._backup_way: tuple[float, float] | None = None  # planned for this trap
        self._backup_length: float | None = None  # None: trap.backup_distance_m
        self._recovered_at: float | None = None  # odometry distance at the last recover

    def note_blocked(self, now: float, command: MotionCommand) -> None:
        """Remember which way leads back out when the supervisor halts ``command``'s drive."""
        way = away_from(command.vx, command.vy, self.omni)
        if way is not None:
            self._blocked = (now, way)

    def forget(self) -> None:
        """A new mission backs away from nothing the last one ran into."""
        self.trap_heading = None
        self._blocked = self._backup_way = self._recovered_at = None
        self.backup.cancel()

    def enter(self, tick: Tick, change: Change) -> None:
        self._trapped_at = tick.now
        self.trap_heading = tick.heading
        self.backup.cancel()
        blocked, self._blocked = self._blocked, None
        self._backup_way = self._backup_length = None
        retrace = self._retrace_way(tick)
        if retrace is not None:
            self._backup_way, self._backup_length = retrace, self.settings.retrace_m
        elif blocked is not None and self.backup.enabled:
            when, way = blocked
            if tick.now - when <= self.settings.window_s:
                self._backup_way = way

    def _retrace_way(self, tick: Tick) -> tuple[float, float] | None:
        """Body direction of the way back when this trap came too soon after the last."""
        s = self.settings
        if not self.omni or s.retrace_m <= 0 or tick.heading is None:
            return None
        if self._recovered_at is None or tick.distance - self._recovered_at >= s.retrace_m:
            return None
        back = self.trail.way_back(s.retrace_m)
        if back is None:
            return None
        return (math.cos(back - tick.heading), math.sin(back - tick.heading))

    def step(self, tick: Tick) -> MotionCommand:
        now = tick.now
        if now - self._trapped_at < self.settings.settle_s:
            return MotionCommand()
        if self._backup_way is not None:  # settled: start the planned back-up
            self.backup.begin(now, tick.distance, self._backup_way, self._backup_length)
            self._backup_way = None
        note = ""
        if self.backup.active:
            step = self.backup.update(now, tick.distance)
            if not step.done:
                return step.command
            note = f"; {step.reason}"
        heading = self.trap_heading
        where = "unknown" if heading is None else f"{math.degrees(heading):.0f} deg"
        self._recovered_at = tick.distance
        self.fire("recover", now, f"recovering from trap at {where}{note}", trap_heading=heading)
        return MotionCommand()
