"""The firmware's decision step: when a command may reach the supervisor, what range it uses.

No threads: the decision stage (``Firmware._decide``) is called by hand with fake devices.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hal.interfaces import Camera, Clock, EscBus, FlightController, Lidar
from hal.perception import Perception
from hal.types import Attitude, EscTelemetry, Frame, ImuSample, LaserScan, MotionCommand
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.devices import DeviceSet
from rover_fw.runtime.firmware import Firmware


class Clock0(Clock):
    def __init__(self) -> None:
        self.t = 50.0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += seconds


class Esc(EscBus):
    def send(self, command: object) -> None:
        pass

    def telemetry(self) -> tuple[EscTelemetry | None, ...]:
        return (None, None, None, None)

    def close(self) -> None:
        pass


class Fc(FlightController):
    def attitude(self) -> Attitude | None:
        return None

    def imu(self) -> ImuSample | None:
        return None

    def link_ok(self) -> bool:
        return True

    def close(self) -> None:
        pass


class NoCamera(Camera):
    def read(self, timeout: float = 1.0) -> Frame | None:
        return None

    def close(self) -> None:
        pass


class Room(Lidar):
    """Walls 5 m away, one return 0.8 m straight ahead, a nearer one 0.5 m to the left."""

    def __init__(self, clock: Clock0) -> None:
        super().__init__()
        self.clock = clock

    def scan(self) -> LaserScan | None:
        angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
        ranges = np.full(360, 5.0)
        ranges[180] = 0.8  # angle 0: straight ahead
        ranges[270] = 0.5  # +90 deg: beside
        return LaserScan(angles, ranges, self.clock.t)

    def close(self) -> None:
        pass


class Unused:
    """Perception source of a pipeline never started: the tests call the decision stage."""

    def preprocess(self, frame: Frame) -> Frame:
        return frame

    def infer(self, tiles: Frame) -> Frame:
        return tiles

    def correlate(self, embedded: Frame) -> Perception:
        raise AssertionError("the pipeline is not running in these tests")

    def reset_mission(self) -> None:
        pass


def firmware() -> tuple[Firmware, Clock0, list[MotionCommand]]:
    clock = Clock0()
    devices = DeviceSet(clock=clock, esc=Esc(), fc=Fc(), camera=NoCamera(), lidar=Room(clock))
    fw = Firmware(RoverConfig(), devices, Unused(), target="bear", gcs=False)
    submitted: list[MotionCommand] = []
    real = fw.supervisor.submit
    fw.supervisor.submit = lambda c: submitted.append(c) or real(c)  # type: ignore[method-assign]
    return fw, clock, submitted


def seen(stamp: float) -> Perception:
    ones = np.ones((2, 3))
    return Perception(ones * 0.8, -0.5 * ones, 0 * ones, 40 * ones, stamp=stamp)


def test_a_frame_older_than_the_watchdog_timeout_still_drives() -> None:
    # the decision delay alone (0.35-0.6 s on two cores) can exceed command_timeout_s
    fw, clock, submitted = firmware()
    fw.mission.start(now=clock.t)
    config = RoverConfig()
    age = 0.5 * (config.supervisor.command_timeout_s + config.mixer.stale_perception_s)
    fw._decide(seen(clock.t - age))
    assert len(submitted) == 1


def test_a_frame_older_than_stale_perception_s_does_not() -> None:
    fw, clock, submitted = firmware()
    fw.mission.start(now=clock.t)
    fw._decide(seen(clock.t - RoverConfig().mixer.stale_perception_s - 0.1))
    assert submitted == []


def test_the_mission_gets_the_range_straight_ahead_not_the_nearest_return() -> None:
    fw, clock, _ = firmware()
    fw.supervisor.tick()  # reads the scan
    ranges: list[float | None] = []
    real = fw.mission.step

    def spy(*args: object, **kwargs: object) -> MotionCommand:
        ranges.append(kwargs.get("forward_range"))  # type: ignore[arg-type]
        return real(*args, **kwargs)  # type: ignore[arg-type]

    fw.mission.step = spy  # type: ignore[method-assign]
    fw._decide(seen(clock.t))
    assert ranges == [pytest.approx(0.8)]
    assert fw.supervisor.status().nearest_obstacle_m == pytest.approx(0.5)
