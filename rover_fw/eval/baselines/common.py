"""What the trajectory baselines share: their settings, and a walker that drives straight
segments on the evaluation grid, ends the trial at the goal or the distance limit, and turns
the walk into a :class:`TrialResult`.

A trial ends with success when the robot centre first comes within ``goal_radius_m`` of the
target; its path length is the distance driven to that point plus the straight leg on to the
target, as RoboSim2D counts it (its last trajectory point is the target), so lengths compare
with the source-to-target geodesic.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rover_fw.eval.grid import EvalGrid, Point
from rover_fw.eval.trial import TrialResult, TrialSpec


@dataclass(frozen=True)
class BaselineSettings:
    """Knobs of the classic baselines; defaults follow RoboSim2D's batch run (docs/eval.md)."""

    max_travel_m: float = 1000.0  # failure past this distance (paper: randomised methods)
    goal_radius_m: float = 0.5  # RoboSim2D threshold = 2 x robot radius
    step_m: float = 0.1  # wall-following / probe step (RoboSim2D: 4 px at 0.025 m)
    turn_deg: float = 1.0  # heading sweep resolution (RoboSim2D: 1 degree)
    wall_bounce_headings: int = 180  # seed k -> initial heading 360 k / n (paper: 180)
    loop_min_steps: int = 25  # steps before a return is a loop (RoboSim2D: max(10, 10 r / step))
    # wave front
    courant: float = 0.25  # c dt / dx, RoboSim2D's (stable up to 1/sqrt(2); docs/eval.md)
    source_sigma_m: float | None = None  # None: robot radius / 2 (RoboSim2D's wavefront)
    drain_sigma_m: float | None = None  # None: the source's sigma (a target of robot size)
    arrival_threshold: float = 1e-3  # drained mass that marks the first arrival
    vanish_threshold: float = 1e-4  # stop once this much mass is left (paper)
    wave_bin_m: float = 0.1  # arrival distribution histogram bin


class Finished(Exception):  # noqa: N818 - a control-flow signal, not an error
    """Raised by :class:`Walker` (or a method) when the trial is decided."""

    def __init__(self, success: bool, reason: str) -> None:
        super().__init__(reason)
        self.success = success
        self.reason = reason


class Walker:
    """The robot of one trajectory trial: position, heading and the way driven so far."""

    def __init__(self, grid: EvalGrid, spec: TrialSpec, settings: BaselineSettings) -> None:
        self.grid = grid
        self.settings = settings
        self.target: Point = spec.target_xy
        self.pos: Point = spec.source_xy
        grid.require_free(spec.source, spec.source_xy)
        self.heading = math.atan2(self.target[1] - self.pos[1], self.target[0] - self.pos[0])
        self.travel = 0.0
        self.reach_m = math.nan  # distance driven when the goal radius was entered
        self.trajectory: list[Point] = [self.pos]

    # --- sensing ----------------------------------------------------------------------

    def bearing(self) -> float:
        """Heading from the robot to the target."""
        return math.atan2(self.target[1] - self.pos[1], self.target[0] - self.pos[0])

    def fans(self, heading: float, sign: float) -> np.ndarray:
        """The sweep ``heading + sign k turn`` for k = 0 .. one full turn (exclusive)."""
        n = round(360.0 / self.settings.turn_deg)
        return heading + sign * np.radians(self.settings.turn_deg) * np.arange(n)

    def step_ok(self, headings: np.ndarray, step_m: float | None = None) -> np.ndarray:
        """Whether one step (``settings.step_m`` unless given) along each heading is free."""
        return self.probe(headings, step_m)[0]

    def probe(
        self, headings: np.ndarray, step_m: float | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step_ok`, and the obstacle (its id on the grid) each blocked step meets."""
        step = step_m or self.settings.step_m
        run, met = self.grid.cast(self.pos, headings, step)
        return run >= step - 1e-12, met

    def run_length(self, heading: float) -> float:
        """Free straight distance ahead along ``heading`` (capped by the travel left)."""
        h, w = self.grid.shape
        cap = min(self.settings.max_travel_m - self.travel, math.hypot(h, w) * self.grid.resolution)
        return float(self.grid.free_runs(self.pos, np.array([heading]), max(cap, 0.0))[0])

    # --- motion -----------------------------------------------------------------------

    def move(self, b: Point) -> None:
        """Drive straight to ``b`` (the caller checked it is free); raises
        :class:`Finished` at the goal radius or the distance limit."""
        a = self.pos
        d = math.dist(a, b)
        limit = self.settings.max_travel_m
        u = self._goal_entry(a, b, d) if d > 0 else None
        if u is not None and self.travel + u <= limit:
            self._advance(a, b, u, d)
            self.arrive(self.pos)
        if self.travel + d >= limit:  # also a zero move once the limit is used up
            self._advance(a, b, limit - self.travel, d)
            raise Finished(False, f"distance limit {limit:g} m")
        if d > 0:
            self._advance(a, b, d, d)
            self.heading = math.atan2(b[1] - a[1], b[0] - a[0])

    def move_heading(self, heading: float, length: float) -> None:
        """Drive ``length`` along ``heading`` (see :meth:`move`)."""
        x, y = self.pos
        self.move((x + length * math.cos(heading), y + length * math.sin(heading)))

    def _advance(self, a: Point, b: Point, u: float, d: float) -> None:
        f = u / d if d > 0 else 0.0
        self.pos = (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
        self.travel += u
        self.trajectory.append(self.pos)

    def _goal_entry(self, a: Point, b: Point, d: float) -> float | None:
        """Distance along ``a -> b`` where it first enters the goal circle, if it does."""
        g = self.settings.goal_radius_m
        ux, uy = (b[0] - a[0]) / d, (b[1] - a[1]) / d
        fx, fy = a[0] - self.target[0], a[1] - self.target[1]
        along = -(fx * ux + fy * uy)
        miss2 = fx * fx + fy * fy - along * along
        if miss2 > g * g:
            return None
        u = along - math.sqrt(max(g * g - miss2, 0.0))
        return u if 0.0 <= u <= d else None  # the walker starts each move outside

    def arrive(self, at: Point) -> None:
        """End the trial with success at ``at``, adding the straight leg on to the target."""
        leg = math.dist(at, self.target)
        self.reach_m = self.travel
        self.travel += leg
        self.trajectory.append(self.target)
        raise Finished(True, "reached the target")


def run_walk(
    spec: TrialSpec,
    grid: EvalGrid,
    settings: BaselineSettings,
    drive: Callable[[Walker], None],
    extra: dict[str, object] | None = None,
) -> TrialResult:
    """Run ``drive`` (which moves the walker until it raises :class:`Finished`) as a trial."""
    t0 = time.perf_counter()
    walker = Walker(grid, spec, settings)
    try:
        if math.dist(walker.pos, walker.target) <= settings.goal_radius_m:
            walker.arrive(walker.pos)  # started inside the goal radius
        drive(walker)
        raise RuntimeError(f"{spec.method}: the drive returned without a decision")
    except Finished as end:
        info: dict[str, object] = {"travel_m": round(walker.travel, 6), **(extra or {})}
        if end.success:
            info["reach_m"] = round(walker.reach_m, 6)
        return TrialResult(
            spec=spec,
            success=end.success,
            path_length_m=walker.travel if end.success else math.inf,
            reason=end.reason,
            duration_s=time.perf_counter() - t0,
            trajectory=simplify(walker.trajectory),
            extra=info,
        )


def simplify(points: list[Point], tol_m: float = 1e-6) -> list[Point]:
    """Drop the points between collinear steps (a straight run driven in steps) and round
    to the millimetre, so a long walk stays a short JSON line; turns are all kept."""
    if len(points) <= 2:
        return [(round(x, 3), round(y, 3)) for x, y in points]
    p = np.asarray(points)
    a, m, b = p[:-2], p[1:-1], p[2:]
    ab = b - a
    cross = np.abs(ab[:, 0] * (m - a)[:, 1] - ab[:, 1] * (m - a)[:, 0])
    off_line = cross > tol_m * np.maximum(np.hypot(ab[:, 0], ab[:, 1]), 1e-12)
    keep = np.concatenate([[True], off_line, [True]])
    return [(round(float(x), 3), round(float(y), 3)) for x, y in p[keep]]
