"""Simulated time: advanced by the simulation loop, never by the wall clock.

Two regimes, so that nothing can wait forever:

- *driven* (a :class:`~sim_hal.world.loop.SimLoop` is attached): ``sleep(s)``
  waits until the loop has advanced the clock by ``s``. If the loop makes no
  progress for ``stall_timeout_s`` wall seconds the sleep returns anyway and is
  counted in :attr:`stalls`.
- *free-running* (nothing attached, or the loop has stopped): ``sleep(s)``
  advances the clock by ``s`` itself and returns at once, so a single-threaded
  program runs in simulated time with no real waiting, deterministically.
"""

from __future__ import annotations

import threading
import time

from hal.devicestring import DeviceSpec
from hal.interfaces import Clock

_WAIT_SLICE_S = 0.05
_EPSILON_S = 1e-9  # ten steps of 0.1 s add up to 0.9999999999999999


class SimClock(Clock):
    """Seconds of simulated time since the start of the simulation."""

    def __init__(self, start: float = 0.0, stall_timeout_s: float = 2.0) -> None:
        if stall_timeout_s <= 0:
            raise ValueError(f"stall_timeout_s must be > 0, got {stall_timeout_s}")
        self._t = float(start)
        self._cond = threading.Condition()
        self._drivers = 0
        self._waiting = 0
        self.stall_timeout_s = stall_timeout_s
        self.stalls = 0

    @classmethod
    def from_spec(cls, spec: DeviceSpec, **context: object) -> SimClock:
        """The registry's ``sim`` clock: the ``clock`` passed in context, or a new one."""
        given = context.get("clock")
        if isinstance(given, SimClock):
            return given
        config = context.get("config")
        sim = getattr(config, "sim", None)
        return cls(stall_timeout_s=sim.clock_stall_timeout_s if sim is not None else 2.0)

    def now(self) -> float:
        with self._cond:
            return self._t

    @property
    def driven(self) -> bool:
        with self._cond:
            return self._drivers > 0

    @property
    def waiting(self) -> int:
        """Threads blocked in a driven :meth:`sleep` right now."""
        with self._cond:
            return self._waiting

    def attach(self) -> None:
        """A loop starts driving the clock."""
        with self._cond:
            self._drivers += 1

    def detach(self) -> None:
        """A loop stops driving; sleepers switch to free-running."""
        with self._cond:
            self._drivers = max(0, self._drivers - 1)
            self._cond.notify_all()

    def advance(self, dt: float) -> float:
        """Move time forward by ``dt`` (>= 0) and wake the sleepers; returns the new time."""
        if not dt >= 0:
            raise ValueError(f"time only moves forward, got dt={dt}")
        with self._cond:
            self._t += dt
            self._cond.notify_all()
            return self._t

    def sleep(self, seconds: float) -> None:
        if not seconds > 0:
            return
        with self._cond:
            deadline = self._t + seconds
            last_t = self._t
            last_progress = time.monotonic()
            self._waiting += 1
            try:
                while self._t < deadline - _EPSILON_S:
                    if self._drivers == 0:
                        self._t = deadline
                        self._cond.notify_all()
                        return
                    self._cond.wait(_WAIT_SLICE_S)
                    wall = time.monotonic()
                    if self._t != last_t:
                        last_t, last_progress = self._t, wall
                    elif wall - last_progress >= self.stall_timeout_s:
                        self.stalls += 1
                        return
            finally:
                self._waiting -= 1

    def wait_until(self, t: float) -> None:
        """Sleep until simulated time ``t`` (no-op when it has passed)."""
        self.sleep(t - self.now())
