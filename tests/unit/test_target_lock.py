"""Target lock: sighting confirmation, steering to the target column, success rule, lost timeout."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import perception

from hal.perception import Perception
from statemachine.angles import ahead_columns
from statemachine.settings import TargetLock
from statemachine.target_lock import TargetLockBehaviour, TargetSighting, target_bearing

HFOV = math.radians(90.0)


def seen(near: list[float], far: list[float] | None = None, stamp: float = 0.0) -> Perception:
    """Target scores per column of the near and far row (far: as near unless given)."""
    return perception(stamp, nav=0.5, target=[near, far if far is not None else near])


NOTHING = [-0.4, -0.4, -0.4]


def behaviour(**settings: float | None) -> TargetLockBehaviour:
    lock = TargetLockBehaviour(TargetLock(**settings), HFOV, approach_speed=0.6)
    lock.begin(0.0)
    return lock


def test_arriving_slows_down_so_success_comes_before_the_kill_switch() -> None:
    far_off = behaviour().update(0.1, seen([-0.4, 0.5, -0.4]), 2.0)
    close = behaviour().update(0.1, seen([-0.4, 0.7, -0.4]), 2.0)  # >= success_threshold
    assert far_off.command.vx == pytest.approx(0.6)
    assert close.command.vx == pytest.approx(0.6 * TargetLock().arrive_speed_fraction)
    assert not close.success  # one frame of success_frames


def test_the_approach_slows_with_what_is_ahead_but_not_for_the_target_itself() -> None:
    """A post straight ahead stops the approach; the bear filling the view does not."""
    post = perception(0.0, nav=[[0.6, -0.9, 0.6], [0.6, 0.6, 0.6]], target=[[-0.4, 0.4, -0.4]] * 2)
    gated = {"ahead_min_navigability": -0.9}
    assert behaviour(**gated).update(0.1, post, 2.0).command.vx == 0.0
    assert behaviour().update(0.1, post, 2.0).command.vx > 0.3  # off by default
    open_way = behaviour(**gated).update(0.1, seen([-0.4, 0.5, -0.4]), 2.0)  # nav 0.5 ahead
    assert open_way.command.vx == pytest.approx(0.6 * (0.5 + 0.9) / (1 + 0.9))
    bear = perception(0.0, nav=[[0.6, -0.9, 0.6], [0.6, 0.6, 0.6]], target=[[-0.4, 0.9, -0.4]] * 2)
    arriving = behaviour(**gated).update(0.1, bear, 2.0).command.vx
    assert arriving == pytest.approx(0.6 * TargetLock().arrive_speed_fraction)


def test_a_blocked_target_column_loses_the_approach() -> None:
    """The bear straight ahead past a kill-switch mark: the approach steers beside it."""
    nav = [[0.6, 0.5, 0.4], [0.6, 0.5, 0.4]]  # a little more room on the left
    frame = perception(0.0, nav=nav, target=[[-0.4, 0.5, -0.4]] * 2)
    straight = behaviour().update(0.1, frame, None)
    around = behaviour().update(0.1, frame, None, blocked=np.array([0.0, 1.0, 0.0]))
    assert abs(straight.command.yaw_rate) < 0.1  # at the bear, nudged left by the room
    assert around.command.yaw_rate > 0.3  # past the mark: toward the left column


def test_sighting_needs_consecutive_frames() -> None:
    s = TargetSighting(threshold=0.2, frames=2)
    assert not s.update(seen([0.3, -0.4, -0.4]))
    assert not s.update(seen(NOTHING))  # the streak breaks
    assert not s.update(seen([0.3, -0.4, -0.4]))
    assert s.update(seen([-0.4, 0.25, -0.4]))
    s.reset()
    assert s.streak == 0


def test_bearing_is_the_score_weighted_column() -> None:
    assert target_bearing(seen([0.5, -0.4, -0.4]), HFOV, 0.1) == pytest.approx(math.radians(30))
    assert target_bearing(seen([-0.4, -0.4, 0.5]), HFOV, 0.1) == pytest.approx(math.radians(-30))
    between = target_bearing(seen([0.5, 0.5, -0.4]), HFOV, 0.1)
    assert between == pytest.approx(math.radians(15))
    assert target_bearing(seen(NOTHING), HFOV, 0.1) is None


@pytest.mark.parametrize(("near", "sign"), [([0.5, -0.4, -0.4], 1), ([-0.4, -0.4, 0.5], -1)])
def test_steers_to_the_target_column(near: list[float], sign: int) -> None:
    step = behaviour().update(0.1, seen(near, far=NOTHING), None)
    assert math.copysign(1, step.command.yaw_rate) == sign
    assert 0 < step.command.vx < 0.6  # slower while the target is off-centre


def test_centred_target_is_approached_straight() -> None:
    step = behaviour().update(0.1, seen([-0.4, 0.25, -0.4]), None)
    assert step.command.yaw_rate == pytest.approx(0.0)
    assert step.command.vx == pytest.approx(0.6)
    assert not step.success and not step.lost


def test_success_after_m_near_row_frames() -> None:
    lock = behaviour(success_threshold=0.3, success_frames=3)
    steps = [lock.update(0.1 * i, seen([-0.4, 0.5, -0.4]), None) for i in range(1, 4)]
    assert [s.success for s in steps] == [False, False, True]
    assert steps[-1].command.is_zero()
    assert "0.50 >= 0.3 for 3 frames" in steps[-1].reason


def test_far_row_sighting_is_not_success_and_a_gap_restarts_the_count() -> None:
    lock = behaviour(success_threshold=0.3, success_frames=2)
    assert not lock.update(0.1, seen(NOTHING, far=[-0.4, 0.6, -0.4]), None).success
    assert not lock.update(0.2, seen(NOTHING, far=[-0.4, 0.6, -0.4]), None).success
    assert not lock.update(0.3, seen([-0.4, 0.5, -0.4]), None).success
    assert not lock.update(0.4, seen([-0.4, 0.2, -0.4]), None).success  # below threshold
    assert not lock.update(0.5, seen([-0.4, 0.5, -0.4]), None).success
    assert lock.update(0.6, seen([-0.4, 0.5, -0.4]), None).success


def test_optional_range_condition() -> None:
    lock = behaviour(success_frames=1, success_range_m=0.8)
    assert not lock.update(0.1, seen([-0.4, 0.8, -0.4]), forward_range=1.5).success
    step = lock.update(0.2, seen([-0.4, 0.8, -0.4]), forward_range=0.7)
    assert step.success and "0.70 m" in step.reason
    no_lidar = behaviour(success_frames=1, success_range_m=0.8)
    assert no_lidar.update(0.1, seen([-0.4, 0.8, -0.4]), forward_range=None).success


def test_the_approach_steers_past_what_blocks_the_target_column() -> None:
    """Bear seen straight ahead past a shelf corner that blocks the centre column."""
    blocked = perception(
        0.0, nav=[[1.0, -0.8, 0.3], [1.0, -0.2, 0.3]], target=[[-0.5, 0.5, -0.5]] * 2
    )
    step = behaviour().update(0.1, blocked, None)
    assert step.command.yaw_rate > 0.5  # turns left, to the free column beside it
    straight = behaviour(avoid_weight=0.0).update(0.1, blocked, None)
    assert straight.command.yaw_rate == pytest.approx(0.0)  # the old rule: into the corner
    clear = perception(0.0, nav=[[1.0, 1.0, 1.0]] * 2, target=[[-0.5, 0.5, -0.5]] * 2)
    assert behaviour().update(0.1, clear, None).command.yaw_rate == pytest.approx(0.0)


def test_a_target_beside_what_stands_ahead_is_not_a_success() -> None:
    """Seen past a shelf corner that is within range: the bear is not what is in front."""
    lock = behaviour(success_frames=1, success_range_m=1.0)
    for side in ([0.9, -0.4, -0.4], [-0.4, -0.4, 0.9]):
        step = lock.update(0.1, seen(side), forward_range=0.9)
        assert not step.success and step.command.yaw_rate != 0.0  # keeps turning to it
    step = lock.update(0.2, seen([-0.4, 0.9, -0.4]), forward_range=0.9)
    assert step.success and "ahead 0.90" in step.reason


def test_with_an_even_column_count_both_middle_columns_are_ahead() -> None:
    assert ahead_columns(2).tolist() == [True, True]
    assert ahead_columns(4).tolist() == [False, True, True, False]
    assert ahead_columns(3).tolist() == [False, True, False]


def test_lost_after_the_timeout_searching_toward_the_last_bearing() -> None:
    lock = behaviour(lost_timeout_s=1.0, search_yaw_rate_rad_s=0.4)
    lock.update(0.1, seen([-0.4, -0.4, 0.5]), None)  # last seen on the right
    step = lock.update(0.5, seen(NOTHING), None)
    assert step.command.vx == 0.0 and step.command.yaw_rate == pytest.approx(-0.4)
    assert not step.lost
    assert not lock.update(1.05, None, None).lost
    lost = lock.update(1.1, None, None)
    assert lost.lost and "1.0 s" in lost.reason and lost.command.is_zero()


def test_no_new_frame_keeps_the_last_command() -> None:
    lock = behaviour()
    first = lock.update(0.1, seen([0.5, -0.4, -0.4]), None)
    assert lock.update(0.15, None, None).command == first.command


def test_hysteresis_is_validated() -> None:
    with pytest.raises(ValueError, match="lost_threshold"):
        TargetLock(detect_threshold=0.1, lost_threshold=0.2)


def test_a_held_off_sighting_confirms_only_frames_after_the_hold() -> None:
    s = TargetSighting(threshold=0.2, frames=2)
    s.hold_off(5.0)
    assert not s.update(seen([0.5, 0.5, 0.5], stamp=4.8))
    assert not s.update(seen([0.5, 0.5, 0.5], stamp=4.9))  # two frames, both too early
    assert not s.update(seen([0.5, 0.5, 0.5], stamp=5.0))
    assert s.update(seen([0.5, 0.5, 0.5], stamp=5.1))
