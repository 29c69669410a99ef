"""Target lock: steer toward the target and approach it until the success rule holds.

The steering and the success and lost rules are :mod:`statemachine.target_lock`; this
mode fires what they decide (``succeed``, ``lose``) and ``trap`` when the approach makes
no progress. It drives only while the perception is fresh. Columns past a spot where
the kill-switch stopped the rover (:mod:`statemachine.trail`) lose their pull.
"""

from __future__ import annotations

from hal.types import MotionCommand
from statemachine.angles import column_bearings
from statemachine.modes.base import Change, Fire, Mode, Tick
from statemachine.target_lock import TargetLockBehaviour
from statemachine.trail import Trail
from statemachine.trap import TrapDetector


class TargetLockMode(Mode):
    """Approach on :class:`TargetLockBehaviour` under the trap detector."""

    def __init__(
        self, lock: TargetLockBehaviour, trap: TrapDetector, trail: Trail, fire: Fire
    ) -> None:
        self.lock = lock
        self.trap = trap
        self.trail = trail
        self.fire = fire

    def enter(self, tick: Tick, change: Change) -> None:
        self.lock.begin(tick.now)
        self.trap.reset(tick.now, tick.distance)

    def step(self, tick: Tick) -> MotionCommand:
        now, p = tick.now, tick.perception
        blocked = None
        if p is not None and tick.heading is not None:
            bearings = tick.heading + column_bearings(p.cols, self.lock.hfov)
            blocked = self.trail.block_penalty(bearings)
        step = self.lock.update(now, p, tick.forward_range, blocked)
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
