"""Halted: stand still until the halt clears, then back to the state it interrupted.

Two kinds of halt (docs/decision.md): the supervisor's flag, which clears by itself,
and the operator's ``halt(reason)``, which latches until ``resume()``. A kill-switch
halt that holds a drive (navigate, target lock) feeds the trap detector, so a rover
pinned against an obstacle is trapped; an operator halt never is, nor another hold (an
FC link lost, an ESC silent, a blind LiDAR, starved perception): nothing blocks the way
then, so the time held is not a lack of progress and the trap window starts afresh on
resume.
"""

from __future__ import annotations

from hal.types import MotionCommand
from statemachine.modes.base import OPERATOR, SUPERVISOR, Change, Fire, Mode, Tick
from statemachine.table import DRIVING
from statemachine.trap import TrapDetector


class HaltedMode(Mode):
    """Zero velocity; resumes once no halt holds, or reports a trap while a drive is held."""

    def __init__(self, trap: TrapDetector, fire: Fire) -> None:
        self.trap = trap
        self.fire = fire
        self.interrupted: str | None = None  # the moving state the halt interrupted
        self.operator = False  # an operator halt latched until resume()
        self._had_operator = False  # this halt included an operator halt
        self._had_other = False  # ... or a supervisor hold that was not the kill-switch

    def forget(self) -> None:
        """Drop the halt record: a mission start or a manual takeover begins without one."""
        self.interrupted = None
        self.operator = self._had_operator = self._had_other = False

    def latch(self, by: str) -> None:
        """Note who halted; a second halt while halted only latches an operator halt."""
        if by == OPERATOR:
            self.operator = self._had_operator = True

    def release(self, by: str) -> None:
        """Clear the operator latch on the operator's resume, even if the supervisor still halts."""
        if by == OPERATOR:
            self.operator = False

    def clear(self, supervisor_halt: bool) -> bool:
        """No halt holds any more: the mission may resume."""
        return not (self.operator or supervisor_halt)

    @property
    def holds_drive(self) -> bool:
        """Only the supervisor holds a drive: time spent here is a lack of progress."""
        return self.interrupted in DRIVING and not self.operator

    def enter(self, tick: Tick, change: Change) -> None:
        self.interrupted = change.source
        self.latch(change.by)

    def step(self, tick: Tick) -> MotionCommand:
        if self.clear(tick.halted):
            self.fire("resume", tick.now, "halt cleared", by=SUPERVISOR)
        elif self.holds_drive and not tick.proximity:
            self._had_other = True
        elif self.holds_drive:
            verdict = self.trap.update(tick.now, tick.distance, halted=True)
            if verdict is not None:
                self.fire("trap", tick.now, verdict.reason)
        return MotionCommand()

    def exit(self, tick: Tick, change: Change) -> None:
        """Resume ends the halt; a trap gives up the drive it held.

        Other ways out (fail, manual) keep the record for ``Mission.halted_from`` until
        the next mission start or manual takeover forgets it.
        """
        if change.trigger == "resume":
            if self._had_operator or self._had_other:  # a stop not caused by the way ahead
                self.trap.reset(tick.now, tick.distance)
            self._had_operator = self._had_other = False
            self.interrupted = None
        elif change.trigger == "trap":
            self.interrupted = None
