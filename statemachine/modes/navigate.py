"""Navigate: turn to the heading the look-around chose, then drive on the motion mixer.

The mixer's column scores lose the trail penalty (:mod:`statemachine.trail`), so once
turned the rover does not steer back onto the track it came by: without it, the
mixer followed the most open way, which in an open hall is the way back.

Leaves by ``spot`` (a confirmed sighting) or ``trap`` (no progress). A trap by the
distance rule leaves a trail mark ahead (``trail.stall_marks``), as a kill-switch halt
does: the way the look-around chose led nowhere, and without the mark the next
look-around's deviation reward sends the rover back to the heading the trap before
this one led nowhere either (measured on the paper's scene: a rover that turned between
two such headings, trap after trap, for 170 s without moving 2 cm). Between frames it
holds the last mix, and stops once no valid frame arrived for
``mixer.stale_perception_s``.
"""

from __future__ import annotations

from hal.types import MotionCommand
from statemachine.angles import column_bearings
from statemachine.heading import HeadingHold
from statemachine.mixer import MotionMixer
from statemachine.modes.base import Change, Fire, Mode, Tick
from statemachine.target_lock import TargetSighting
from statemachine.trail import Trail
from statemachine.trap import TrapDetector


class NavigateMode(Mode):
    """Heading hold toward ``heading_goal`` (at most ``turn_timeout_s``), then the mixer."""

    def __init__(
        self,
        mixer: MotionMixer,
        heading_hold: HeadingHold,
        *,
        turn_timeout_s: float,
        sighting: TargetSighting,
        trap: TrapDetector,
        trail: Trail,
        fire: Fire,
    ) -> None:
        self.mixer = mixer
        self.trail = trail
        self.heading_hold = heading_hold
        self.turn_timeout_s = turn_timeout_s
        self.sighting = sighting
        self.trap = trap
        self.fire = fire
        self.heading_goal: float | None = None  # None once turned to it (or never given)
        self._since = 0.0
        self._last_mix = MotionCommand()

    def enter(self, tick: Tick, change: Change) -> None:
        self.heading_goal = change.goal
        self._since = tick.now
        self._last_mix = MotionCommand()
        self.trap.reset(tick.now, tick.distance)
        self.sighting.reset()

    def step(self, tick: Tick) -> MotionCommand:
        now, p = tick.now, tick.perception
        if p is not None and self.sighting.update(p):
            score = float(p.target.max())
            self.fire("spot", now, f"target {score:.2f} seen while navigating")
            return MotionCommand()
        goal, heading = self.heading_goal, tick.heading
        if goal is not None and heading is not None:
            timeout = now - self._since > self.turn_timeout_s
            if not (self.heading_hold.aligned(goal, heading) or timeout):
                return MotionCommand(yaw_rate=self.heading_hold.yaw_rate(goal, heading))
            self.heading_goal = None
            self.trap.reset(now, tick.distance)  # the turn in place was no lack of progress
        verdict = self.trap.update(now, tick.distance, halted=False)
        if verdict is not None:
            if (
                verdict.rule == "distance"
                and heading is not None
                and self.trail.settings.stall_marks
            ):
                self.trail.mark(heading)
            self.fire("trap", now, verdict.reason)
            return MotionCommand()
        if not tick.fresh:
            return MotionCommand()
        if p is not None:
            bearings = column_bearings(p.cols, self.mixer.hfov)
            penalty = None if heading is None else self.trail.penalty(heading + bearings)
            self._last_mix = self.mixer.mix(p, now, penalty)
        return self._last_mix
