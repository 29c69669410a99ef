"""Bug1: head for the target; at an obstacle go once all the way round it, then back to the
point of the loop closest to the target and leave from there.

The loop closes when the robot is back within two steps of the hit point having turned a
full circuit (:class:`~rover_fw.eval.baselines.wall.HitReturn`; RoboSim2D's ``Bug1`` counts
``settings.loop_min_steps`` steps instead, which never closes round a pillar). Unlike
RoboSim2D, which always retraces the loop backwards, the way to the closest point is the
shorter of the two (Lumelsky & Stepanov's Bug1). Failures: the closest point gives no free
step towards the target (the target is enclosed); the robot hits the obstacle again at a
hit point it already used; or it repeats its own way without passing the hit point (it
slid onto another boundary): loops.
"""

from __future__ import annotations

import math

import numpy as np

from rover_fw.eval.baselines.common import BaselineSettings, Finished, Walker, run_walk
from rover_fw.eval.baselines.wall import (
    LEFT,
    HitReturn,
    VisitMemory,
    first_free,
    follow_step,
    head_for_target,
    obstacle_ahead,
)
from rover_fw.eval.grid import EvalGrid, Point
from rover_fw.eval.trial import TrialResult, TrialSpec


def run(
    spec: TrialSpec, grid: EvalGrid, settings: BaselineSettings, side: float = LEFT
) -> TrialResult:
    def at_obstacle(w: Walker) -> None:
        for p in circumnavigate(w, side):
            w.move(p)
        if not w.step_ok(np.array([w.bearing()]))[0]:
            raise Finished(False, "target unreachable: blocked at the closest point")

    return run_walk(spec, grid, settings, head_for_target(at_obstacle))


def circumnavigate(w: Walker, side: float) -> list[Point]:
    """Go round the obstacle ahead; return the way on to the loop point closest to the
    target (forwards or backwards along the loop, whichever is shorter)."""
    hit, step = w.pos, w.settings.step_m
    loop = [hit]
    memory = VisitMemory(step, w.settings.loop_min_steps)
    wall = obstacle_ahead(w)
    w.move_heading(first_free(w, w.bearing(), side), step)  # the bearing is blocked
    back = HitReturn(hit, w.heading, step)
    while True:
        loop.append(w.pos)
        if memory.add_run(loop[-2], w.pos, w.heading):
            raise Finished(False, "loop: circling without coming back to the hit point")
        w.move_heading(*follow_step(w, side, wall))
        back.moved(w.pos, w.heading)
        if back.near:
            break
    pts = np.asarray(loop)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    q = int(np.argmin(np.hypot(*(pts - np.asarray(w.target)).T)))
    forward = math.dist(w.pos, hit) + arc[q]
    backward = arc[-1] - arc[q] + math.dist(w.pos, loop[-1])
    return loop[: q + 1] if forward <= backward else loop[q:][::-1]
