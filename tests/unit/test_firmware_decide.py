"""The firmware's decision step: when a command may reach the supervisor, what range it uses.

No threads: the decision stage (``Firmware._decide``) is called by hand with fake devices.
"""

from __future__ import annotations

import pytest
from support import (
    FakeCamera,
    FakeEsc,
    FakeFc,
    FakeLidar,
    ManualClock,
    ScriptedPerception,
    perception,
)

from hal.perception import Perception
from hal.types import MotionCommand
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.devices import DeviceSet
from rover_fw.runtime.firmware import Firmware


def room(clock: ManualClock) -> FakeLidar:
    """Walls 5 m away, one return 0.8 m straight ahead, a nearer one 0.5 m to the left."""
    return FakeLidar(clock, obstacles=[(0.8, 0.0), (0.0, 0.5)])


def firmware() -> tuple[Firmware, ManualClock, list[MotionCommand]]:
    """Devices that have reported nothing but the LiDAR; the pipeline is never started."""
    clock = ManualClock(50.0)
    devices = DeviceSet(
        clock=clock, esc=FakeEsc(), fc=FakeFc(), camera=FakeCamera(), lidar=room(clock)
    )
    fw = Firmware(RoverConfig(), devices, ScriptedPerception(), target="bear", gcs=False)
    submitted: list[MotionCommand] = []
    real = fw.supervisor.submit
    fw.supervisor.submit = lambda c: submitted.append(c) or real(c)  # type: ignore[method-assign]
    return fw, clock, submitted


def seen(stamp: float) -> Perception:
    return perception(stamp, nav=0.8, std=40.0)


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
