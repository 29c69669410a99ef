"""One supervised python-can bus: opened from config, errors counted, reopened with backoff.

Both ESC backends and the simulated ESC nodes talk through a :class:`CanLink` so a
failing bus (``CanError`` on send or receive, a bus-off error frame, a device that is
not there yet) is reported in :class:`~hal.interfaces.DeviceHealth` and recovered
from by closing the bus and opening it again, never by crashing the caller. The
link is driven by one I/O thread; ``close`` may come from any thread.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable

import can

from hal.interfaces import DeviceHealth

#: Opens a fresh bus each call; the link calls it again after every failure.
BusOpener = Callable[[], can.BusABC]

#: SocketCAN error classes carried in an error frame's arbitration id (linux/can/error.h).
CAN_ERR_BUSOFF = 0x00000040
CAN_ERR_RESTARTED = 0x00000100

#: Buses whose failure to open is a configuration mistake, not a device to wait for.
_FATAL_OPEN_ERRORS = (can.CanInterfaceNotImplementedError, ImportError, TypeError)


def bus_opener(interface: str, channel: str, **kwargs: object) -> BusOpener:
    """An opener for ``can.Bus(interface=..., channel=...)``; kwargs go to the backend."""

    def open_bus() -> can.BusABC:
        return can.Bus(interface=interface, channel=channel, **kwargs)

    open_bus.__qualname__ = f"bus_opener({interface}:{channel})"
    return open_bus


class Backoff:
    """Doubling wait between reopen attempts; reset once the bus stayed up a while."""

    def __init__(self, min_s: float, max_s: float, stable_s: float = 1.0) -> None:
        if not 0 < min_s <= max_s:
            raise ValueError(f"backoff needs 0 < min_s <= max_s, got {min_s}, {max_s}")
        self.min_s = min_s
        self.max_s = max_s
        self.stable_s = stable_s
        self.current = min_s

    def failed(self, up_for: float | None) -> float:
        """The wait before the next attempt after a failure ``up_for`` s after opening."""
        if up_for is not None and up_for >= self.stable_s:
            self.current = self.min_s
        wait = self.current
        self.current = min(self.current * 2.0, self.max_s)
        return wait


class CanLink:
    """A python-can bus that survives its own failures.

    ``send`` returns False instead of raising while the bus is down; ``recv``
    returns data frames only (error frames are consumed and counted) and, while
    down, waits out the backoff and reopens. Counters (in ``health``):
    ``tx_frames``, ``rx_frames``, ``tx_error``, ``rx_error``, ``rx_malformed``,
    ``error_frame``, ``bus_off``, ``tx_while_down``, ``bus_open_failed``,
    ``bus_reopened``.
    """

    def __init__(
        self,
        opener: BusOpener,
        health: DeviceHealth,
        *,
        name: str = "can",
        retry_min_s: float = 0.05,
        retry_max_s: float = 2.0,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.name = name
        self.health = health
        self._opener = opener
        self._backoff = Backoff(retry_min_s, retry_max_s)
        self._monotonic = monotonic
        self._lock = threading.Lock()
        self._bus: can.BusABC | None = None
        self._opened_at: float | None = None
        self._retry_at = 0.0
        self._ever_opened = False
        self._closed = threading.Event()
        self._try_open(first=True)

    @property
    def up(self) -> bool:
        return self._bus is not None

    def send(self, msg: can.Message) -> bool:
        """Transmit ``msg``; False (counted) when the bus is down or the send failed."""
        bus = self._bus
        if bus is None:
            self.health.count("tx_while_down")
            return False
        try:
            bus.send(msg, timeout=0.05)
        except (can.CanError, OSError) as exc:
            self._fail("tx_error", f"{self.name}: send failed: {exc!r}")
            return False
        self.health.count("tx_frames")
        return True

    def recv(self, timeout: float) -> can.Message | None:
        """The next data frame within ``timeout`` s, or None; never raises for bus faults."""
        deadline = self._monotonic() + max(timeout, 0.0)
        while not self._closed.is_set():
            bus = self._bus
            now = self._monotonic()
            if bus is None:
                if now >= self._retry_at:
                    self._try_open()
                    continue
                self._closed.wait(max(0.0, min(deadline, self._retry_at) - now))
                if self._monotonic() >= deadline:
                    return None
                continue
            try:
                msg = bus.recv(timeout=max(0.0, deadline - now))
            except (can.CanError, OSError) as exc:
                if isinstance(exc.__cause__, (ValueError, TypeError)):
                    # the backend got bytes it could not turn into a frame: bad input, bus fine
                    self.health.error("rx_malformed", f"{self.name}: unreadable frame: {exc!r}")
                    continue
                self._fail("rx_error", f"{self.name}: receive failed: {exc!r}")
                continue
            if msg is None:
                return None
            if msg.is_error_frame:
                self._on_error_frame(msg)
                if self._monotonic() >= deadline:
                    return None
                continue
            self.health.count("rx_frames")
            return msg
        return None

    def close(self) -> None:
        """Shut the bus down for good; idempotent and safe from any thread."""
        self._closed.set()
        with self._lock:
            bus, self._bus = self._bus, None
        if bus is not None:
            _shutdown(bus)

    def _on_error_frame(self, msg: can.Message) -> None:
        self.health.count("error_frame")
        if msg.arbitration_id & CAN_ERR_BUSOFF:
            self._fail("bus_off", f"{self.name}: controller reported bus-off")
        elif msg.arbitration_id & CAN_ERR_RESTARTED:
            self.health.count("bus_restarted")

    def _fail(self, counter: str, message: str) -> None:
        """Count the fault, close the bus and schedule a reopen after the backoff."""
        if self._closed.is_set():
            return  # the bus was closed under a blocked call: that is no fault
        self.health.error(counter, message)
        with self._lock:
            bus, self._bus = self._bus, None
            up_for = None if self._opened_at is None else self._monotonic() - self._opened_at
            self._retry_at = self._monotonic() + self._backoff.failed(up_for)
        if bus is not None:
            _shutdown(bus)

    def _try_open(self, first: bool = False) -> None:
        """Open the bus; a configuration error raises on the first try only."""
        if self._closed.is_set():
            return
        try:
            bus = self._opener()
        except _FATAL_OPEN_ERRORS:
            if first:
                raise
            bus = None
            exc_text = "backend unavailable"
        except (can.CanError, OSError, ValueError) as exc:
            bus = None
            exc_text = repr(exc)
        if bus is None:
            self.health.error("bus_open_failed", f"{self.name}: cannot open bus: {exc_text}")
            with self._lock:
                self._retry_at = self._monotonic() + self._backoff.failed(None)
            return
        with self._lock:
            if self._closed.is_set():
                _shutdown(bus)
                return
            self._bus = bus
            self._opened_at = self._monotonic()
        if self._ever_opened:
            self.health.count("bus_reopened")
        self._ever_opened = True


def _shutdown(bus: can.BusABC) -> None:
    # a dying bus may fail to close; it is gone either way
    with contextlib.suppress(can.CanError, OSError):
        bus.shutdown()
