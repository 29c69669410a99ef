"""The lockstep rig's in-process devices behave as the wire-level ones look to the firmware.

Each is stepped by hand here (``tick(t)``), as the rig's loop steps it: the ESC bus
follows its newest command and stops when it is not renewed; the FC samples at its rate;
the LiDAR delivers a revolution one period after it was measured, converted as the real
driver converts one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hal.devicestring import DeviceStringError
from hal.registry import build_device
from hal.settings import LidarSettings
from hal.types import WheelCommand
from rover_fw.config.schema import RoverConfig
from sim_hal.direct.esc import DirectEscBus
from sim_hal.direct.fc import DirectFlightController
from sim_hal.direct.lidar import DirectLidar

DT = 0.01


def run(device, start: float, seconds: float) -> float:
    t = start
    for _ in range(round(seconds / DT)):
        t += DT
        device.tick(t)
    return t


def test_esc_follows_its_command_then_stops_when_it_is_not_renewed() -> None:
    config = RoverConfig()
    esc = DirectEscBus(config, seed=3)
    esc.send(WheelCommand((0.5, 0.5, -0.5, -0.5), 0.0))
    t = run(esc, 0.0, 0.45)  # three motor time constants, inside the 0.5 s hold
    telemetry = esc.telemetry()
    target = 0.5 * config.geometry.max_motor_rpm
    assert all(s is not None for s in telemetry)
    assert [math.copysign(1, s.rpm) for s in telemetry] == [1, 1, -1, -1]
    assert all(abs(abs(s.rpm) - target) < 0.1 * target for s in telemetry)
    assert esc.motor_rpm()[0] > 0.9 * target
    run(esc, t, 1.5)  # no new command: the hold expires and the motors run down
    assert esc.motor_rpm() == (0.0, 0.0, 0.0, 0.0)


def test_esc_telemetry_goes_stale_without_ticks_and_bad_commands_are_refused() -> None:
    esc = DirectEscBus(RoverConfig(), seed=0)
    assert esc.telemetry() == (None, None, None, None)  # nothing measured yet
    esc.tick(0.0)
    assert all(s is not None and s.stamp == 0.0 for s in esc.telemetry())
    esc._now = 0.6  # the loop stopped ticking it: older than esc.telemetry_timeout_s
    assert esc.telemetry() == (None, None, None, None)
    with pytest.raises(TypeError, match="WheelCommand"):
        esc.send((0.1, 0.1, 0.1, 0.1))  # type: ignore[arg-type]


def test_same_seed_same_motor_noise() -> None:
    runs = []
    for _ in range(2):
        esc = DirectEscBus(RoverConfig(), seed=11)
        esc.send(WheelCommand((0.3, 0.3, 0.3, 0.3), 0.0))
        run(esc, 0.0, 0.3)
        runs.append(esc.motor_rpm())
    assert runs[0] == runs[1]


def test_fc_samples_at_its_rate_with_wrapped_yaw() -> None:
    fc = DirectFlightController(lambda: (3.5, 0.2, (0.0, 0.0, 9.8), (0.0, 0.0, 0.2)), rate_hz=50)
    assert fc.attitude() is None and not fc.link_ok()
    run(fc, -DT, 1.0)
    assert fc.health.snapshot()["attitude"] == 50
    attitude = fc.attitude()
    assert attitude is not None and fc.link_ok()
    assert attitude.yaw == pytest.approx(3.5 - 2 * math.pi)
    assert attitude.yaw_rate == pytest.approx(0.2)
    with pytest.raises(ValueError, match="rate"):
        DirectFlightController(lambda: (0, 0, (0, 0, 0), (0, 0, 0)), rate_hz=0)


def test_lidar_delivers_each_revolution_one_period_later_as_the_driver_converts_it() -> None:
    ranges = iter([1.0, 2.0, 3.0, 4.0])

    def source(angles: np.ndarray) -> np.ndarray:
        value = next(ranges)
        out = np.full(angles.shape, value)
        out[np.abs(angles) < 0.05] = np.nan  # no return straight ahead
        out[np.abs(angles - math.pi / 2) < 0.05] = 20.0  # beyond the device's 12 m
        return out

    lidar = DirectLidar(source, LidarSettings(mount_yaw_deg=90.0), scan_hz=10, samples=360)
    lidar.tick(0.0)
    assert lidar.scan() is None  # the first revolution is still being measured
    lidar.tick(0.1)
    scan = lidar.scan()
    assert scan is not None and scan.stamp == pytest.approx(0.1)
    assert np.all(np.diff(scan.angles) > 0) and -math.pi < scan.angles[0]
    assert scan.angles[-1] <= math.pi
    valid = scan.ranges[np.isfinite(scan.ranges)]
    assert np.all(valid == 1.0)  # measured at t = 0, in whole millimetres
    # mounted 90 deg to the left: the sensor's forward (no return) is the rover's left
    left = np.argmin(np.abs(scan.angles - math.pi / 2))
    assert np.isnan(scan.ranges[left])
    lidar.held = True
    lidar.tick(0.2)
    assert lidar.scan() is scan  # a stalled sensor delivers nothing new


def test_sim_strings_name_the_rigs_devices_and_nothing_else() -> None:
    class Rig:
        esc, fc, lidar = object(), object(), object()

    rig = Rig()
    for kind in ("esc", "fc", "lidar"):
        assert build_device(kind, "sim", rig=rig) is getattr(rig, kind)
        with pytest.raises(DeviceStringError, match="lockstep rig"):
            build_device(kind, "sim")
