"""Trapped: settle, back away from what halted the rover, then the recovery look-around.

Stands still for ``trap.settle_s``. When the supervisor halted a drive within the last
``trap.window_s``, it then backs up against the blocked translation
(:mod:`statemachine.backup`) before it fires ``recover`` with the trap heading, which
the look-around steers away from.
"""

from __future__ import annotations

import math

from hal.types import MotionCommand
from statemachine.backup import BackUp, away_from
from statemachine.modes.base import Change, Fire, Mode, Tick
from statemachine.settings import Trap


class TrappedMode(Mode):
    """Settle, the planned back-up if any, then ``recover``."""

    def __init__(self, settings: Trap, backup: BackUp, omni: bool, fire: Fire) -> None:
        self.settings = settings
        self.backup = backup
        self.omni = omni
        self.fire = fire
        self.trap_heading: float | None = None
        self._trapped_at = 0.0
        self._blocked: tuple[float, tuple[float, float]] | None = None  # (when, way out)
        self._backup_way: tuple[float, float] | None = None  # planned for this trap

    def note_blocked(self, now: float, command: MotionCommand) -> None:
        """Remember which way leads back out when the supervisor halts ``command``'s drive."""
        way = away_from(command.vx, command.vy, self.omni)
        if way is not None:
            self._blocked = (now, way)

    def forget(self) -> None:
        """A new mission backs away from nothing the last one ran into."""
        self.trap_heading = None
        self._blocked = self._backup_way = None
        self.backup.cancel()

    def enter(self, tick: Tick, change: Change) -> None:
        self._trapped_at = tick.now
        self.trap_heading = tick.heading
        self.backup.cancel()
        blocked, self._blocked = self._blocked, None
        self._backup_way = None
        if blocked is not None and self.backup.enabled:
            when, way = blocked
            if tick.now - when <= self.settings.window_s:
                self._backup_way = way

    def step(self, tick: Tick) -> MotionCommand:
        now = tick.now
        if now - self._trapped_at < self.settings.settle_s:
            return MotionCommand()
        if self._backup_way is not None:  # settled: start the planned back-up
            self.backup.begin(now, tick.distance, self._backup_way)
            self._backup_way = None
        note = ""
        if self.backup.active:
            step = self.backup.update(now, tick.distance)
            if not step.done:
                return step.command
            note = f"; {step.reason}"
        heading = self.trap_heading
        where = "unknown" if heading is None else f"{math.degrees(heading):.0f} deg"
        self.fire("recover", now, f"recovering from trap at {where}{note}", trap_heading=heading)
        return MotionCommand()
