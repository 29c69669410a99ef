"""Every method of the evaluation by name, the trials a sweep asks of each, and the one
picklable runner a sweep ships to its workers (process pool or Ray)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

from rover_fw.eval.baselines import METHODS as BASELINES
from rover_fw.eval.baselines import BaselineSettings
from rover_fw.eval.firmware_trial import ABLATIONS, FirmwareSettings, run_firmware_trial
from rover_fw.eval.grid import EvalGrid, Pair, load_grid
from rover_fw.eval.trial import TrialResult, TrialSpec

FIRMWARE_METHODS = tuple(ABLATIONS)
#: one trial per pair: the walk is fixed by the map, the pair and the side
DETERMINISTIC = frozenset(m for m in BASELINES if m.startswith(("bug", "wave_front")))
#: map traversal: R is set by where the failure limit is drawn (the paper reads them at
#: R = 50 % and 80 %)
TRAVERSAL = frozenset({"random_walk", "wall_bounce", "wave_front"})


def method_names() -> list[str]:
    """All methods, baselines first (the tables' column order)."""
    return [*BASELINES, *FIRMWARE_METHODS]


def trial_seeds(method: str, n: int, settings: BaselineSettings) -> list[int]:
    """The seeds of ``n`` trials: 0 alone for a deterministic method; for wall bounce, up to
    ``n`` of its evenly spread start headings (seed k is heading 360 k / wall_bounce_headings)."""
    if method in DETERMINISTIC:
        return [0]
    if method == "wall_bounce":
        headings = settings.wall_bounce_headings
        return sorted({k * headings // n for k in range(n)}) if n < headings else [*range(headings)]
    return list(range(n))


def build_specs(
    methods: list[str],
    pairs: list[Pair],
    *,
    seeds: int,
    baseline_seeds: int,
    settings: BaselineSettings,
) -> list[TrialSpec]:
    """Every (method, pair, seed) trial, method by method, pair by pair: ``seeds`` per
    VL-Explore variant, ``baseline_seeds`` per randomised baseline."""
    return [
        pair.spec(method, seed)
        for method in methods
        for pair in pairs
        for seed in trial_seeds(
            method, seeds if method in FIRMWARE_METHODS else baseline_seeds, settings
        )
    ]


@cache
def _grid(map_path: str, radius_m: float) -> EvalGrid:
    """One grid per worker process (built at its first baseline trial)."""
    return load_grid(map_path, radius_m)


@dataclass(frozen=True)
class TrialRunner:
    """Runs any method's trial; holds only paths and settings, so it pickles small."""

    map_path: str
    radius_m: float
    firmware: FirmwareSettings
    baselines: BaselineSettings = field(default_factory=BaselineSettings)

    def __call__(self, spec: TrialSpec) -> TrialResult:
        if spec.method in ABLATIONS:
            return run_firmware_trial(spec, self.firmware)
        return BASELINES[spec.method](spec, _grid(self.map_path, self.radius_m), self.baselines)
