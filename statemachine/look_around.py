"""Look-around: a 360 deg turn on the FC heading that ranks the headings worth driving to.

Each frame seen during the turn is binned by the heading each tile column looked
at (the heading at the frame's capture time, interpolated from the FC heading
history, so a frame that arrives late is still placed where it was taken). The
binned scores are smoothed with a circular Gaussian, headings away from the trap
heading earn the deviation reward ``k``, headings back over the rover's own trail
and past the spots where the kill-switch stopped it lose part of their margin
above a wall (the trail penalty, :mod:`statemachine.trail`),
and target sightings rank first: the result is the candidate list C0, C1, ... of the
paper's look-around figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from hal.perception import Perception
from hal.types import wrap_angle
from statemachine.angles import column_bearings, difference, row_weights
from statemachine.settings import LookAround as LookAroundSettings
from statemachine.ties import SCORE_TOLERANCE, nearest, ranked
from statemachine.trail import Trail, discount

FULL_TURN = 2.0 * math.pi
MIN_SUPPORT = 0.1  # least smoothed weight of seen bins for a smoothed value to count


@dataclass(frozen=True)
class Candidate:
    """One heading worth driving to; lower index in the result = higher priority."""

    heading: float  # rad in (-pi, pi], odometry/FC frame
    score: float  # smoothed heading score plus the deviation reward
    target: bool  # ranked first because the target was seen there
    target_score: float  # best target score seen in its bin (nan: bin never seen)


@dataclass(frozen=True)
class LookAroundResult:
    """Everything one look-around saw and decided, for the mission log and the polar plot."""

    started: float
    finished: float
    start_heading: float
    trap_heading: float | None
    bin_centres: np.ndarray  # rad, [0, 2 pi)
    raw: np.ndarray  # mean heading score per bin; nan where no tile looked
    smoothed: np.ndarray  # circular Gaussian of raw (normalised convolution)
    score: np.ndarray  # smoothed + deviation reward - trail penalty
    penalty: np.ndarray  # the trail's penalty per bin (statemachine.trail)
    target: np.ndarray  # best target score per bin; nan where no tile looked
    candidates: tuple[Candidate, ...]
    turned: float  # rad actually turned
    frames: int
    complete: bool  # False when the timeout ended the turn early

    @property
    def best(self) -> Candidate | None:
        return self.candidates[0] if self.candidates else None


def _circular_peaks(values: np.ndarray, turns: np.ndarray, distance: int) -> list[int]:
    """Local maxima of a circular array, best first, none within ``distance`` bins of a better one.

    nan bins are unknown, never maxima. ``turns`` is each bin's turn from the current
    heading. Neighbours within SCORE_TOLERANCE count as level, so rounding noise cannot
    split a plateau into spurious maxima: a plateau is one maximum, at the bin the rover
    faces when it faces into the plateau (equally good headings are no reason to turn;
    a circle level all round is always faced), else at its middle (of two middle bins,
    the smaller turn). Maxima alike within SCORE_TOLERANCE rank by the smaller turn.
    """
    n = len(values)
    facing = nearest(turns)
    known = ~np.isnan(values)
    after = np.roll(values, -1)
    flat = known & ~np.isnan(after) & (np.abs(after - values) <= SCORE_TOLERANCE)  # i ~ i+1
    if flat.all():
        return [facing]
    peaks: list[int] = []
    for start in np.flatnonzero(known & ~np.roll(flat, 1)):
        length = 1
        while flat[(start + length - 1) % n]:
            length += 1
        end = (start + length - 1) % n
        before, beyond = values[(start - 1) % n], values[(end + 1) % n]
        if before >= values[start] or beyond >= values[end]:  # False for nan: unknown is lower
            continue
        if (facing - start) % n < length:
            peaks.append(facing)
        else:
            middle = [(start + (length - 1) // 2) % n, (start + length // 2) % n]
            peaks.append(int(middle[nearest(turns[middle])]))
    kept: list[int] = []
    for k in ranked(values[peaks], turns[peaks]):
        gaps = [abs(peaks[k] - q) for q in kept]
        if all(min(gap, n - gap) >= distance for gap in gaps):
            kept.append(peaks[k])
    return kept


def rank(
    raw: np.ndarray,
    target: np.ndarray,
    settings: LookAroundSettings,
    trap_heading: float | None,
    detect_threshold: float,
    *,
    heading: float = 0.0,
    penalty: np.ndarray | None = None,
    blocked: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, tuple[Candidate, ...]]:
    """Smooth, reward and rank the binned scores; returns (smoothed, score, candidates).

    ``penalty`` (per bin, in [0, 1], the trail's) takes that share of each smoothed
    score's margin above a wall's (navigability -1, familiar) off it. ``blocked`` (per
    bin, the trail's :meth:`~statemachine.trail.Trail.block_penalty`): a target seen
    where it is 1 (past a kill-switch mark at full weight) is no candidate.

    ``heading`` is the rover's heading now: of candidates that score alike (within
    SCORE_TOLERANCE) the smallest turn from it ranks first, so a featureless scan
    keeps the rover going the way it faces whatever the rounding of the machine.
    """
    n = len(raw)
    width = FULL_TURN / n
    centres = (np.arange(n) + 0.5) * width
    turns = np.array([difference(c, heading) for c in centres])
    seen = ~np.isnan(raw)
    sigma = math.radians(settings.sigma_deg) / width
    num = gaussian_filter1d(np.where(seen, raw, 0.0), sigma, mode="wrap")
    den = gaussian_filter1d(seen.astype(float), sigma, mode="wrap")
    smoothed = np.full(n, np.nan)  # stays unknown farther than about 2 sigma from any seen bin
    np.divide(num, den, out=smoothed, where=den >= MIN_SUPPORT)
    reward = np.zeros(n)
    if trap_heading is not None:
        away = np.abs([difference(c, trap_heading) for c in centres])
        reward = settings.deviation_reward * away / math.pi
    if penalty is not None:
        smoothed_less = discount(smoothed, penalty, -1.0 - settings.familiarity_weight)
    else:
        smoothed_less = smoothed
    score = smoothed_less + reward

    separation = math.radians(settings.min_separation_deg)
    distance = round(separation / width)
    chosen: list[Candidate] = []

    def take(index: int, is_target: bool) -> None:
        at = wrap_angle(float(centres[index]))
        if len(chosen) >= settings.max_candidates or np.isnan(score[index]):
            return
        if any(abs(difference(at, c.heading)) < separation for c in chosen):
            return
        chosen.append(Candidate(at, float(score[index]), is_target, float(target[index])))

    sighting = np.nan_to_num(target, nan=-np.inf) >= detect_threshold
    if blocked is not None:  # a bear seen past a kill-switch mark is no way to it
        sighting &= blocked < 1.0
    sighted = np.where(sighting, target, np.nan)
    for values, is_target in ((sighted, True), (score, False)):
        for i in _circular_peaks(values, turns, distance):
            take(i, is_target)
    return smoothed, score, tuple(chosen)


class LookAroundScan:
    """One look-around in progress: the turn command, the binning, and the result at the end."""

    def __init__(
        self,
        settings: LookAroundSettings,
        hfov_rad: float,
        row_decay: float,
        detect_threshold: float,
        trail: Trail | None = None,
    ) -> None:
        self.settings = settings
        self.trail = trail
        self.hfov = hfov_rad
        self.row_decay = row_decay
        self.detect_threshold = detect_threshold
        self.bins = round(360.0 / settings.bin_deg)
        self.begin(0.0, 0.0)

    def begin(self, now: float, heading: float | None, trap_heading: float | None = None) -> None:
        """Start a new turn; ``heading`` None waits for the first FC heading."""
        self.started = now
        self.trap_heading = trap_heading
        self.turned = 0.0
        self.frames = 0
        self.skipped = 0  # frames that came before any heading was known
        self._times: list[float] = []
        self._unwrapped: list[float] = []
        self.start_heading = 0.0 if heading is None else wrap_angle(heading)
        if heading is not None:
            self.observe_heading(now, heading)
        self._sum = np.zeros(self.bins)
        self._count = np.zeros(self.bins)
        self._target = np.full(self.bins, -np.inf)

    def observe_heading(self, stamp: float, heading: float) -> None:
        """Feed the FC heading; the turn is measured on it, not on the commanded rate."""
        if not self._unwrapped:
            self.start_heading = wrap_angle(heading)
            self._times.append(stamp)
            self._unwrapped.append(self.start_heading)
            return
        value = self._unwrapped[-1] + difference(heading, self._unwrapped[-1])
        if stamp > self._times[-1]:
            self._times.append(stamp)
            self._unwrapped.append(value)
        else:  # same or older stamp: update in place so no turn is lost
            self._unwrapped[-1] = value
        self.turned = max(self.turned, abs(value - self._unwrapped[0]))

    def heading_at(self, stamp: float) -> float:
        """FC heading at ``stamp``, interpolated (clamped at the ends of the history)."""
        return wrap_angle(float(np.interp(stamp, self._times, self._unwrapped)))

    def add_frame(self, p: Perception) -> None:
        """Bin one frame: each column's score goes to every bin its field of view covers."""
        w = row_weights(p.rows, self.row_decay)
        value = w @ (p.navigability - self.settings.familiarity_weight * p.familiarity)
        target = p.target.max(axis=0)
        if not self._unwrapped:
            self.skipped += 1
            return
        heading = self.heading_at(p.stamp)
        half = self.hfov / p.cols / 2.0
        width = FULL_TURN / self.bins
        centres = (np.arange(self.bins) + 0.5) * width
        for bearing, v, t in zip(column_bearings(p.cols, self.hfov), value, target, strict=True):
            look = heading + float(bearing)
            offsets = np.abs([difference(c, look) for c in centres])
            covered = offsets <= max(half, width / 2.0)
            self._sum[covered] += v
            self._count[covered] += 1
            self._target[covered] = np.maximum(self._target[covered], t)
        self.frames += 1

    def done(self, now: float) -> bool:
        return self.turned >= FULL_TURN or now - self.started >= self.settings.timeout_s

    def yaw_rate(self) -> float:
        return self.settings.yaw_rate_rad_s if self.turned < FULL_TURN else 0.0

    def result(self, now: float, heading: float | None = None) -> LookAroundResult:
        """Rank what the turn saw; ties go to the smallest turn from ``heading``.

        ``heading`` defaults to the last FC heading the scan observed, i.e. where the
        rover faces at the end of the turn (the start heading before any was seen).
        """
        if heading is None:
            heading = wrap_angle(self._unwrapped[-1]) if self._unwrapped else self.start_heading
        seen = self._count > 0
        raw = np.full(self.bins, np.nan)
        np.divide(self._sum, self._count, out=raw, where=seen)
        target = np.where(seen, self._target, np.nan)
        centres = (np.arange(self.bins) + 0.5) * (FULL_TURN / self.bins)
        penalty = blocked = np.zeros(self.bins)
        if self.trail is not None:
            penalty, blocked = self.trail.penalty(centres), self.trail.block_penalty(centres)
        smoothed, score, candidates = rank(
            raw,
            target,
            self.settings,
            self.trap_heading,
            self.detect_threshold,
            heading=heading,
            penalty=penalty,
            blocked=blocked,
        )
        return LookAroundResult(
            started=self.started,
            finished=now,
            start_heading=self.start_heading,
            trap_heading=self.trap_heading,
            bin_centres=centres,
            raw=raw,
            smoothed=smoothed,
            score=score,
            penalty=penalty,
            target=target,
            candidates=candidates,
            turned=self.turned,
            frames=self.frames,
            complete=self.turned >= FULL_TURN,
        )
