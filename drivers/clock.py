"""The wall clock used on the rover."""

from __future__ import annotations

import time

from hal.devicestring import DeviceSpec
from hal.interfaces import Clock


class SystemClock(Clock):
    """``time.monotonic`` so timestamps never jump when NTP adjusts the wall clock."""

    @classmethod
    def from_spec(cls, spec: DeviceSpec, **_: object) -> SystemClock:
        return cls()

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)
