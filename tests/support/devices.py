"""Fake devices: the ``hal.interfaces`` devices as plain objects a test sets by hand.

Each reads its time from the test's clock (see :mod:`.clock`), so stamps are
fresh or stale exactly when the test says. Without a clock a device has reported
nothing yet (no attitude, every ESC's telemetry timed out), which is what the
firmware sees before the first message arrives.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np

from hal.interfaces import Camera, Clock, EscBus, FlightController, Lidar
from hal.perception import Perception
from hal.types import Attitude, EscTelemetry, Frame, ImuSample, LaserScan, WheelCommand


class FakeEsc(EscBus):
    """Four ESCs that keep every command sent; ``errors`` and ``lost`` shape the telemetry."""

    def __init__(self, clock: Clock | None = None, lost: Iterable[int] = ()) -> None:
        super().__init__()
        self.clock = clock
        self.sent: list[WheelCommand] = []
        self.errors = [0, 0, 0, 0]
        self.lost: set[int] = set(lost) if clock is not None else {0, 1, 2, 3}

    def send(self, command: WheelCommand) -> None:
        self.sent.append(command)

    def telemetry(self) -> tuple[EscTelemetry | None, ...]:
        stamp = self.clock.now() if self.clock is not None else 0.0
        return tuple(
            None if i in self.lost else EscTelemetry(i, 0.0, 12.0, 0.5, 30.0, e, stamp)
            for i, e in enumerate(self.errors)
        )

    def close(self) -> None:
        pass


class FakeFc(FlightController):
    """A flight controller holding heading 0; ``link = False`` is a lost link."""

    def __init__(self, clock: Clock | None = None) -> None:
        super().__init__()
        self.clock = clock
        self.link = True

    def attitude(self) -> Attitude | None:
        if not self.link or self.clock is None:
            return None
        return Attitude(0.0, 0.0, 0.0, 0.0, self.clock.now())

    def imu(self) -> ImuSample | None:
        return None

    def link_ok(self) -> bool:
        return self.link

    def close(self) -> None:
        pass


class FakeLidar(Lidar):
    """A room with walls ``wall_m`` away plus ``obstacles`` (body-frame x, y points).

    A fresh scan on every call; ``override`` replaces it, ``stale`` makes it 5 s old and
    ``fail`` is raised instead, as from a vanished serial port.
    """

    def __init__(self, clock: Clock, obstacles: Iterable[tuple[float, float]] = ()) -> None:
        super().__init__()
        self.clock = clock
        self.wall_m = 5.0
        self.obstacles: list[tuple[float, float]] = list(obstacles)
        self.override: LaserScan | None = None
        self.stale = False
        self.fail: Exception | None = None

    def scan(self) -> LaserScan | None:
        if self.fail is not None:
            raise self.fail
        if self.override is not None:
            return self.override
        angles = list(np.linspace(-math.pi, math.pi, 360, endpoint=False))
        ranges = [self.wall_m] * 360
        for x, y in self.obstacles:
            angles.append(math.atan2(y, x))
            ranges.append(math.hypot(x, y))
        stamp = self.clock.now() - (5.0 if self.stale else 0.0)
        return LaserScan(np.array(angles), np.array(ranges), stamp)

    def close(self) -> None:
        pass


class FakeCamera(Camera):
    """Hands out ``frames`` in order, then ``None``: a camera with nothing new."""

    def __init__(self, frames: Iterable[Frame] = ()) -> None:
        super().__init__()
        self.frames = list(frames)

    def read(self, timeout: float = 1.0) -> Frame | None:
        return self.frames.pop(0) if self.frames else None

    def close(self) -> None:
        pass


class ScriptedPerception:
    """A perception source (the pipeline's three stages) whose grids come from ``grids``.

    Without ``grids`` it must never be asked: for tests that call the decision stage
    by hand and never start the pipeline.
    """

    def __init__(self, grids: Callable[[Frame], Perception] | None = None) -> None:
        self.grids = grids

    def preprocess(self, frame: Frame) -> Frame:
        return frame

    def infer(self, frame: Frame) -> Frame:
        return frame

    def correlate(self, frame: Frame) -> Perception:
        if self.grids is None:
            raise AssertionError("the pipeline is not running in these tests")
        return self.grids(frame)

    def reset_mission(self) -> None:
        pass
