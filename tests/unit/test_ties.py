"""Ties: scores alike within SCORE_TOLERANCE go to the smallest turn, whatever the rounding.

Flat inputs plus noise of 1e-9 stand in for the last-bit differences between
machines (AVX2 vs AVX-512 BLAS kernels): no choice may depend on them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.perception import Perception
from hal.settings import Geometry
from hal.types import Attitude, Pose, wrap_angle
from rover_fw.config.schema import RoverConfig
from statemachine.angles import difference
from statemachine.look_around import LookAroundScan, rank
from statemachine.mission import Mission
from statemachine.mixer import MotionMixer
from statemachine.settings import LookAround, Mixer, TargetLock
from statemachine.table import NAVIGATE
from statemachine.target_lock import TargetLockBehaviour
from statemachine.ties import ANGLE_TOLERANCE, SCORE_TOLERANCE, best, level, nearest, ranked, side

NOISE = 1e-9
HFOV = math.radians(90.0)
BINS = 36
CENTRES = (np.arange(BINS) + 0.5) * (2 * math.pi / BINS)
seeds = st.integers(0, 2**32 - 1)
headings = st.floats(-math.pi, math.pi)


def noisy(value: float, shape: int | tuple[int, ...], seed: int) -> np.ndarray:
    return value + NOISE * np.random.default_rng(seed).uniform(-1.0, 1.0, shape)


def nearest_bin(heading: float) -> float:
    """The bin centre of the smallest turn from ``heading`` (the left one of two alike)."""
    return wrap_angle(float(CENTRES[nearest([difference(c, heading) for c in CENTRES])]))


# ---------------------------------------------------------------- the helper
def test_best_breaks_ties_toward_the_smallest_turn_then_left() -> None:
    assert best([0.5, 0.5 + 1e-9, 0.5], [2.9, -0.4, 0.1]) == 2
    assert best([0.5, 0.5], [-0.3, 0.3]) == 1  # the same turn: left (CCW) first
    assert best([0.5, 0.5 + 1e-4], [0.0, 2.9]) == 1  # a real difference still wins
    assert best([np.nan, np.nan], [0.0, 1.0]) is None
    assert ranked([0.2, np.nan, 0.9, 0.9], [0.0, 0.0, -1.0, 0.5]) == [3, 2, 0]


def test_level_makes_tied_scores_exactly_equal_and_is_continuous() -> None:
    scores = np.array([0.3, 0.3 + 0.5 * SCORE_TOLERANCE, -0.2])
    assert list(level(scores)[:2]) == [0.0, 0.0]
    assert level(scores)[2] == pytest.approx(-0.5 + 0.5 * SCORE_TOLERANCE, abs=1e-15)
    shifted = level(scores + np.array([NOISE, -NOISE, NOISE]))
    assert np.abs(shifted - level(scores)).max() <= 2.01 * NOISE  # 2 NOISE, plus rounding


def test_side_goes_left_when_dead_ahead() -> None:
    assert side(0.0) == side(-0.0) == side(-1e-12) == side(1e-12) == 1.0
    assert side(-0.1) == -1.0 and side(0.1) == 1.0


# ---------------------------------------------------------------- look-around ranking
@settings(max_examples=300, deadline=None)
@given(seed=seeds, heading=headings)
def test_flat_scan_picks_the_bin_nearest_the_heading(seed: int, heading: float) -> None:
    _, _, candidates = rank(
        noisy(0.8, BINS, seed), np.full(BINS, -0.5), LookAround(), None, 0.2, heading=heading
    )
    assert candidates[0].heading == pytest.approx(nearest_bin(heading), abs=1e-12)
    assert abs(difference(candidates[0].heading, heading)) <= math.radians(5.0) + ANGLE_TOLERANCE


@settings(max_examples=200, deadline=None)
@given(seed=seeds, heading=headings)
def test_flat_target_sighting_picks_the_bin_nearest_the_heading(seed: int, heading: float) -> None:
    _, _, candidates = rank(
        noisy(0.8, BINS, seed), noisy(0.5, BINS, seed + 1), LookAround(), None, 0.2, heading=heading
    )
    assert candidates[0].target
    assert candidates[0].heading == pytest.approx(nearest_bin(heading), abs=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_a_partly_seen_flat_scan_keeps_the_heading_it_faces_into(seed: int) -> None:
    raw = noisy(0.4, BINS, seed)
    raw[18:30] = np.nan  # a timed-out turn: unseen bins, filled from neighbours or unknown
    _, _, candidates = rank(raw, np.full(BINS, np.nan), LookAround(), None, 0.2, heading=0.4)
    assert math.degrees(candidates[0].heading) == pytest.approx(25.0)


@pytest.mark.parametrize("seed", range(20))
def test_a_level_stretch_the_rover_does_not_face_gives_its_middle(seed: int) -> None:
    """A sighting smeared over the bins one column covered is one target, at its centre."""
    target = np.full(BINS, -0.5)
    target[6:11] = noisy(0.6, 5, seed)  # 60..110 deg, the rover faces 0
    _, _, candidates = rank(noisy(0.4, BINS, seed), target, LookAround(), None, 0.2, heading=0.0)
    assert candidates[0].target and math.degrees(candidates[0].heading) == pytest.approx(85.0)


@pytest.mark.parametrize("seed", range(20))
def test_a_clearly_better_heading_beats_a_nearer_one(seed: int) -> None:
    raw = noisy(0.5, BINS, seed)
    raw[11:14] += 1e-3  # 1000 x the tolerance, around 120 deg; the rover faces 0
    _, _, candidates = rank(raw, np.full(BINS, -0.5), LookAround(), None, 0.2, heading=0.0)
    assert math.degrees(candidates[0].heading) == pytest.approx(125.0)


@pytest.mark.parametrize("seed", range(10))
def test_a_featureless_scan_ends_on_the_bin_nearest_where_it_stopped(seed: int) -> None:
    """The whole turn: frames of a flat floor with noise; the end heading, not bin 0, decides."""
    scan = LookAroundScan(LookAround(), HFOV, row_decay=0.7, detect_threshold=0.2)
    start = math.radians(-140.0)
    scan.begin(0.0, start)
    rng = np.random.default_rng(seed)
    t, unwrapped = 0.0, start
    while not scan.done(t):
        t += 0.1
        unwrapped += scan.yaw_rate() * 0.1
        scan.observe_heading(t, wrap_angle(unwrapped))
        grid = 0.8 + NOISE * rng.uniform(-1.0, 1.0, (2, 3))
        scan.add_frame(
            Perception(grid, np.full((2, 3), -0.5), np.zeros((2, 3)), np.full((2, 3), 50.0), t)
        )
    result = scan.result(t)
    assert result.complete
    assert result.candidates[0].heading == pytest.approx(nearest_bin(wrap_angle(unwrapped)))


# ---------------------------------------------------------------- mixer
def flat_frame(seed: int, rows: int, cols: int, noise: float = NOISE) -> Perception:
    shape = (rows, cols)
    rng = np.random.default_rng(seed)
    return Perception(
        navigability=0.6 + noise * rng.uniform(-1.0, 1.0, shape),
        target=np.full(shape, -0.5),
        familiarity=0.2 + noise * rng.uniform(-1.0, 1.0, shape),
        std=np.full(shape, 50.0),
        stamp=1.0,
    )


@settings(max_examples=200, deadline=None)
@given(seed=seeds, rows=st.integers(1, 6), cols=st.integers(1, 9), omni=st.booleans())
def test_mixer_drives_straight_on_a_noisy_flat_grid(
    seed: int, rows: int, cols: int, omni: bool
) -> None:
    geometry = Geometry() if omni else Geometry(drive="differential")
    mixer = MotionMixer(Mixer(), geometry, cruise_speed=1.0)
    cmd = mixer.mix(flat_frame(seed, rows, cols), 0.0)
    trace = mixer.last_trace
    assert trace is not None and trace.bearing == 0.0  # tied columns weigh exactly the same
    assert np.all(trace.weights == trace.weights[0])
    assert abs(cmd.yaw_rate) <= 1e-6 and abs(cmd.vy) <= 1e-6
    assert cmd.vx == pytest.approx(0.75, abs=1e-6)  # g = 0.6: (0.6 + 0.6) / 1.6


def test_mixer_exactly_flat_grid_gives_exactly_zero() -> None:
    for geometry in (Geometry(), Geometry(drive="differential")):
        cmd = MotionMixer(Mixer(), geometry, 1.0).mix(flat_frame(0, 2, 5, noise=0.0), 0.0)
        assert cmd.yaw_rate == 0.0 and cmd.vy == 0.0


@pytest.mark.parametrize("seed", range(30))
def test_noise_moves_a_real_mix_by_less_than_a_microradian(seed: int) -> None:
    nav = np.array([[0.8, 0.1, -0.5, 0.3], [0.6, 0.2, -0.1, 0.4]])
    clean = Perception(
        nav, np.full(nav.shape, -0.5), np.zeros(nav.shape), np.full(nav.shape, 50.0), 1.0
    )
    jitter = noisy(0.0, nav.shape, seed)
    shaken = Perception(nav + jitter, clean.target, clean.familiarity, clean.std, 1.0)
    mixer = MotionMixer(Mixer(), Geometry(), cruise_speed=1.0)
    a, b = mixer.mix(clean, 0.0), mixer.mix(shaken, 0.0)
    assert a.yaw_rate > 0.1  # a real preference for the left
    assert abs(a.yaw_rate - b.yaw_rate) <= 1e-6 and abs(a.vy - b.vy) <= 1e-6


# ---------------------------------------------------------------- target lock
@pytest.mark.parametrize("last", [0.0, -0.0, 1e-12, -1e-12])
def test_lost_target_dead_ahead_searches_left_whatever_the_sign_noise(last: float) -> None:
    lock = TargetLockBehaviour(TargetLock(), HFOV, approach_speed=0.5)
    lock.begin(0.0)
    lock.last_bearing = last
    unseen = Perception(
        np.full((2, 3), 0.5), np.full((2, 3), -0.5), np.zeros((2, 3)), np.full((2, 3), 50.0), 0.1
    )
    step = lock.update(0.1, unseen, None)
    assert step.command.yaw_rate == TargetLock().search_yaw_rate_rad_s
    lock.last_bearing = -0.2
    assert lock.update(0.2, unseen, None).command.yaw_rate < 0


# ---------------------------------------------------------------- the mission
@pytest.mark.parametrize("seed", range(5))
def test_mission_on_a_noisy_featureless_floor_keeps_its_heading(seed: int) -> None:
    mission = Mission(RoverConfig())
    rng = np.random.default_rng(seed)
    t = yaw = 0.0
    assert mission.start(now=t)
    for _ in range(200):
        cmd = mission.last_command
        t = round(t + 0.1, 9)
        yaw = wrap_angle(yaw + cmd.yaw_rate * 0.1)
        p = Perception(
            0.8 + NOISE * rng.uniform(-1.0, 1.0, (2, 3)),
            np.full((2, 3), -0.5),
            np.zeros((2, 3)),
            np.full((2, 3), 50.0),
            t,
        )
        mission.step(
            p, Pose(yaw=yaw, stamp=t), Attitude(0.0, 0.0, yaw, cmd.yaw_rate, t), False, now=t
        )
        if mission.state == NAVIGATE:
            break
    result = mission.last_look_around
    assert mission.state == NAVIGATE and result is not None
    assert abs(difference(result.candidates[0].heading, yaw)) <= math.radians(5.0) + ANGLE_TOLERANCE
