"""Each failsafe on its own: the observation in, the finding (or none) out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hal.interfaces import DeviceHealth
from hal.types import Attitude, EscTelemetry, LaserScan, Pose, WheelCommand
from rover_fw.runtime.failsafes import (
    BodyMotion,
    CommandWatchdog,
    CorridorGeometry,
    DistanceLimit,
    EscErrors,
    EscTelemetryLoss,
    EStop,
    FcLink,
    LidarHealth,
    LidarProximity,
    Observation,
    OdometryHealth,
    ScanViewer,
    TickTiming,
    corridor_hits,
)

GEOMETRY = CorridorGeometry(radius=0.27, halt_distance=0.35, brake_decel=2.0)
MOVING = WheelCommand((0.1, 0.1, 0.1, 0.1))


def _viewer(health: DeviceHealth | None = None, min_fraction: float = 0.05) -> ScanViewer:
    return ScanViewer(health or DeviceHealth(), 0.0, 0.05, 12.0, min_fraction)


def _points(*xy: tuple[float, float]) -> LaserScan:
    """A full 360-beam scan far away (5 m) with the given extra returns (x, y)."""
    angles = list(np.linspace(-math.pi, math.pi, 360, endpoint=False))
    ranges = [5.0] * 360
    for x, y in xy:
        angles.append(math.atan2(y, x))
        ranges.append(math.hypot(x, y))
    return LaserScan(np.array(angles), np.array(ranges), stamp=10.0)


def _obs(
    scan: LaserScan | None, motion: BodyMotion, now: float = 10.0, **kw: object
) -> Observation:
    view = _viewer().view(scan) if scan is not None else None
    return Observation(now=now, period=0.02, command=MOVING, motion=motion, scan=view, **kw)  # type: ignore[arg-type]


# -- corridor geometry -----------------------------------------------------------------
def test_return_straight_ahead_within_reach_halts_forward_motion() -> None:
    check = LidarProximity(GEOMETRY)
    finding = check.check(_obs(_points((0.5, 0.0)), BodyMotion(vx=0.3)))
    assert finding is not None
    assert "ahead of the footprint" in finding.reason
    assert finding.details["along_m"] == pytest.approx(0.5)


def test_same_return_does_not_halt_motion_in_another_direction() -> None:
    check = LidarProximity(GEOMETRY)
    scan = _points((0.5, 0.0))
    assert check.check(_obs(scan, BodyMotion(vx=-0.3))) is None  # backing away
    assert check.check(_obs(scan, BodyMotion(vy=0.3))) is None  # strafing left
    assert check.check(_obs(scan, BodyMotion(vx=0.0, vy=-0.3))) is None


def test_strafing_checks_the_lateral_corridor() -> None:
    check = LidarProximity(GEOMETRY)
    scan = _points((0.0, 0.45))
    assert check.check(_obs(scan, BodyMotion(vy=0.3))) is not None
    assert check.check(_obs(scan, BodyMotion(vx=0.3))) is None


def test_corridor_width_is_radius_plus_margin_each_side() -> None:
    inside = np.array([[0.5, 0.26], [0.5, -0.26]])
    outside = np.array([[0.5, 0.28], [0.5, -0.28]])
    m = BodyMotion(vx=0.2)
    assert corridor_hits(inside, m, GEOMETRY, 0.35) is not None
    assert corridor_hits(outside, m, GEOMETRY, 0.35) is None


def test_reach_grows_with_speed_by_the_braking_distance() -> None:
    # a return 0.9 m ahead: clear of the footprint by 0.63 m
    scan = _points((0.9, 0.0))
    check = LidarProximity(GEOMETRY)
    assert check.check(_obs(scan, BodyMotion(vx=0.2))) is None  # reach 0.36 m
    assert check.check(_obs(scan, BodyMotion(vx=1.0))) is None  # reach 0.62 m: 0.01 m short
    assert check.check(_obs(scan, BodyMotion(vx=1.2))) is not None  # reach 0.73 m
    assert GEOMETRY.reach(1.0, 0.0) == pytest.approx(0.35 + 0.25)


def test_reach_takes_the_measured_tick_interval_never_less_than_the_period() -> None:
    scan = _points((0.9, 0.0))  # 0.63 m clear of the footprint; at 1 m/s the reach is 0.62 m
    check = LidarProximity(GEOMETRY)
    assert check.check(_obs(scan, BodyMotion(vx=1.0))) is None  # first tick: the period
    late = check.check(_obs(scan, BodyMotion(vx=1.0), interval=0.05))
    assert late is not None and late.details["reach_m"] == pytest.approx(0.35 + 0.05 + 0.25)
    assert check.check(_obs(scan, BodyMotion(vx=1.0), interval=0.001)) is None  # catch-up tick


def test_a_tick_more_than_two_periods_late_holds() -> None:
    timing = TickTiming()
    assert timing.check(Observation(now=5.0, period=0.02)) is None  # the first tick
    assert timing.check(Observation(now=5.0, period=0.02, interval=0.058)) is None  # 38 ms
    late = timing.check(Observation(now=5.0, period=0.02, interval=0.062))
    assert late is not None and late.reason == "supervisor tick 42 ms late (limit 40 ms)"


def test_measured_speed_counts_for_braking_even_when_the_command_is_slow() -> None:
    scan = _points((0.9, 0.0))
    check = LidarProximity(GEOMETRY)
    fast = Pose(vx=1.2, stamp=10.0)
    assert check.check(_obs(scan, BodyMotion(vx=0.1), pose=fast)) is not None


def test_rotation_in_place_halts_only_for_returns_inside_the_footprint() -> None:
    check = LidarProximity(GEOMETRY)
    turn = BodyMotion(yaw_rate=0.8)
    assert check.check(_obs(_points((0.4, 0.0)), turn)) is None
    finding = check.check(_obs(_points((0.2, 0.1)), turn))
    assert finding is not None and "while rotating" in finding.reason


def test_zero_motion_or_no_command_never_halts() -> None:
    check = LidarProximity(GEOMETRY)
    scan = _points((0.1, 0.0))
    assert check.check(_obs(scan, BodyMotion())) is None
    view = _viewer().view(scan)
    assert check.check(Observation(now=10.0, period=0.02, scan=view)) is None


def test_returns_behind_the_centre_do_not_block_moving_away() -> None:
    check = LidarProximity(GEOMETRY)
    assert check.check(_obs(_points((-0.1, 0.0)), BodyMotion(vx=0.3))) is None


def test_mount_yaw_rotates_returns_into_the_body_frame() -> None:
    # sensor mounted facing left: a return at sensor angle -90 deg is straight ahead
    viewer = ScanViewer(DeviceHealth(), math.pi / 2, 0.05, 12.0, 0.0)
    scan = LaserScan(np.array([-math.pi / 2]), np.array([0.5]), stamp=10.0)
    view = viewer.view(scan)
    assert view.points[0] == pytest.approx([0.5, 0.0], abs=1e-9)


def test_returns_outside_min_and_max_range_are_ignored() -> None:
    viewer = _viewer(min_fraction=0.0)
    scan = LaserScan(np.array([0.0, 0.1, 0.2]), np.array([0.01, 13.0, 1.0]), stamp=0.0)
    assert viewer.view(scan).points.shape == (1, 2)


# -- scan health -------------------------------------------------------------------------
def test_missing_stale_and_future_scans_hold() -> None:
    check = LidarHealth(timeout_s=0.5)
    assert "no LiDAR scan" in check.check(Observation(now=1.0, period=0.02)).reason  # type: ignore[union-attr]
    scan = _points()
    assert check.check(_obs(scan, BodyMotion(), now=10.2)) is None
    stale = check.check(_obs(scan, BodyMotion(), now=10.6))
    assert stale is not None and "old" in stale.reason
    assert check.check(_obs(scan, BodyMotion(), now=9.0)) is not None  # from the future


def test_nan_ranges_are_no_returns_but_an_all_nan_scan_is_blind() -> None:
    health = DeviceHealth()
    viewer = _viewer(health)
    ranges = np.full(360, 2.0)
    ranges[::3] = np.nan
    some = viewer.view(LaserScan(np.linspace(0, 6.2, 360), ranges, stamp=0.0))
    assert some.problem is None and some.points.shape == (240, 2)
    blind = viewer.view(LaserScan(np.linspace(0, 6.2, 360), np.full(360, np.nan), stamp=0.0))
    assert blind.problem is not None and "blind" in blind.problem
    counts = health.snapshot()
    assert counts["scan_blind"] == 1
    assert counts["scan_no_return_beams"] == 120 + 360
    obs = Observation(now=0.0, period=0.02, scan=blind)
    assert LidarHealth(0.5).check(obs) is not None


def test_malformed_scans_are_counted_once_and_hold() -> None:
    health = DeviceHealth()
    viewer = _viewer(health)
    bad = LaserScan(np.array([0.0, np.nan]), np.array([1.0, 1.0]), stamp=0.0)
    view = viewer.view(bad)
    assert view is viewer.view(bad)  # same scan object: validated once
    assert health.snapshot()["scan_malformed"] == 1
    assert LidarHealth(0.5).check(Observation(now=0.0, period=0.02, scan=view)) is not None
    empty = viewer.view(LaserScan(np.array([]), np.array([]), stamp=0.0))
    assert empty.problem == "scan has no beams"


def test_lidar_read_error_holds() -> None:
    obs = Observation(now=0.0, period=0.02, errors={"lidar": "OSError: port gone"})
    finding = LidarHealth(0.5).check(obs)
    assert finding is not None and "port gone" in finding.reason


# -- watchdog, link, ESC, distance, e-stop -------------------------------------------
def test_watchdog_holds_after_the_timeout_and_on_rejected_commands() -> None:
    dog = CommandWatchdog(0.5)
    assert dog.check(Observation(now=5.0, period=0.02)) is None  # before the first command
    assert dog.check(Observation(now=5.0, period=0.02, command_received_at=4.6)) is None
    late = dog.check(Observation(now=5.0, period=0.02, command_received_at=4.4))
    assert late is not None and "no fresh decision" in late.reason
    bad = dog.check(Observation(now=5.0, period=0.02, errors={"command": "nan"}))
    assert bad is not None and "rejected" in bad.reason


def test_fc_link_loss_missing_stale_or_nan_attitude_holds() -> None:
    fc = FcLink(1.0)
    good = Attitude(0, 0, 0.1, 0, stamp=9.5)
    assert fc.check(Observation(now=10.0, period=0.02, link_ok=True, attitude=good)) is None
    assert "link lost" in fc.check(Observation(now=10.0, period=0.02, link_ok=False)).reason  # type: ignore[union-attr]
    assert fc.check(Observation(now=10.0, period=0.02, link_ok=True)) is not None
    old = Attitude(0, 0, 0.1, 0, stamp=8.0)
    assert fc.check(Observation(now=10.0, period=0.02, link_ok=True, attitude=old)) is not None
    nan = Attitude(0, 0, math.nan, 0, stamp=9.9)
    finding = fc.check(Observation(now=10.0, period=0.02, link_ok=True, attitude=nan))
    assert finding is not None and "malformed" in finding.reason


def _tel(errors: tuple[int, ...] = (0, 0, 0, 0), stamp: float = 10.0) -> tuple[EscTelemetry, ...]:
    return tuple(EscTelemetry(i, 1000.0, 12.0, 1.0, 30.0, e, stamp) for i, e in enumerate(errors))


def test_esc_telemetry_loss_stale_and_malformed_hold() -> None:
    esc = EscTelemetryLoss(0.5)
    assert esc.check(Observation(now=10.2, period=0.02, telemetry=_tel())) is None
    lost = (*_tel()[:2], None, _tel()[3])
    finding = esc.check(Observation(now=10.2, period=0.02, telemetry=lost))
    assert finding is not None and "rear_left" in finding.reason
    assert esc.check(Observation(now=11.0, period=0.02, telemetry=_tel())) is not None
    assert esc.check(Observation(now=10.2, period=0.02, telemetry=_tel()[:3])) is not None
    nan = (EscTelemetry(0, math.nan, 12, 1, 30, 0, 10.0), *_tel()[1:])
    assert esc.check(Observation(now=10.2, period=0.02, telemetry=nan)) is not None


def test_esc_error_count_rise_latches_until_reset_rebaselines() -> None:
    esc = EscErrors()
    assert esc.check(Observation(now=0, period=0.02, telemetry=_tel((2, 0, 0, 0)))) is None
    obs = Observation(now=1, period=0.02, telemetry=_tel((3, 0, 0, 0)))
    finding = esc.check(obs)
    assert finding is not None and "front_left 2 -> 3" in finding.reason
    esc.reset(obs)
    assert esc.check(obs) is None
    restarted = esc.check(Observation(now=2, period=0.02, telemetry=_tel((0, 0, 0, 0))))
    assert restarted is not None and "restarted" in restarted.reason


def test_distance_limit_and_odometry_health() -> None:
    limit = DistanceLimit(100.0)
    odo = OdometryHealth()
    ok = Observation(now=0, period=0.02, pose=Pose(distance=99.9))
    assert limit.check(ok) is None and odo.check(ok) is None
    over = limit.check(Observation(now=0, period=0.02, pose=Pose(distance=100.5)))
    assert over is not None and over.details["mission_failed"] is True
    assert odo.check(Observation(now=0, period=0.02)) is not None
    assert odo.check(Observation(now=0, period=0.02, pose=Pose(x=math.nan))) is not None


def test_estop_latches_until_reset() -> None:
    stop = EStop()
    obs = Observation(now=0, period=0.02)
    assert stop.check(obs) is None
    stop.engage("teleop", "key E", 1.0)
    stop.engage("gcs", "second press", 2.0)  # the first engagement is kept
    finding = stop.check(obs)
    assert finding is not None and finding.reason == "e-stop from teleop: key E"
    stop.reset(obs)
    assert stop.check(obs) is None


def test_return_level_with_the_centre_halts_whatever_the_rounding() -> None:
    """Found by hypothesis: backing along a wall 0.25 m to the side, the wall point is at
    along = +-1e-17 depending on rounding of the direction; it must halt either way."""
    from rover_fw.runtime.failsafes.base import BodyMotion
    from rover_fw.runtime.failsafes.lidar import CorridorGeometry, corridor_hits

    geometry = CorridorGeometry(radius=0.27, halt_distance=0.35, brake_decel=2.0)
    point = np.array([[0.0, -0.25]])
    for vy in (-5.551115123125783e-17, 0.0, 5.551115123125783e-17):
        motion = BodyMotion(vx=-1.0, vy=vy, yaw_rate=0.0)
        assert corridor_hits(point, motion, geometry, reach=0.1) is not None
    behind = np.array([[0.01, -0.25]])  # 1 cm behind the centre while backing: moving away
    assert corridor_hits(behind, BodyMotion(vx=-1.0, vy=0.0, yaw_rate=0.0), geometry, 0.1) is None


# -- rotation sweeps only the body; what is straight ahead --------------------------------
SPINNING = CorridorGeometry(radius=0.27, halt_distance=0.35, brake_decel=2.0, spin_radius=0.2)


def test_turning_beside_a_wall_inside_the_margin_is_allowed() -> None:
    # a wall 0.25 m from the centre: inside robot radius + margin, outside the body
    check = LidarProximity(SPINNING)
    beside = _points((0.0, 0.25), (0.1, 0.24), (-0.1, 0.24))
    assert check.check(_obs(beside, BodyMotion(yaw_rate=0.8))) is None
    # the same wall still guards motion toward it
    assert check.check(_obs(beside, BodyMotion(vy=0.2))) is not None


def test_turning_halts_for_a_return_inside_the_body() -> None:
    check = LidarProximity(SPINNING)
    finding = check.check(_obs(_points((0.15, 0.1)), BodyMotion(yaw_rate=-0.8)))
    assert finding is not None and "while rotating" in finding.reason


def test_turn_radius_defaults_to_the_corridor_radius() -> None:
    assert GEOMETRY.turn_radius == GEOMETRY.radius
    assert SPINNING.turn_radius == 0.2


def test_range_ahead_is_the_closest_return_in_the_band_straight_ahead() -> None:
    view = _viewer().view(_points((1.2, 0.1), (0.8, 0.5), (-0.3, 0.0), (2.0, -0.2)))
    assert view.range_ahead(0.27) == pytest.approx(1.2)  # (0.8, 0.5) is beside, not ahead
    assert view.range_ahead(0.6) == pytest.approx(0.8)
    empty = _viewer().view(_points())
    # the room's wall 5 m away: its beam 3 deg off the axis still lies in the 0.27 m band
    assert empty.range_ahead(0.27) == pytest.approx(5.0 * math.cos(math.radians(3.0)))
    behind_only = ScanViewer(DeviceHealth(), 0.0, 0.05, 12.0, 0.0).view(
        LaserScan(np.array([math.pi, 0.0]), np.array([1.0, math.nan]), stamp=10.0)
    )
    assert behind_only.range_ahead(0.27) is None
