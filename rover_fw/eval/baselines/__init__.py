"""The classic baselines of the paper, each ``run(spec, grid, settings) -> TrialResult``.

``METHODS`` maps the method name of a :class:`~rover_fw.eval.trial.TrialSpec` to its
function; docs/eval.md describes each and its settings.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from rover_fw.eval.baselines import bug0, bug1, bug2, random_walk, wall_bounce, wave_front
from rover_fw.eval.baselines.common import BaselineSettings
from rover_fw.eval.baselines.wall import LEFT, RIGHT
from rover_fw.eval.grid import EvalGrid
from rover_fw.eval.trial import TrialResult, TrialSpec

Method = Callable[[TrialSpec, EvalGrid, BaselineSettings], TrialResult]

METHODS: dict[str, Method] = {
    "random_walk": random_walk.run,
    "wall_bounce": wall_bounce.run,
    "wave_front": wave_front.run,
    "bug0_left": partial(bug0.run, side=LEFT),
    "bug0_right": partial(bug0.run, side=RIGHT),
    "bug1_left": partial(bug1.run, side=LEFT),
    "bug1_right": partial(bug1.run, side=RIGHT),
    "bug2_left": partial(bug2.run, side=LEFT),
    "bug2_right": partial(bug2.run, side=RIGHT),
}

__all__ = ["METHODS", "BaselineSettings", "Method"]
