"""Idle, done and failed: the mission is not running, so the wheels stay still."""

from __future__ import annotations

from hal.types import MotionCommand
from statemachine.modes.base import Mode, Tick


class StoppedMode(Mode):
    """Zero velocity; it waits for a trigger from outside (start, reset, manual)."""

    def step(self, tick: Tick) -> MotionCommand:
        return MotionCommand()
