"""Kinematics: forward and inverse agree, the cap keeps direction, units are right."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal.kinematics import Drive, Kinematics
from hal.settings import Geometry
from hal.types import MotionCommand

speeds = st.floats(-3, 3, allow_nan=False)


@given(speeds, speeds, speeds)
def test_omni_round_trip(vx: float, vy: float, wz: float) -> None:
    kin = Kinematics.omni_x(0.3, 0.3)
    assert kin.to_body(kin.to_wheels(vx, vy, wz)) == pytest.approx((vx, vy, wz), abs=1e-9)


@given(speeds, speeds, speeds)
def test_differential_round_trip_drops_lateral(vx: float, vy: float, wz: float) -> None:
    kin = Kinematics.differential(0.3)
    assert kin.to_body(kin.to_wheels(vx, vy, wz)) == pytest.approx((vx, 0.0, wz), abs=1e-9)


def test_omni_wheel_patterns() -> None:
    kin = Kinematics.omni_x(0.3, 0.3)
    s = 1 / math.sqrt(2)
    assert kin.to_wheels(1, 0, 0) == pytest.approx([s, s, s, s])
    # strafe left: FL and RR run backwards, FR and RL forwards
    assert np.sign(kin.to_wheels(0, 1, 0)).tolist() == [-1, 1, 1, -1]
    # turn CCW: left side backwards, right side forwards
    assert np.sign(kin.to_wheels(0, 0, 1)).tolist() == [-1, 1, -1, 1]


def test_differential_turn_in_place() -> None:
    kin = Kinematics.differential(0.4)
    assert kin.to_wheels(0, 0, 1) == pytest.approx([-0.2, 0.2, -0.2, 0.2])


def test_full_throttle_speed_matches_the_geometry() -> None:
    drive = Drive(Geometry())
    # 30000 rpm / 16 = 1875 wheel rpm on a 5 cm wheel = 9.82 m/s; 20 % of it ~ 2 m/s
    assert drive.max_rim_speed == pytest.approx(1875 / 60 * 2 * math.pi * 0.05)
    assert 0.2 * drive.max_rim_speed == pytest.approx(1.96, abs=0.01)


def test_cap_scales_uniformly_and_keeps_direction() -> None:
    drive = Drive(Geometry())
    cmd = MotionCommand(vx=5.0, vy=2.0, yaw_rate=0.5, stamp=3.0, source_stamp=2.5)
    wheel = drive.wheel_command(cmd, throttle_cap=0.2)
    assert max(abs(t) for t in wheel.throttle) == pytest.approx(0.2)
    raw = drive.kinematics.to_wheels(5.0, 2.0, 0.5)
    assert np.array(wheel.throttle) / 0.2 == pytest.approx(raw / np.max(np.abs(raw)))
    assert (wheel.stamp, wheel.source_stamp) == (3.0, 2.5)


def test_small_command_is_not_scaled() -> None:
    drive = Drive(Geometry())
    wheel = drive.wheel_command(MotionCommand(vx=0.5), throttle_cap=0.2)
    assert wheel.throttle[0] == pytest.approx(0.5 / math.sqrt(2) / drive.max_rim_speed)


def test_motor_rpm_round_trip_to_body() -> None:
    drive = Drive(Geometry())
    rim = drive.kinematics.to_wheels(0.8, -0.3, 0.4)
    rpm = drive.rim_to_motor_rpm(rim)
    assert drive.body_from_motor_rpm(rpm) == pytest.approx((0.8, -0.3, 0.4))
