"""Wall bounce: drive straight, reflect off each wall about its normal.

As RoboSim2D's ``WallBounce``: at a wall the first free step turning left and the first
turning right (1 degree sweeps) are the two tangents; their bisector through the blocked
side is the wall normal, the heading is mirrored about it, and where the mirrored heading
is blocked the nearest free one (alternating sides) is taken. The walk is deterministic:
the initial heading is the option ``heading_deg`` or, by default, ``360 seed / n`` degrees
with ``n = settings.wall_bounce_headings`` (the paper's 180 evenly spread headings).
"""

from __future__ import annotations

import math

import numpy as np

from rover_fw.eval.baselines.common import BaselineSettings, Finished, Walker, run_walk
from rover_fw.eval.grid import EvalGrid
from rover_fw.eval.trial import TrialResult, TrialSpec


def initial_heading(spec: TrialSpec, settings: BaselineSettings) -> float:
    """Radians: the ``heading_deg`` option, else seed k of n evenly spread headings."""
    options = dict(spec.options)
    if "heading_deg" in options:
        return math.radians(float(options["heading_deg"]))
    return 2 * math.pi * (spec.seed % settings.wall_bounce_headings) / settings.wall_bounce_headings


def run(spec: TrialSpec, grid: EvalGrid, settings: BaselineSettings) -> TrialResult:
    heading0 = initial_heading(spec, settings)

    def drive(w: Walker) -> None:
        heading = heading0
        while True:
            w.move_heading(heading, w.run_length(heading))
            heading = bounce(w, heading)

    return run_walk(spec, grid, settings, drive, {"heading_deg": round(math.degrees(heading0), 6)})


def bounce(w: Walker, heading: float) -> float:
    """The heading after hitting the wall ahead (see the module docstring)."""
    ok = w.step_ok(w.fans(heading, +1.0))  # k degrees left; k degrees right is ok[-k]
    if not ok.any():
        raise Finished(False, "stuck: no free heading")
    if ok[0]:  # not against a wall (the run ended on the distance cap): keep going
        return heading
    turn = math.radians(w.settings.turn_deg)
    a = heading + turn * int(np.argmax(ok))  # first free turning left
    b = heading - turn * int(np.argmax(ok[::-1])) - turn  # first free turning right
    normal = 0.5 * (a + b)
    mirrored = 2 * normal + math.pi - heading  # reflect the direction about the wall line
    if w.step_ok(np.array([mirrored]))[0]:
        return mirrored
    k = np.arange(1, len(ok) // 2 + 1)
    order = np.stack([mirrored + turn * k, mirrored - turn * k], axis=1).ravel()
    return float(order[np.flatnonzero(w.step_ok(order))[0]])
