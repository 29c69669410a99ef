"""Random walk: drive straight until a wall, then leave along a random free heading.

RoboSim2D's ``RandomWalk`` steps 0.1 m at a time, halving the step twice before a wall,
then draws uniform headings until one step is free. Here each straight run is one move
to the wall (cast along the grid), which is the same walk without the per-step loop.
The seed of the spec seeds the generator, so every trial repeats.
"""

from __future__ import annotations

import math

import numpy as np

from rover_fw.eval.baselines.common import BaselineSettings, Finished, Walker, run_walk
from rover_fw.eval.grid import EvalGrid
from rover_fw.eval.trial import TrialResult, TrialSpec

DRAWS = 64  # headings drawn at once when leaving a wall


def run(spec: TrialSpec, grid: EvalGrid, settings: BaselineSettings) -> TrialResult:
    rng = np.random.default_rng(spec.seed)

    def drive(w: Walker) -> None:
        heading = float(rng.uniform(0.0, 2 * math.pi))
        while True:
            w.move_heading(heading, w.run_length(heading))
            heading = leave(w, rng)

    return run_walk(spec, grid, settings, drive)


def leave(w: Walker, rng: np.random.Generator) -> float:
    """A uniform random heading along which one step is free (rejection sampling)."""
    for _ in range(16):
        draws = rng.uniform(0.0, 2 * math.pi, DRAWS)
        ok = np.flatnonzero(w.step_ok(draws))
        if ok.size:
            return float(draws[ok[0]])
    raise Finished(False, "stuck: no free heading")
