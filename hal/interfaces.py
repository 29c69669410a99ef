"""Device interfaces: the few methods every real and simulated backend implements.

Modelled on python-can's ``BusABC``: small, synchronous, thread-safe getters
returning the newest sample, so the control loop never blocks on a device and
never queues stale data. Backends receive on their own threads.
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections import Counter
from dataclasses import dataclass, field
from types import TracebackType
from typing import Self

from hal.types import Attitude, EscTelemetry, Frame, ImuSample, LaserScan, WheelCommand


@dataclass
class DeviceHealth:
    """Counters of what a backend received and rejected, and its last error.

    Malformed input is counted here and never raised into the control loop.
    """

    counters: Counter[str] = field(default_factory=Counter)
    last_error: str | None = None
    _rejected: int = field(default=0, init=False, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def count(self, name: str, n: int = 1) -> None:
        with self._lock:
            self.counters[name] += n

    def error(self, name: str, message: str) -> None:
        """Count a rejected input or fault under ``name`` and keep its message."""
        with self._lock:
            self.counters[name] += 1
            self._rejected += 1
            self.last_error = message

    def reject(self, name: str, n: int = 1) -> None:
        """Count ``n`` rejected inputs that need no message (junk bytes between packets)."""
        with self._lock:
            self.counters[name] += n
            self._rejected += n

    def rejected(self) -> int:
        """Every rejected input and fault so far (``error`` and ``reject``), for telemetry."""
        with self._lock:
            return self._rejected

    def snapshot(self) -> dict[str, int]:
        with self._lock:
            return dict(self.counters)


class Device(ABC):
    """Common lifetime of every device: open on construction, ``close()`` once."""

    def __init__(self) -> None:
        self.health = DeviceHealth()

    @abstractmethod
    def close(self) -> None:
        """Release the port or bus; idempotent."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class EscBus(Device):
    """Four wheel ESCs on one bus.

    ``send`` stores the newest command; the backend transmits it at its fixed
    command rate so the ESCs' own timeouts never trip while the loop is alive.
    """

    @abstractmethod
    def send(self, command: WheelCommand) -> None:
        """Set the command transmitted from now on."""

    @abstractmethod
    def telemetry(self) -> tuple[EscTelemetry | None, ...]:
        """Newest status per wheel; ``None`` for a wheel whose telemetry timed out."""


class FlightController(Device):
    """Heading and IMU source with link supervision."""

    @abstractmethod
    def attitude(self) -> Attitude | None:
        """Newest attitude, or ``None`` before the first one."""

    @abstractmethod
    def imu(self) -> ImuSample | None:
        """Newest IMU sample, or ``None`` before the first one."""

    @abstractmethod
    def link_ok(self) -> bool:
        """True while heartbeats arrive within the configured timeout."""


class Camera(Device):
    """A frame source where the newest frame wins."""

    @abstractmethod
    def read(self, timeout: float = 1.0) -> Frame | None:
        """Newest frame not returned before, waiting up to ``timeout`` s; ``None`` if none."""


class Lidar(Device):
    """2D scanner used only as a safety kill-switch, never for navigation."""

    @abstractmethod
    def scan(self) -> LaserScan | None:
        """Newest complete revolution, or ``None`` before the first one."""


class Clock(ABC):
    """Time source injected everywhere, so simulated time can run faster than real time."""

    @abstractmethod
    def now(self) -> float:
        """Seconds, monotonic."""

    @abstractmethod
    def sleep(self, seconds: float) -> None:
        """Wait ``seconds`` of this clock's time."""
