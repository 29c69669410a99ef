"""The four wheel motors behind :class:`hal.interfaces.EscBus`, stepped by the loop.

The same motor model and seeds as the simulated CAN nodes (:func:`sim_hal.esc.node.seeded_motors`);
throttle maps to a motor setpoint as the DroneCAN node scales a RawCommand (throttle x
``max_motor_rpm``), statuses are taken at the node's status rate, and a command not
renewed within ``esc.command_hold_s`` zeroes the setpoints as the real bus driver does.
Signs are rover-forward throughout: there is no mounting to undo without a wire.
"""

from __future__ import annotations

from typing import Any

from hal.devicestring import DeviceSpec
from hal.interfaces import EscBus
from hal.types import WHEEL_NAMES, EscTelemetry, WheelCommand
from sim_hal.direct.lookup import rig_device
from sim_hal.esc.node import SimEscParams, seeded_motors
from sim_hal.settings import SimSettings


class DirectEscBus(EscBus):
    """Motors driven straight from ``send``; :meth:`tick` advances them to time ``t``."""

    def __init__(self, config: SimSettings, *, seed: int, now: float = 0.0) -> None:
        super().__init__()
        self.params = SimEscParams.from_config(config, seed=seed)
        self.hold_s = config.esc.command_hold_s
        self.timeout_s = config.esc.telemetry_timeout_s
        self._motors = seeded_motors(self.params)
        self._command = WheelCommand.stop(now)
        self._command_at: float | None = None
        self._status_period = 1.0 / self.params.status_rate_hz
        self._next_status = now
        self._last = now
        self._latest: tuple[EscTelemetry | None, ...] = (None,) * len(WHEEL_NAMES)
        self._now = now
        self.commands_received = 0

    @classmethod
    def from_spec(cls, spec: DeviceSpec, **context: Any) -> EscBus:
        """``sim``: the lockstep rig's ESC bus (``rig`` in the registry context)."""
        return rig_device(spec, context, "esc")

    # -- hal.EscBus ------------------------------------------------------------------------
    def send(self, command: WheelCommand) -> None:
        if not isinstance(command, WheelCommand):
            raise TypeError(f"DirectEscBus.send needs a WheelCommand, got {type(command).__name__}")
        self._command = command
        self._command_at = self._now
        self.commands_received += 1
        self.health.count("commands")

    def telemetry(self) -> tuple[EscTelemetry | None, ...]:
        return tuple(
            t if t is not None and self._now - t.stamp <= self.timeout_s else None
            for t in self._latest
        )

    def close(self) -> None:
        self._command = WheelCommand.stop(self._now)

    # -- the loop's side -------------------------------------------------------------------
    def motor_rpm(self) -> tuple[float, float, float, float]:
        """Actual rpm per wheel, rover-forward (what the world integrates)."""
        return tuple(m.rpm for m in self._motors)  # type: ignore[return-value]

    def tick(self, t: float) -> None:
        """Loop hook: setpoints from the newest command, motor physics, statuses when due."""
        self._now = t
        held = self._command_at is not None and t - self._command_at <= self.hold_s
        throttle = self._command.throttle if held else (0.0,) * len(WHEEL_NAMES)
        limit = self.params.motor.max_motor_rpm
        for motor, value in zip(self._motors, throttle, strict=True):
            motor.target_rpm = value * limit
            motor.step(t - self._last)
        self._last = t
        if t + 1e-9 >= self._next_status:
            self._next_status = max(self._next_status + self._status_period, t)
            self._latest = tuple(self._status(i, t) for i in range(len(WHEEL_NAMES)))

    def _status(self, wheel: int, t: float) -> EscTelemetry:
        state = self._motors[wheel].state()
        return EscTelemetry(
            wheel, state.rpm, state.voltage, state.current_in, state.temperature_c, 0, t
        )
