"""What both CAN ESC backends share: the command tick, per-wheel telemetry and timeouts.

``send`` only stores the newest :class:`~hal.types.WheelCommand`; one I/O thread
re-transmits it at ``esc.command_rate_hz`` (so an ESC's own command timeout never
trips while the control loop is alive) and receives in between. A command older
than ``esc.command_hold_s`` is replaced by zero throttle, so a dead control loop
stops the wheels instead of latching its last command. Telemetry is kept per
wheel and reported as ``None`` once older than ``esc.telemetry_timeout_s``.

Sign convention: throttle and telemetry rpm are both rover-forward positive; the
backend multiplies by ``esc.wheel_direction`` on the way out and back.
"""

from __future__ import annotations

import logging
import threading
import time
from abc import abstractmethod

from drivers.clock import SystemClock
from drivers.esc.can_link import CanLink
from hal.interfaces import Clock, EscBus
from hal.settings import Esc, Geometry
from hal.types import WHEEL_NAMES, EscTelemetry, WheelCommand

log = logging.getLogger(__name__)

#: Longest single wait of the I/O thread, so ``close`` is honoured promptly.
_MAX_WAIT_S = 0.05


class CanEscBus(EscBus):
    """Base of the CAN ESC backends; subclasses encode commands and decode statuses."""

    def __init__(
        self,
        link: CanLink,
        esc: Esc,
        geometry: Geometry,
        clock: Clock | None = None,
        *,
        name: str,
    ) -> None:
        # the link already counts into a DeviceHealth: share it as this device's health
        super().__init__()
        self.health = link.health
        self.link = link
        self.esc = esc
        self.geometry = geometry
        self.clock = clock if clock is not None else SystemClock()
        self.name = name
        self._period = 1.0 / esc.command_rate_hz
        self._lock = threading.Lock()
        self._command = WheelCommand.stop()
        self._command_at: float | None = None
        self._holding = False
        self._latest: list[EscTelemetry | None] = [None] * len(WHEEL_NAMES)
        self._fresh = [False] * len(WHEEL_NAMES)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"{name}-io", daemon=True)

    # --- EscBus -------------------------------------------------------------------------

    def send(self, command: WheelCommand) -> None:
        """Transmit ``command`` from the next tick on (until a newer one or the hold time)."""
        if not isinstance(command, WheelCommand):
            raise TypeError(f"{self.name}.send needs a WheelCommand, got {type(command).__name__}")
        with self._lock:
            self._command = command
            self._command_at = self.clock.now()

    def telemetry(self) -> tuple[EscTelemetry | None, ...]:
        """Newest status per wheel in WHEEL_NAMES order; None where older than the timeout."""
        now = self.clock.now()
        with self._lock:
            latest = list(self._latest)
        return tuple(
            t if t is not None and now - t.stamp <= self.esc.telemetry_timeout_s else None
            for t in latest
        )

    def close(self) -> None:
        """Stop transmitting (the ESCs' own timeouts then stop the wheels) and free the bus."""
        if self._stop.is_set():
            return
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        self.link.close()

    # --- for subclasses -----------------------------------------------------------------

    def _start(self) -> None:
        """Start the I/O thread; subclasses call it at the end of their constructor."""
        self._thread.start()

    def wheel_throttles(self) -> tuple[float, float, float, float]:
        """The throttle sent this tick, rover-forward positive (zero once the hold expired)."""
        with self._lock:
            command, at = self._command, self._command_at
        expired = at is None or self.clock.now() - at > self.esc.command_hold_s
        if expired and at is not None and not command.is_zero() and not self._holding:
            self.health.error(
                "command_hold_expired",
                f"{self.name}: no command for {self.esc.command_hold_s} s, sending zero throttle",
            )
        self._holding = expired
        return (0.0, 0.0, 0.0, 0.0) if expired else command.throttle

    def _store(self, wheel: int, telemetry: EscTelemetry) -> None:
        with self._lock:
            self._latest[wheel] = telemetry
        self.health.count("telemetry")

    @abstractmethod
    def _transmit(self, throttle: tuple[float, float, float, float]) -> None:
        """Put one command for all four wheels on the bus (throttle rover-forward positive)."""

    @abstractmethod
    def _service(self, deadline: float) -> None:
        """Receive and decode frames until ``deadline`` (time.monotonic) at the latest."""

    # --- the I/O thread -----------------------------------------------------------------

    def _run(self) -> None:
        next_tx = time.monotonic()
        while not self._stop.is_set():
            try:
                now = time.monotonic()
                if now >= next_tx:
                    self._transmit(self.wheel_throttles())
                    self._check_timeouts()
                    next_tx += self._period
                    if next_tx <= now:  # fell behind (a stall): skip, never burst to catch up
                        self.health.count("tick_overrun")
                        next_tx = now + self._period
                self._service(min(next_tx, time.monotonic() + _MAX_WAIT_S))
            except Exception as exc:  # the loop must survive anything a frame can cause
                self.health.error("io_error", f"{self.name}: {exc!r}")
                log.exception("%s I/O loop error", self.name)
                self._stop.wait(self._period)

    def _check_timeouts(self) -> None:
        """Count each wheel's change from fresh to timed out, once per loss."""
        for wheel, telemetry in enumerate(self.telemetry()):
            fresh = telemetry is not None
            if self._fresh[wheel] and not fresh:
                self.health.error(
                    "telemetry_timeout",
                    f"{self.name}: no status from {WHEEL_NAMES[wheel]} for "
                    f"{self.esc.telemetry_timeout_s} s",
                )
            self._fresh[wheel] = fresh
