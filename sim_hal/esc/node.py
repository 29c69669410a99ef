"""What both simulated ESC nodes share: motors, command timeout, status rate, fault hooks.

A node sits on the far side of the CAN bus from the real driver. Each ESC id it
serves drives one :class:`~sim_hal.esc.motor.Motor` whose setpoint the commands
set; without a command for ``command_timeout_s`` an ESC zeroes its setpoint (the
wheels stop), as real ESCs do. Statuses go out at ``status_rate_hz``. The world
reads the actual rpm with :meth:`SimEscNode.motor_rpm` (thread-safe) to move the
robot. Fault hooks: :meth:`drop_frames`, :meth:`set_telemetry` (all ESCs or one),
:meth:`report_errors`, :meth:`restart` (one ESC browns out and boots again).
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drivers.clock import SystemClock
from drivers.esc.can_link import BusOpener, CanLink
from hal.interfaces import Clock, DeviceHealth
from hal.settings import Esc
from sim_hal.esc.faults import FrameLoss, lossy_opener
from sim_hal.esc.motor import Motor, MotorParams, MotorState
from sim_hal.settings import SimSettings

log = logging.getLogger(__name__)

_MAX_WAIT_S = 0.02


@dataclass(frozen=True)
class SimEscParams:
    """Configuration of a simulated ESC node (one motor per id in ``esc_ids``)."""

    esc_ids: tuple[int, ...] = (0, 1, 2, 3)
    motor: MotorParams = field(default_factory=MotorParams)
    status_rate_hz: float = 20.0
    command_timeout_s: float = 0.3
    physics_rate_hz: float = 200.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.esc_ids or len(set(self.esc_ids)) != len(self.esc_ids):
            raise ValueError(f"SimEscParams.esc_ids must be distinct ids, got {self.esc_ids}")
        for name in ("status_rate_hz", "command_timeout_s", "physics_rate_hz"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SimEscParams.{name} must be > 0, got {getattr(self, name)}")

    @classmethod
    def from_config(cls, config: SimSettings, **overrides: Any) -> SimEscParams:
        """Ids and max rpm from the rover config, the rest from ``overrides``."""
        motor = overrides.pop("motor", None) or MotorParams(
            max_motor_rpm=config.geometry.max_motor_rpm
        )
        return cls(esc_ids=tuple(config.esc.wheel_ids), motor=motor, **overrides)


def seeded_motors(params: SimEscParams) -> list[Motor]:
    """One motor per ESC id, each with its own random stream spawned from ``params.seed``."""
    seeds = np.random.SeedSequence(params.seed).spawn(len(params.esc_ids))
    return [Motor(params.motor, np.random.default_rng(seed)) for seed in seeds]


class SimEscNode(ABC):
    """Base of the simulated DroneCAN and VESC nodes: runs one I/O + physics thread."""

    def __init__(
        self,
        opener: BusOpener,
        params: SimEscParams | None = None,
        clock: Clock | None = None,
        *,
        name: str,
    ) -> None:
        self.params = params if params is not None else SimEscParams()
        self.clock = clock if clock is not None else SystemClock()
        self.name = name
        self.health = DeviceHealth()
        self.loss = FrameLoss(seed=self.params.seed + 1)
        self.link = CanLink(lossy_opener(opener, self.loss), self.health, name=name)
        self._motors = dict(zip(self.params.esc_ids, seeded_motors(self.params), strict=True))
        self._lock = threading.Lock()
        self._last_command: dict[int, float | None] = dict.fromkeys(self.params.esc_ids)
        self._command_times: dict[int, collections.deque[float]] = {
            i: collections.deque(maxlen=1024) for i in self.params.esc_ids
        }
        self._timed_out: dict[int, bool] = dict.fromkeys(self.params.esc_ids, False)
        self._published: dict[int, MotorState] = {}
        self._error_counts: dict[int, int] = dict.fromkeys(self.params.esc_ids, 0)
        self._telemetry = threading.Event()
        self._telemetry.set()
        self._silent: set[int] = set()  # ESC ids that publish no status (set_telemetry)
        self._booting: dict[int, float] = {}  # ESC id -> clock time its restart ends
        self.commands_received = 0
        #: called as ``on_command(esc_id, target_rpm, time.monotonic())`` for every setpoint
        #: received, so tests can check what reached the bus (e.g. nothing while halted)
        self.on_command: Callable[[int, float, float], None] | None = None
        self.statuses_sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"{name}-sim", daemon=True)

    # --- what the world and the tests read ------------------------------------------------

    def motor_rpm(self, esc_id: int) -> float:
        """Actual motor rpm of ESC ``esc_id`` (ESC sign, before any wheel direction)."""
        with self._lock:
            return self._motors[esc_id].rpm

    def motor_rpms(self) -> dict[int, float]:
        with self._lock:
            return {esc_id: m.rpm for esc_id, m in self._motors.items()}

    def target_rpm(self, esc_id: int) -> float:
        with self._lock:
            return self._motors[esc_id].target_rpm

    def published(self, esc_id: int) -> MotorState | None:
        """The motor state behind the last status sent for ``esc_id`` (before quantisation)."""
        with self._lock:
            return self._published.get(esc_id)

    def command_times(self, esc_id: int) -> list[float]:
        """``time.monotonic`` stamps of the last commands received for ``esc_id``."""
        with self._lock:
            return list(self._command_times[esc_id])

    def error_count(self, esc_id: int) -> int:
        with self._lock:
            return self._error_counts[esc_id]

    # --- fault hooks -------------------------------------------------------------------

    def drop_frames(self, fraction: float) -> None:
        """Lose ``fraction`` of all frames this node sends and receives (seeded)."""
        self.loss.set(fraction)

    def set_telemetry(self, enabled: bool, esc_id: int | None = None) -> None:
        """Stop (or resume) publishing statuses of every ESC, or of ``esc_id`` alone;
        commands are still obeyed."""
        if esc_id is not None:
            self._check_id(esc_id)
            with self._lock:
                (self._silent.discard if enabled else self._silent.add)(esc_id)
        elif enabled:
            self._telemetry.set()
        else:
            self._telemetry.clear()

    def restart(self, esc_id: int, downtime_s: float) -> None:
        """ESC ``esc_id`` browns out: for ``downtime_s`` (clock time) it neither publishes
        nor obeys, its motor coasts to a stop, and it boots with its error count at zero."""
        self._check_id(esc_id)
        if not downtime_s > 0:
            raise ValueError(f"restart downtime {downtime_s} must be > 0")
        with self._lock:
            self._booting[esc_id] = self.clock.now() + downtime_s
            self._motors[esc_id].target_rpm = 0.0
            self._error_counts[esc_id] = 0
        self.health.count("restart")

    def report_errors(self, esc_id: int, count: int) -> None:
        """Make ESC ``esc_id`` report ``count`` more errors (see each protocol for how)."""
        self._check_id(esc_id)
        if count < 0:
            raise ValueError(f"error count increment {count} is negative")
        with self._lock:
            self._error_counts[esc_id] += count

    def _check_id(self, esc_id: int) -> None:
        if esc_id not in self._motors:
            raise KeyError(f"{self.name} serves ESC ids {self.params.esc_ids}, not {esc_id}")

    # --- lifetime ----------------------------------------------------------------------

    def start(self) -> SimEscNode:
        self._thread.start()
        return self

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        self.link.close()

    def __enter__(self) -> SimEscNode:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- for the protocol subclasses ---------------------------------------------------

    def _command(self, esc_id: int, target_rpm: float) -> None:
        """A setpoint for ``esc_id`` arrived (ids the node does not serve are ignored)."""
        if esc_id not in self._motors:
            return
        limit = self.params.motor.max_motor_rpm
        with self._lock:
            if esc_id in self._booting:
                return  # a restarting ESC hears nothing
            self._motors[esc_id].target_rpm = max(-limit, min(limit, target_rpm))
            self._last_command[esc_id] = self.clock.now()
            self._command_times[esc_id].append(time.monotonic())
            self._timed_out[esc_id] = False
        self.commands_received += 1
        if self.on_command is not None:
            self.on_command(esc_id, target_rpm, time.monotonic())

    @abstractmethod
    def _service(self, deadline: float) -> None:
        """Receive and handle frames until ``deadline`` (time.monotonic) at the latest."""

    @abstractmethod
    def _publish(self, states: dict[int, MotorState], errors: dict[int, int]) -> None:
        """Send one round of statuses for every ESC."""

    # --- the thread --------------------------------------------------------------------

    def _run(self) -> None:
        physics_period = 1.0 / self.params.physics_rate_hz
        status_period = 1.0 / self.params.status_rate_hz
        next_physics = next_status = time.monotonic()
        last = self.clock.now()
        while not self._stop.is_set():
            try:
                now = time.monotonic()
                if now >= next_physics:
                    sim_now = self.clock.now()
                    self._step(sim_now - last, sim_now)
                    last = sim_now
                    next_physics = max(next_physics + physics_period, now)
                if now >= next_status:
                    if self._telemetry.is_set():
                        with self._lock:
                            states = {
                                i: m.state()
                                for i, m in self._motors.items()
                                if i not in self._silent and i not in self._booting
                            }
                            errors = dict(self._error_counts)
                            self._published.update(states)
                        self._publish(states, errors)
                        self.statuses_sent += 1
                    next_status = max(next_status + status_period, now)
                deadline = min(next_physics, next_status, time.monotonic() + _MAX_WAIT_S)
                self._service(deadline)
            except Exception as exc:  # a sim device must outlive any frame it is sent
                self.health.error("sim_error", f"{self.name}: {exc!r}")
                log.exception("%s loop error", self.name)
                self._stop.wait(physics_period)

    def _step(self, dt: float, now: float) -> None:
        with self._lock:
            for esc_id in [i for i, until in self._booting.items() if now >= until]:
                del self._booting[esc_id]
            for esc_id, motor in self._motors.items():
                last = self._last_command[esc_id]
                if last is not None and now - last > self.params.command_timeout_s:
                    if not self._timed_out[esc_id]:
                        self._timed_out[esc_id] = True
                        self.health.count("command_timeout")
                    motor.target_rpm = 0.0
                motor.step(dt)


def rover_motor_rpm(node: SimEscNode, esc: Esc) -> tuple[float, float, float, float]:
    """Motor rpm per wheel in WHEEL_NAMES order, rover-forward sign (what the world integrates).

    ``esc.wheel_ids`` names the ESC of each wheel and ``esc.wheel_direction`` undoes
    the mounting sign, so the result feeds ``Drive.body_from_motor_rpm`` directly.
    """
    rpms = node.motor_rpms()
    return tuple(  # type: ignore[return-value]
        rpms[esc_id] * direction
        for esc_id, direction in zip(esc.wheel_ids, esc.wheel_direction, strict=True)
    )


def replace_params(params: SimEscParams, **changes: Any) -> SimEscParams:
    """``dataclasses.replace`` for node params, motor fields allowed as ``motor__NAME``."""
    motor_changes = {k.removeprefix("motor__"): v for k, v in changes.items() if "__" in k}
    rest = {k: v for k, v in changes.items() if "__" not in k}
    motor = dataclasses.replace(params.motor, **motor_changes) if motor_changes else params.motor
    return dataclasses.replace(params, motor=motor, **rest)
