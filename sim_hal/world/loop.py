"""The simulation loop: step the world, advance the sim clock, call the hooks.

Each step reads the robot's velocity from a source (body velocity, or the four
motor rpm of the simulated ESCs), moves the world by ``sim.time_step_s`` and
advances the :class:`~sim_hal.clock.SimClock` by the same amount, then calls
every hook with the new time (the sim camera renders there when a frame is
due, so simulated time stands still while a frame renders). With
``real_time_factor`` r > 0 the loop paces itself to r simulated seconds per
wall second; with 0 it runs as fast as the host allows. A loop that fell behind
its pace (a slow render, a busy host) drops the backlog instead of stepping through
it in a burst: simulated time then runs slower than asked (counted in
:attr:`SimLoop.behind_steps`), but the firmware's threads see it move a step at a
time, as the rover's clock does; in a burst they would wake late in simulated time
(the supervisor holds when its tick is late).

A source that raises is counted in :attr:`source_errors` and read as standing
still, so a broken device never stops time.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Sequence

from sim_hal.clock import SimClock
from sim_hal.world.world import World

log = logging.getLogger(__name__)

VelocitySource = Callable[[], tuple[float, float, float]]  # body vx, vy (m/s), yaw rate (rad/s)
RpmSource = Callable[[], Sequence[float]]  # four motor rpm, rover-forward sign
Hook = Callable[[float], None]


class SimLoop:
    """Drives one world and one clock; run synchronously (:meth:`run_for`) or on a thread."""

    def __init__(
        self,
        world: World,
        clock: SimClock,
        *,
        velocity: VelocitySource | None = None,
        motor_rpm: RpmSource | None = None,
        time_step_s: float | None = None,
        real_time_factor: float | None = None,
    ) -> None:
        if velocity is not None and motor_rpm is not None:
            raise ValueError("give either a velocity source or a motor rpm source, not both")
        sim = world.config.sim
        self.world = world
        self.clock = clock
        self.velocity = velocity
        self.motor_rpm = motor_rpm
        self.dt = time_step_s if time_step_s is not None else sim.time_step_s
        self.rtf = real_time_factor if real_time_factor is not None else sim.real_time_factor
        if not self.dt > 0 or not self.rtf >= 0:
            raise ValueError(
                f"need time_step_s > 0 and real_time_factor >= 0, got {self.dt}, {self.rtf}"
            )
        self.hooks: list[Hook] = []
        self.steps = 0
        self.source_errors = 0
        self.hook_errors = 0
        self.behind_steps = 0  # steps that ran later than real-time pacing asked
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def add_hook(self, hook: Hook, *, first: bool = False) -> None:
        """Call ``hook(t)`` after each step's motion, after the hooks added before it
        (``first``: before them)."""
        if first:
            self.hooks.insert(0, hook)
        else:
            self.hooks.append(hook)

    def step(self) -> float:
        """One step: motion, clock, hooks; returns the new simulated time."""
        try:
            if self.motor_rpm is not None:
                self.world.step_motor_rpm(self.dt, self.motor_rpm())
            else:
                vx, vy, wz = self.velocity() if self.velocity is not None else (0.0, 0.0, 0.0)
                self.world.step(self.dt, vx, vy, wz)
        except Exception as exc:  # a device bug must not stop simulated time
            self.source_errors += 1
            if self.source_errors == 1 or math.log2(self.source_errors).is_integer():
                log.warning(
                    "sim loop: motion source failed (%d so far): %s", self.source_errors, exc
                )
            self.world.step(self.dt)
        t = self.clock.advance(self.dt)
        for hook in self.hooks:
            try:
                hook(t)
            except Exception as exc:
                self.hook_errors += 1
                log.warning("sim loop: hook %r failed: %s", hook, exc)
        self.steps += 1
        return t

    def run_for(self, seconds: float, *, pace: bool = False) -> None:
        """Step synchronously for ``seconds`` of simulated time (paced only when asked)."""
        n = max(0, round(seconds / self.dt))
        start_wall = time.monotonic()
        start_sim = self.clock.now()
        for _ in range(n):
            if self._stop.is_set():
                break
            t = self.step()
            if pace and self.rtf > 0:
                start_wall = self._pace(start_wall, t - start_sim)

    def _pace(self, start_wall: float, sim_elapsed: float) -> float:
        """Wait until the next step is due; the pace's origin, moved on past a backlog."""
        due = start_wall + sim_elapsed / self.rtf
        lag = due - time.monotonic()
        if lag > 0:
            self._stop.wait(lag)
        elif lag < -self.dt / self.rtf:
            self.behind_steps += 1
            return start_wall - lag  # the next step is due one step from now, not at once
        return start_wall

    def start(self, duration_s: float | None = None) -> SimLoop:
        """Run on a thread, paced, until :meth:`stop` (or ``duration_s`` simulated seconds)."""
        if self._thread is not None:
            raise RuntimeError("sim loop already started")
        self._stop.clear()
        self.clock.attach()

        def run() -> None:
            try:
                start_wall, start_sim = time.monotonic(), self.clock.now()
                while not self._stop.is_set():
                    t = self.step()
                    if duration_s is not None and t - start_sim >= duration_s - 1e-9:
                        break
                    if self.rtf > 0:
                        start_wall = self._pace(start_wall, t - start_sim)
            finally:
                self.clock.detach()

        self._thread = threading.Thread(target=run, name="sim-loop", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the thread (idempotent); the clock goes free-running."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def __enter__(self) -> SimLoop:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
