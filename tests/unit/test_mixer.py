"""Motion mixer and limiter: the paper's preferences, 3-DOF vs 2-DOF, and the throttle cap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support import perception

from hal.kinematics import Drive
from hal.perception import Perception
from hal.settings import Geometry
from hal.types import MotionCommand
from statemachine.ablation import fix_familiarity
from statemachine.limiter import CommandLimiter
from statemachine.mixer import MotionMixer
from statemachine.settings import Limits, Mixer

OMNI = Geometry()
DIFF = Geometry(drive="differential")


def grid(
    nav: list[float], fam: list[float] | None = None, std: list[float] | None = None
) -> Perception:
    """A 2x3 frame whose near and far rows carry the same per-column values."""
    return perception(
        1.0, nav=nav, fam=0.0 if fam is None else fam, std=50.0 if std is None else std
    )


def mixer(geometry: Geometry = OMNI, **settings: float) -> MotionMixer:
    return MotionMixer(Mixer(**settings), geometry, cruise_speed=1.0)


def test_uniform_free_floor_drives_straight_ahead() -> None:
    cmd = mixer().mix(grid([0.6, 0.6, 0.6]), stamp=2.0)
    # cruise x (g - n_min) / (1 - n_min), g = 0.6 the chosen way, n_min = -0.6 by default
    assert cmd.vx == pytest.approx(0.75)
    assert cmd.vy == pytest.approx(0.0, abs=1e-12)
    assert cmd.yaw_rate == pytest.approx(0.0, abs=1e-12)
    assert cmd.stamp == 2.0 and cmd.source_stamp == 1.0


def test_steers_toward_the_navigable_side() -> None:
    left = mixer().mix(grid([0.8, 0.1, -0.5]), 0.0)
    right = mixer().mix(grid([-0.5, 0.1, 0.8]), 0.0)
    assert left.yaw_rate > 0.1 and right.yaw_rate < -0.1  # CCW is left
    assert left.yaw_rate == pytest.approx(-right.yaw_rate)


def test_prefers_the_less_familiar_tile() -> None:
    cmd = mixer().mix(grid([0.6, 0.6, 0.6], fam=[0.9, 0.5, 0.0]), 0.0)
    assert cmd.yaw_rate < -0.1  # right is unexplored
    off = mixer(familiarity_weight=0.0).mix(grid([0.6, 0.6, 0.6], fam=[0.9, 0.5, 0.0]), 0.0)
    assert off.yaw_rate == pytest.approx(0.0, abs=1e-12)


def test_fixed_familiarity_ablation_removes_the_preference() -> None:
    p = fix_familiarity(grid([0.6, 0.6, 0.6], fam=[0.9, 0.5, 0.0]), 0.5)
    assert np.all(p.familiarity == 0.5)
    assert mixer().mix(p, 0.0).yaw_rate == pytest.approx(0.0, abs=1e-12)
    assert fix_familiarity(p, None) is p


def test_avoids_feature_poor_tiles() -> None:
    # a blank wall close to the camera can score navigable: low std flags it
    cmd = mixer().mix(grid([0.9, 0.3, 0.5], std=[2.0, 50.0, 50.0]), 0.0)
    assert cmd.yaw_rate < 0
    trusting = mixer(std_penalty=0.0).mix(grid([0.9, 0.3, 0.5], std=[2.0, 50.0, 50.0]), 0.0)
    assert trusting.yaw_rate > 0


def test_keeps_to_the_middle_of_free_space_on_omni() -> None:
    m = mixer()
    balanced = m.mix(grid([0.5, 0.9, 0.5]), 0.0)
    assert balanced.vy == pytest.approx(0.0, abs=1e-12)
    # free space opens on the left: slide left, toward the middle of it
    cmd = m.mix(grid([0.7, 0.9, 0.1]), 0.0)
    assert m.last_trace is not None and m.last_trace.balance > 0
    assert cmd.vy > 0


def test_differential_is_two_dof_and_centres_by_turning() -> None:
    omni, diff = mixer(), mixer(DIFF)
    p = grid([0.7, 0.9, 0.1])
    assert diff.mix(p, 0.0).vy == 0.0
    assert diff.mix(p, 0.0).yaw_rate > omni.mix(p, 0.0).yaw_rate > 0
    assert diff.mix(p, 0.0).vx == pytest.approx(omni.mix(p, 0.0).vx)


def test_dead_end_stops_forward_motion() -> None:
    cmd = mixer().mix(grid([-0.7, -0.6, -0.8]), 0.0)
    assert cmd.vx == 0.0 and cmd.vy == 0.0


def test_min_navigability_sets_where_speed_reaches_zero() -> None:
    assert mixer(min_navigability=0.5).mix(grid([0.4] * 3), 0.0).vx == 0.0
    assert mixer(min_navigability=0.5).mix(grid([0.75] * 3), 0.0).vx == pytest.approx(0.5)


def test_blocked_ahead_stops_forward_motion_while_turning_to_the_free_way() -> None:
    # near row: post straight ahead, far row open beyond it; the right column free
    nav = np.array([[-0.3, -0.9, 0.9], [0.9, 0.9, 0.9]])
    p = Perception(nav, np.zeros((2, 3)), np.zeros((2, 3)), np.full((2, 3), 50.0), 0.0)
    off = mixer().mix(p, 0.0)  # off by default
    assert off.vx > 0.3  # the chosen way's navigability alone drives on into the post
    gated = mixer(ahead_min_navigability=-0.8)
    cmd = gated.mix(p, 0.0)
    assert cmd.vx == 0.0 and cmd.vy == 0.0
    assert cmd.yaw_rate == pytest.approx(off.yaw_rate) and cmd.yaw_rate < -0.1
    assert gated.last_trace is not None and gated.last_trace.ahead == pytest.approx(-0.9)
    # clear ahead, the gate gives way to the chosen way's rule
    assert gated.mix(grid([0.6, 0.6, 0.6]), 0.0).vx == pytest.approx(0.75)


def test_blocked_ahead_on_an_even_grid_takes_the_worse_middle_column() -> None:
    nav = np.array([[0.9, 0.9, -0.9, 0.9]])
    p = Perception(nav, np.zeros((1, 4)), np.zeros((1, 4)), np.full((1, 4), 50.0), 0.0)
    assert mixer(ahead_min_navigability=-0.8).mix(p, 0.0).vx == 0.0


def test_near_row_counts_more_than_far_row() -> None:
    nav = np.array([[0.8, 0.0, -0.8], [-0.8, 0.0, 0.8]])  # near row free left, far row free right
    p = Perception(nav, np.zeros((2, 3)), np.zeros((2, 3)), np.full((2, 3), 50.0), 0.0)
    assert mixer().mix(p, 0.0).yaw_rate > 0


def test_any_grid_size() -> None:
    nav = np.array([[0.1, 0.2, 0.3, 0.9, 0.4]])
    p = Perception(nav, np.zeros((1, 5)), np.zeros((1, 5)), np.full((1, 5), 50.0), 0.0)
    assert mixer().mix(p, 0.0).yaw_rate < 0  # column 3 of 5 is right of centre


# ---------------------------------------------------------------- limiter: the cap
def limiter(geometry: Geometry = OMNI, cap: float = 0.2) -> CommandLimiter:
    return CommandLimiter(Drive(geometry), Limits(throttle_cap=cap))


def test_capped_speed_uses_the_drive_rim_speed() -> None:
    lim = limiter()
    assert lim.capped_rim_speed == pytest.approx(0.2 * Drive(OMNI).max_rim_speed)
    assert 1.9 < lim.capped_rim_speed < 2.0  # the paper's "20% = about 2 m/s"


vel = st.floats(-20, 20, allow_nan=False)


@given(vel, vel, vel, st.sampled_from([OMNI, DIFF]), st.floats(0.05, 1.0))
def test_limited_command_never_exceeds_the_cap(
    vx: float, vy: float, wz: float, geometry: Geometry, cap: float
) -> None:
    lim = limiter(geometry, cap)
    out = lim.limit(MotionCommand(vx, vy, wz))
    assert lim.peak_throttle(out) <= cap + 1e-9
    assert abs(out.yaw_rate) <= Limits().max_yaw_rate_rad_s + 1e-9
    wheels = Drive(geometry).wheel_command(out, cap)  # the runtime's path agrees
    assert max(abs(t) for t in wheels.throttle) <= cap + 1e-9


def test_scaling_keeps_the_direction() -> None:
    out = limiter().limit(MotionCommand(10.0, 5.0, 0.0))
    assert out.vy / out.vx == pytest.approx(0.5)
    assert limiter().peak_throttle(out) == pytest.approx(0.2)


def test_small_command_passes_unchanged() -> None:
    cmd = MotionCommand(0.3, -0.1, 0.2, stamp=4.0, source_stamp=3.5)
    assert limiter().limit(cmd) == cmd


def test_differential_drops_lateral_and_non_finite_is_zero() -> None:
    assert limiter(DIFF).limit(MotionCommand(0.2, 0.5, 0.0)).vy == 0.0
    assert limiter().limit(MotionCommand(math.nan, 0.0, 0.0)).is_zero()
    assert limiter().limit(MotionCommand(0.0, 0.0, math.inf)).is_zero()
