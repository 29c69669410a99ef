"""Manual: the operator drives; a command older than the deadman drives nothing."""

from __future__ import annotations

from hal.types import MotionCommand
from statemachine.modes.base import Change, Mode, Tick


class ManualMode(Mode):
    """Returns the operator's newest command while it is at most ``timeout_s`` old, else zero."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self._command: MotionCommand | None = None
        self._at = 0.0

    def command(self, command: MotionCommand, now: float) -> None:
        """The operator's velocity, received at ``now``."""
        self._command = command
        self._at = now

    def enter(self, tick: Tick, change: Change) -> None:
        self._command = None  # a command from an earlier manual session must not drive

    def step(self, tick: Tick) -> MotionCommand:
        if self._command is None or tick.now - self._at > self.timeout_s:
            return MotionCommand()
        return self._command

    def exit(self, tick: Tick, change: Change) -> None:
        self._command = None
