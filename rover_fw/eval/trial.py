"""One trial of one method on one source/target pair: what is asked and what came out.

Every method (the classic baselines and the firmware's missions) takes a
:class:`TrialSpec` and returns a :class:`TrialResult`; a sweep appends each result as
one JSON line, so an interrupted sweep resumes where it stopped and the tables are
rebuilt from the lines alone.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True)
class TrialSpec:
    """A method run once: ``method`` names it (e.g. ``random_walk``, ``bug2_left``,
    ``vl_explore``), ``seed`` makes randomised methods repeatable."""

    method: str
    source: str  # name of the source point (e.g. "C")
    target: str  # name of the target point (e.g. "NW")
    source_xy: tuple[float, float]
    target_xy: tuple[float, float]
    seed: int = 0
    options: tuple[tuple[str, Any], ...] = ()  # method settings, hashable (e.g. heading)

    @property
    def key(self) -> str:
        """Identifies the trial in a results file (resume skips keys already there)."""
        opts = ",".join(f"{k}={v}" for k, v in self.options)
        return f"{self.method}|{self.source}->{self.target}|seed={self.seed}|{opts}"


@dataclass
class TrialResult:
    """Outcome of one trial; ``path_length_m`` is inf for a failure."""

    spec: TrialSpec
    success: bool
    path_length_m: float
    reason: str = ""
    duration_s: float = 0.0  # wall time of the trial
    trajectory: list[tuple[float, float]] = field(default_factory=list)  # map metres
    extra: dict[str, Any] = field(default_factory=dict)  # e.g. report folder, contacts

    def to_json(self) -> str:
        data = asdict(self)
        data["path_length_m"] = self.path_length_m if math.isfinite(self.path_length_m) else None
        data["key"] = self.spec.key
        return json.dumps(data, separators=(",", ":"))

    @classmethod
    def from_json(cls, line: str) -> TrialResult:
        data = json.loads(line)
        data.pop("key", None)
        s = data.pop("spec")
        spec = TrialSpec(
            method=s["method"],
            source=s["source"],
            target=s["target"],
            source_xy=tuple(s["source_xy"]),
            target_xy=tuple(s["target_xy"]),
            seed=s["seed"],
            options=tuple(tuple(o) for o in s["options"]),
        )
        length = data.pop("path_length_m")
        data["trajectory"] = [tuple(p) for p in data["trajectory"]]
        return cls(spec=spec, path_length_m=math.inf if length is None else length, **data)
