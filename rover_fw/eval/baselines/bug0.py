"""Bug0: head for the target; when blocked, slide along the obstacle until the target
direction is free again.

Memoryless, as RoboSim2D's ``Bug0``: each step goes at the target if one step that way is
free, else along the first free heading swept from the target bearing towards ``side``. Its
move depends on the position alone, so coming back to a place passed before (heading the
same way, more than ``settings.loop_min_steps`` steps ago) repeats the way for ever: that
is the loop detection, and a failure.
"""

from __future__ import annotations

from rover_fw.eval.baselines.common import BaselineSettings, Finished, Walker, run_walk
from rover_fw.eval.baselines.wall import LEFT, VisitMemory, cast_to_target, first_free
from rover_fw.eval.grid import EvalGrid
from rover_fw.eval.trial import TrialResult, TrialSpec


def run(
    spec: TrialSpec, grid: EvalGrid, settings: BaselineSettings, side: float = LEFT
) -> TrialResult:
    memory = VisitMemory(settings.step_m, settings.loop_min_steps)

    def drive(w: Walker) -> None:
        while True:
            start = w.pos
            if not cast_to_target(w):
                w.move_heading(first_free(w, w.bearing(), side), settings.step_m)
            if memory.add_run(start, w.pos, w.heading):
                raise Finished(False, "loop: back on its own track")

    return run_walk(spec, grid, settings, drive)
