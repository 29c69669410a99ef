"""Target lock: steer toward the target and approach it until the success rule holds.

The steering and the success and lost rules are :mod:`statemachine.target_lock`; this
mode fires what they decide (``succeed``, ``lose``) and ``trap`` when the approach makes
no progress. It drives only while the perception is fresh.
"""

from __future__ import annotations

from hal.types import MotionCommand
from statemachine.modes.base import Change, Fire, Mode, Tick
from statemachine.target_lock import TargetLockBehaviour
from statemachine.trap import TrapDetector


class TargetLockMode(Mode):
    """Approach on :class:`TargetLockBehaviour` under the trap detector."""

    def __init__(self, lock: TargetLockBehaviour, trap: TrapDetector, fire: Fire) -> None:
        self.lock = lock
        self.trap = trap
        self.fire = fire

    def enter(self, tick: Tick, change: Change) -> None:
        self.lock.begin(tick.now)
        self.trap.reset(tick.now, tick.distance)

    def step(self, tick: Tick) -> MotionCommand:
        now = tick.now
        step = self.lock.update(now, tick.perception, tick.forward_range)
        if step.success:
            self.fire("succeed", now, step.reason)
            return MotionCommand()
        if step.lost:
            self.fire("lose", now, step.reason)
            return MotionCommand()
        verdict = self.trap.update(now, tick.distance, halted=False)
        if verdict is not None:
            self.fire("trap", now, verdict.reason)
            return MotionCommand()
        return step.command if tick.fresh else MotionCommand()
