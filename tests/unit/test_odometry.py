"""Odometry: accuracy on synthetic paths, heading fusion against slip, the real Mines log."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from hal.kinematics import Drive
from hal.settings import Geometry
from hal.types import Attitude, EscTelemetry
from rover_fw.config.schema import OdometrySettings
from rover_fw.odometry import Odometry

Profile = Callable[[float], tuple[float, float, float]]


def _telemetry(rpm: np.ndarray, stamp: float) -> list[EscTelemetry | None]:
    return [EscTelemetry(i, float(rpm[i]), 12.0, 1.0, 30.0, 0, stamp) for i in range(4)]


def _drive(
    profile: Profile,
    *,
    drive: str = "omni_x",
    seconds: float = 20.0,
    hz: float = 50.0,
    rpm_std: float = 100.0,
    yaw_std: float = 0.01,
    slip: float = 1.0,
    with_fc: bool = True,
    seed: int = 0,
) -> tuple[Odometry, tuple[float, float, float], float]:
    """Run a body-velocity profile; returns the filter, the true final pose and path length."""
    rng = np.random.default_rng(seed)
    geometry = Geometry(drive=drive)  # type: ignore[arg-type]
    kinematics = Drive(geometry)
    odometry = Odometry(geometry, OdometrySettings())
    x = y = yaw = length = 0.0
    dt = 1.0 / hz
    for k in range(int(seconds * hz)):
        vx, vy, wz = profile(k * dt)
        c, s = math.cos(yaw), math.sin(yaw)
        x += (vx * c - vy * s) * dt
        y += (vx * s + vy * c) * dt
        yaw += wz * dt
        length += math.hypot(vx, vy) * dt
        stamp = (k + 1) * dt
        # slip: the wheels report more turning than the body does (omni rollers)
        rim = kinematics.kinematics.to_wheels(vx, vy, wz * slip)
        rpm = kinematics.rim_to_motor_rpm(rim) + rng.normal(0.0, rpm_std, 4)
        odometry.update_wheels(_telemetry(rpm, stamp))
        if with_fc:
            heading = math.remainder(yaw + rng.normal(0.0, yaw_std), 2 * math.pi)
            rate = wz + rng.normal(0.0, 0.01)
            odometry.update_attitude(Attitude(0.0, 0.0, heading, rate, stamp + 0.002))
    return odometry, (x, y, yaw), length


def _error(odometry: Odometry, truth: tuple[float, float, float]) -> float:
    pose = odometry.pose()
    return math.hypot(pose.x - truth[0], pose.y - truth[1])


PATHS: dict[str, tuple[str, Profile]] = {
    "straight": ("omni_x", lambda t: (1.0, 0.0, 0.0)),
    "strafe": ("omni_x", lambda t: (0.0, 0.5, 0.0)),
    "circle": ("omni_x", lambda t: (0.8, 0.0, 0.4)),
    "diagonal spin": ("omni_x", lambda t: (0.4, 0.3, 0.3)),
    "differential circle": ("differential", lambda t: (0.8, 0.0, 0.4)),
}


@pytest.mark.parametrize("name", sorted(PATHS))
def test_synthetic_path_final_error_and_distance(name: str) -> None:
    drive, profile = PATHS[name]
    odometry, truth, length = _drive(profile, drive=drive)
    assert _error(odometry, truth) < 0.01 * length + 0.05
    assert odometry.pose().distance == pytest.approx(length, rel=0.02)
    assert math.remainder(odometry.pose().yaw - truth[2], 2 * math.pi) == pytest.approx(0, abs=0.05)


def test_fc_heading_corrects_wheel_slip() -> None:
    def profile(t: float) -> tuple[float, float, float]:
        return (0.8, 0.0, 0.4)

    fused, truth, length = _drive(profile, slip=1.15)
    wheels_only, _, _ = _drive(profile, slip=1.15, with_fc=False)
    assert _error(fused, truth) < 0.01 * length + 0.05
    assert _error(wheels_only, truth) > 10 * _error(fused, truth)


def test_strafe_is_lateral_on_an_omni_base_and_impossible_on_a_differential_one() -> None:
    def profile(t: float) -> tuple[float, float, float]:
        return (0.0, 0.5, 0.0)

    omni, _, _ = _drive(profile, seconds=4.0)
    assert omni.pose().y == pytest.approx(2.0, abs=0.05)
    assert omni.pose().vy == pytest.approx(0.5, abs=0.05)
    diff, _, _ = _drive(profile, drive="differential", seconds=4.0)
    assert abs(diff.pose().y) < 0.05  # the wheels cannot measure (or make) sideways motion


def test_missing_stale_and_invalid_inputs_are_counted_not_fused() -> None:
    odometry = Odometry(Geometry())
    rpm = np.full(4, 1000.0)
    assert odometry.update_wheels(_telemetry(rpm, 1.0))
    partial = _telemetry(rpm, 1.1)
    partial[2] = None
    assert not odometry.update_wheels(partial)
    assert not odometry.update_wheels(_telemetry(rpm, 1.0))  # same reading again
    assert not odometry.update_wheels(_telemetry(np.array([1.0, math.nan, 1.0, 1.0]), 1.2))
    assert not odometry.update_attitude(Attitude(0, 0, math.nan, 0, 1.3))
    snap = odometry.health.snapshot()
    assert snap["wheels_missing"] == 1
    assert snap["stale_wheels"] == 1
    assert snap["invalid_wheels"] == 1
    assert snap["invalid_attitude"] == 1


def test_a_long_gap_is_not_extrapolated() -> None:
    odometry = Odometry(Geometry(), OdometrySettings(max_dt_s=0.2))
    drive = Drive(Geometry())
    rpm = drive.rim_to_motor_rpm(drive.kinematics.to_wheels(1.0, 0.0, 0.0))
    for k in range(10):
        odometry.update_wheels(_telemetry(rpm, k * 0.02))
    before = odometry.pose().x
    odometry.update_wheels(_telemetry(rpm, 10.0))  # ten seconds of silence
    assert odometry.pose().x - before < 0.25
    assert odometry.health.snapshot()["gaps"] == 1


def test_first_fc_heading_defines_the_yaw_of_the_frame() -> None:
    odometry = Odometry(Geometry())
    odometry.update_attitude(Attitude(0, 0, 2.0, 0.0, 0.5))
    assert odometry.pose().yaw == pytest.approx(2.0)
    odometry.update_attitude(Attitude(0, 0, -3.1, 0.0, 0.6))  # across the +-pi seam
    assert -math.pi < odometry.pose().yaw <= math.pi


# -- real wheel-odometry log ------------------------------------------------------------------
# Paris Mines Tech rover of the CoreSLAM paper (BreezySLAM examples/mines.py): differential
# drive, wheel radius 77 mm, half axle 165 mm, 2000 encoder ticks per wheel turn.
MINES_RADIUS_M = 0.077
MINES_TRACK_M = 0.330
MINES_TICKS_PER_TURN = 2000


def _mines_log(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    stamp = np.array([int(r[0]) for r in rows]) / 1e6
    return stamp, np.array([int(r[2]) for r in rows]), np.array([int(r[3]) for r in rows])


def _dead_reckoning(left: np.ndarray, right: np.ndarray) -> tuple[float, np.ndarray]:
    """The textbook differential odometry, written out independently of the filter."""
    per_tick = 2 * math.pi * MINES_RADIUS_M / MINES_TICKS_PER_TURN
    dl, dr = np.diff(left) * per_tick, np.diff(right) * per_tick
    x = y = yaw = 0.0
    for a, b in zip(dl, dr, strict=True):
        yaw += (b - a) / MINES_TRACK_M
        x += 0.5 * (a + b) * math.cos(yaw)
        y += 0.5 * (a + b) * math.sin(yaw)
    return float(np.abs(0.5 * (dl + dr)).sum()), np.array([x, y, yaw])


def test_mines_log_gives_a_plausible_bounded_path(shared_data: Path) -> None:
    stamp, left, right = _mines_log(shared_data / "lidar" / "breezyslam_mines_urg04lx_exp2.dat")
    geometry = Geometry(
        drive="differential", wheel_radius_m=MINES_RADIUS_M, track_m=MINES_TRACK_M, gear_ratio=1
    )
    odometry = Odometry(geometry, OdometrySettings(wheel_rpm_std=3.0))
    extent = 0.0
    for k in range(1, len(stamp)):
        dt = stamp[k] - stamp[k - 1]
        rpm_l = (left[k] - left[k - 1]) / MINES_TICKS_PER_TURN / dt * 60.0
        rpm_r = (right[k] - right[k - 1]) / MINES_TICKS_PER_TURN / dt * 60.0
        assert odometry.update_wheels(
            _telemetry(np.array([rpm_l, rpm_r, rpm_l, rpm_r]), float(stamp[k]))
        )
        extent = max(extent, math.hypot(odometry.pose().x, odometry.pose().y))
    pose = odometry.pose()
    length, end = _dead_reckoning(left, right)
    duration = stamp[-1] - stamp[0]
    assert 20.0 < pose.distance < 80.0  # a corridor loop of tens of metres in ~63 s
    assert 0.2 < pose.distance / duration < 1.5  # walking pace, m/s
    assert pose.distance == pytest.approx(length, rel=0.03)
    assert math.hypot(pose.x - end[0], pose.y - end[1]) < 0.05 * length
    assert extent < 20.0  # stays within the building
    assert odometry.health.snapshot().get("gaps", 0) == 0
