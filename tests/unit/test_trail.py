"""The trail: headings back over the rover's own path rank below new ones."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from hal.perception import Perception
from hal.settings import Geometry
from statemachine.angles import column_bearings
from statemachine.look_around import LookAroundScan
from statemachine.mixer import MotionMixer
from statemachine.settings import LookAround, Mixer
from statemachine.settings import Trail as TrailSettings
from statemachine.trail import Trail

EAST, NORTH, WEST, SOUTH = 0.0, math.pi / 2, math.pi, -math.pi / 2


def drive(trail: Trail, points: list[tuple[float, float]], step: float = 0.05) -> None:
    """Feed positions every ``step`` m along the polyline ``points``."""
    for (x0, y0), (x1, y1) in itertools.pairwise(points):
        n = max(1, round(math.hypot(x1 - x0, y1 - y0) / step))
        for k in range(n + 1):
            trail.add(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n)


def test_no_trail_no_penalty() -> None:
    trail = Trail(TrailSettings())
    assert trail.visited(np.array([EAST, WEST])).tolist() == [0.0, 0.0]
    trail.add(0.0, 0.0)
    assert trail.visited(np.array([EAST, WEST])).tolist() == [0.0, 0.0]


def test_the_way_back_is_driven_and_the_ways_on_are_not() -> None:
    trail = Trail(TrailSettings())
    drive(trail, [(-4.0, 0.0), (0.0, 0.0)])  # came from the west
    visited = trail.visited(np.array([EAST, NORTH, WEST, SOUTH]))
    assert visited[2] == 1.0  # every sample of the way back lies on the path
    assert visited[0] == 0.0 and visited[1] == 0.0 and visited[3] == 0.0


def test_a_heading_crossing_an_old_path_is_partly_driven() -> None:
    trail = Trail(TrailSettings())
    drive(trail, [(-1.0, 2.0), (1.0, 2.0), (1.0, 0.0), (0.0, 0.0)])
    share = trail.visited(np.array([NORTH]))[0]
    assert 0.0 < share < 1.0  # the ray north crosses the old east-west leg at y = 2


def test_points_are_spaced_and_the_reset_forgets_them() -> None:
    trail = Trail(TrailSettings(spacing_m=0.5))
    drive(trail, [(0.0, 0.0), (2.0, 0.0)], step=0.01)
    assert len(trail) == 5  # 0, 0.5, 1.0, 1.5, 2.0
    trail.reset()
    assert len(trail) == 0 and trail.position is None


def test_reach_must_cover_one_sample_and_zero_weights_turn_it_off() -> None:
    with pytest.raises(ValueError, match="reach_m"):
        TrailSettings(radius_m=1.0, step_m=0.5, reach_m=1.2)
    off = Trail(TrailSettings(weight=0.0, block_weight=0.0))
    drive(off, [(-4.0, 0.0), (0.0, 0.0)])
    off.block(EAST, 1.0, 0.0)
    assert off.penalty(np.array([EAST, WEST])).tolist() == [0.0, 0.0]


def test_look_around_turns_away_from_the_way_it_came() -> None:
    """The same open, familiar circle all round: only the trail says where is new."""
    trail = Trail(TrailSettings())
    drive(trail, [(-4.0, 0.0), (0.0, 0.0)])
    scan = LookAroundScan(LookAround(), math.radians(90.0), 0.7, 0.2, trail)
    scan.begin(0.0, WEST)
    bins = scan.bins
    scan._sum[:] = 0.4  # every heading equally navigable and familiar
    scan._count[:] = 1
    result = scan.result(10.0, heading=WEST)
    best = result.best
    assert best is not None
    assert abs(math.remainder(best.heading - WEST, 2 * math.pi)) > math.radians(60)
    west_bin = int(bins / 2)
    assert result.penalty[west_bin] == pytest.approx(0.8)  # trail.weight x a ray all on the trail
    floor = -1.0 - LookAround().familiarity_weight  # a wall's score
    assert result.score[west_bin] == pytest.approx(0.4 - 0.8 * (0.4 - floor))


def test_the_way_back_out_of_a_dead_end_stays_the_best() -> None:
    """Walls all round but the way it came: the trail never makes that way worse than a wall."""
    trail = Trail(TrailSettings())
    drive(trail, [(-4.0, 0.0), (0.0, 0.0)])
    scan = LookAroundScan(LookAround(), math.radians(90.0), 0.7, 0.2, trail)
    scan.begin(0.0, EAST)
    centres = (np.arange(scan.bins) + 0.5) * (2 * math.pi / scan.bins)
    back = np.abs(np.angle(np.exp(1j * (centres - WEST)))) < math.radians(30)
    scan._sum[:] = np.where(back, 0.3, -1.5)  # open only to the west, walls elsewhere
    scan._count[:] = 1
    best = scan.result(10.0, heading=EAST).best
    assert best is not None
    assert abs(math.remainder(best.heading - WEST, 2 * math.pi)) < math.radians(30)


def test_navigate_steers_off_its_own_track() -> None:
    """Three equally open columns: the one pointing back along the trail loses the mix."""
    trail = Trail(TrailSettings())
    drive(trail, [(-1.0, 3.0), (-1.0, 0.0), (0.0, 0.0)])  # came down from the north-west
    mixer = MotionMixer(Mixer(), Geometry(), 1.0)
    shape = (2, 3)
    p = Perception(
        np.full(shape, 0.6), np.full(shape, -0.5), np.zeros(shape), np.full(shape, 50.0), 0.0
    )
    heading = math.radians(135.0)  # facing the way it came
    plain = mixer.mix(p, 0.0)
    steered = mixer.mix(p, 0.0, trail.penalty(heading + column_bearings(3, mixer.hfov)))
    assert plain.yaw_rate == 0.0
    assert steered.yaw_rate != 0.0  # turned off the old track
    assert steered.vx > 0.0


def test_a_kill_switch_stop_blocks_that_way_and_only_that_way() -> None:
    trail = Trail(TrailSettings())
    drive(trail, [(-2.0, 0.0), (0.0, 0.0)])
    trail.block(EAST, 0.8, 0.0)  # stopped driving east: a mark 0.6 m east
    assert trail.marks == 1
    headings = np.radians([0.0, 15.0, 45.0, 90.0, -90.0])
    assert trail.blocked(headings).tolist() == [1.0, 1.0, 0.0, 0.0, 0.0]
    penalty = trail.penalty(headings)
    assert penalty[0] == pytest.approx(1.0) and penalty[3] == 0.0
    trail.block(EAST, 0.0, 0.0)  # a turn in place marks nothing
    assert trail.marks == 1
    trail.reset()
    assert trail.marks == 0


def test_a_bear_seen_past_a_kill_switch_mark_is_no_target_candidate() -> None:
    trail = Trail(TrailSettings())
    drive(trail, [(-2.0, 0.0), (0.0, 0.0)])
    trail.block(EAST, 0.5, 0.0)
    scan = LookAroundScan(LookAround(), math.radians(90.0), 0.7, 0.2, trail)
    scan.begin(0.0, EAST)
    scan._sum[:] = 0.2
    scan._count[:] = 1
    scan._target[:] = -0.5
    scan._target[0] = scan._target[-1] = 0.5  # the bear just either side of east
    result = scan.result(10.0, heading=EAST)
    assert not any(c.target for c in result.candidates)
    trail.reset()
    trail.add(0.0, 0.0)
    assert scan.result(10.0, heading=EAST).candidates[0].target


def test_a_bear_along_the_own_track_stays_a_candidate_at_full_trail_weight() -> None:
    """Only kill-switch marks drop a sighting, not the visited share, whatever its weight."""
    trail = Trail(TrailSettings(weight=1.0))
    drive(trail, [(3.0, 0.0), (0.0, 0.0)])  # came from the east
    scan = LookAroundScan(LookAround(), math.radians(90.0), 0.7, 0.2, trail)
    scan.begin(0.0, EAST)
    scan._sum[:] = 0.2
    scan._count[:] = 1
    scan._target[:] = -0.5
    scan._target[0] = scan._target[-1] = 0.5  # the bear east, over the driven track
    result = scan.result(10.0, heading=EAST)
    assert result.penalty[0] == pytest.approx(1.0)
    assert result.candidates[0].target
