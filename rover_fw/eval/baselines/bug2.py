"""Bug2: follow the m-line (source -> target); at an obstacle follow its boundary until the
m-line is met again closer to the target than the hit point, then leave along it.

The leave rule is Lumelsky & Stepanov's: the crossing must be nearer the target than the
hit point (by more than a step) and give a free step towards the target. RoboSim2D's
``Bug2`` leaves at any crossing, which can cycle between crossings for ever. Loop
detection: coming back to the hit point after a full circuit
(:class:`~rover_fw.eval.baselines.wall.HitReturn`: within two steps of it and out again,
so that a leave point within two steps of the hit point - an m-line that clips a corner -
is still met; once round, any crossing nearer than the hit point will do) means no such
crossing exists - the target is unreachable - and so do a new hit at an old hit point and
repeating its own way without passing the hit point.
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

LEAVE_MARGIN_M = 1e-3  # a crossing this much nearer than the hit point is not the hit point


def run(
    spec: TrialSpec, grid: EvalGrid, settings: BaselineSettings, side: float = LEFT
) -> TrialResult:
    line = (spec.source_xy, spec.target_xy)
    return run_walk(
        spec, grid, settings, head_for_target(lambda w: follow_to_leave_point(w, side, line))
    )


def follow_to_leave_point(w: Walker, side: float, line: tuple[Point, Point]) -> None:
    """Follow the obstacle from the hit point until a valid m-line leave point."""
    hit, step = w.pos, w.settings.step_m
    to_hit = math.dist(hit, w.target)
    wall = obstacle_ahead(w)
    heading, length = first_free(w, w.bearing(), side), step  # the bearing is blocked
    memory = VisitMemory(step, w.settings.loop_min_steps)
    back = HitReturn(hit, heading, step)
    while True:
        a = w.pos
        b = (a[0] + length * math.cos(heading), a[1] + length * math.sin(heading))
        x = m_line_crossing(a, b, line)
        # nearer the target than the hit point by more than a step; once round, by any
        # margin: an m-line that clips a corner leaves it within a step of the hit point
        margin = LEAVE_MARGIN_M if back.round else step
        if x is not None and math.dist(x, w.target) < to_hit - margin:
            w.move(x)
            if w.step_ok(np.array([w.bearing()]))[0]:
                return
        w.move(b)  # the rest of the step, from the crossing where it did not leave
        back.moved(w.pos, w.heading)
        if back.left:
            raise Finished(False, "target unreachable: back at the hit point")
        if memory.add_run(a, w.pos, w.heading) and not back.near:  # near: its own start
            raise Finished(False, "loop: circling without coming back to the hit point")
        heading, length = follow_step(w, side, wall)


def m_line_crossing(a: Point, b: Point, line: tuple[Point, Point]) -> Point | None:
    """Where the move ``a -> b`` crosses the m-line segment, if it does."""
    (sx, sy), (tx, ty) = line
    dx, dy = tx - sx, ty - sy

    def side_of(p: Point) -> float:
        return dx * (p[1] - sy) - dy * (p[0] - sx)

    fa, fb = side_of(a), side_of(b)
    if fa * fb > 0 or fa == fb:
        return None
    f = fa / (fa - fb)
    x = (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
    along = ((x[0] - sx) * dx + (x[1] - sy) * dy) / (dx * dx + dy * dy)
    return x if 0.0 <= along <= 1.0 else None
