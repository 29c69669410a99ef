"""Look-around: turn in place on the FC heading, then hand navigate the best heading (C0).

The scan itself (binning, smoothing, ranking) is :mod:`statemachine.look_around`;
this mode feeds it, watches for the target on the way round and fires the trigger
that ends the turn: ``spot``, ``scan_done`` toward C0, or ``fail`` when no frame came.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from hal.types import MotionCommand
from statemachine.look_around import LookAroundResult, LookAroundScan
from statemachine.modes.base import Change, Fire, Mode, Tick
from statemachine.target_lock import TargetSighting


class LookAroundMode(Mode):
    """Turns at ``look_around.yaw_rate_rad_s`` and publishes every result it decides on."""

    def __init__(
        self,
        scan: LookAroundScan,
        sighting: TargetSighting,
        publish: Callable[[LookAroundResult], None],
        fire: Fire,
    ) -> None:
        self.scan = scan
        self.sighting = sighting
        self.publish = publish
        self.fire = fire

    def enter(self, tick: Tick, change: Change) -> None:
        self.scan.begin(tick.now, tick.heading, change.trap_heading)
        self.sighting.reset()

    def step(self, tick: Tick) -> MotionCommand:
        now, p = tick.now, tick.perception
        if tick.heading is not None:
            self.scan.observe_heading(tick.heading_stamp, tick.heading)
        if p is not None:
            self.scan.add_frame(p)
            if self.sighting.update(p):
                self.publish(self.scan.result(now))
                score = float(p.target.max())
                self.fire("spot", now, f"target {score:.2f} seen during look-around")
                return MotionCommand()
        if self.scan.done(now):
            result = self.scan.result(now)
            self.publish(result)
            best = result.best
            if best is None:
                self.fire("fail", now, "look-around saw no usable frame")
            else:
                reason = f"C0 heading {math.degrees(best.heading):.0f} deg, score {best.score:.2f}"
                if not result.complete:
                    reason += f" (timed out after {math.degrees(result.turned):.0f} deg)"
                self.fire("scan_done", now, reason, goal=best.heading)
            return MotionCommand()
        return MotionCommand(yaw_rate=self.scan.yaw_rate())
