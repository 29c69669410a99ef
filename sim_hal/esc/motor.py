"""The motor behind a simulated ESC: first-order speed loop, load current, heating.

Plausible rather than exact, so telemetry moves like a real ESC's: rpm follows
the setpoint with time constant ``tau`` plus seeded process noise (and rests at
exactly zero once stopped, as static friction holds a real wheel); input current
grows with speed and acceleration; the supply sags over the internal resistance;
the FET warms with current squared towards an equilibrium above ambient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MotorParams:
    """Dynamics and electrical model of one wheel motor and its ESC."""

    max_motor_rpm: float = 30000.0
    time_constant_s: float = 0.15
    rpm_noise_std: float = 15.0  # rpm, per sqrt(second) of process noise
    stop_band_rpm: float = 5.0  # below this with a zero setpoint the motor rests at 0
    battery_voltage: float = 24.0
    internal_resistance_ohm: float = 0.08
    idle_current_a: float = 0.15
    load_current_a: float = 4.0  # input current at max rpm, steady
    accel_current_a: float = 6.0  # extra input current while accelerating at max_rpm / tau
    ambient_c: float = 25.0
    heating_c_per_a2: float = 1.5  # equilibrium rise above ambient per A^2
    thermal_time_constant_s: float = 30.0

    def __post_init__(self) -> None:
        for name in ("max_motor_rpm", "time_constant_s", "battery_voltage"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MotorParams.{name} must be > 0, got {getattr(self, name)}")
        if self.rpm_noise_std < 0:
            raise ValueError(f"MotorParams.rpm_noise_std must be >= 0, got {self.rpm_noise_std}")


@dataclass(frozen=True)
class MotorState:
    """What the ESC would report about its motor now."""

    rpm: float
    target_rpm: float
    current_in: float
    current_motor: float
    voltage: float
    temperature_c: float
    duty: float


class Motor:
    """One motor; ``step`` advances it, not thread-safe (the node holds the lock)."""

    def __init__(self, params: MotorParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        self.target_rpm = 0.0
        self.rpm = 0.0
        self._accel = 0.0
        self.temperature_c = params.ambient_c

    def step(self, dt: float) -> None:
        """Advance ``dt`` seconds (exact first-order response, Euler for heat)."""
        if dt <= 0:
            return
        p = self.params
        before = self.rpm
        alpha = 1.0 - math.exp(-dt / p.time_constant_s)
        rpm = self.rpm + (self.target_rpm - self.rpm) * alpha
        if p.rpm_noise_std > 0 and (self.target_rpm != 0.0 or abs(rpm) >= p.stop_band_rpm):
            rpm += float(self._rng.normal(0.0, p.rpm_noise_std * math.sqrt(dt)))
        if self.target_rpm == 0.0 and abs(rpm) < p.stop_band_rpm:
            rpm = 0.0
        limit = 1.2 * p.max_motor_rpm
        self.rpm = max(-limit, min(limit, rpm))
        self._accel = (self.rpm - before) / dt
        current = self.current_in()
        equilibrium = p.ambient_c + p.heating_c_per_a2 * current * current
        self.temperature_c += (equilibrium - self.temperature_c) * min(
            1.0, dt / p.thermal_time_constant_s
        )

    def duty(self) -> float:
        return max(-1.0, min(1.0, self.rpm / self.params.max_motor_rpm))

    def current_in(self) -> float:
        """Battery-side current (A): idle + speed load + acceleration, never negative here."""
        p = self.params
        speed = abs(self.rpm) / p.max_motor_rpm
        accel = abs(self._accel) * p.time_constant_s / p.max_motor_rpm
        if self.rpm == 0.0 and self.target_rpm == 0.0:
            return p.idle_current_a
        return p.idle_current_a + p.load_current_a * speed + p.accel_current_a * min(accel, 1.0)

    def state(self) -> MotorState:
        p = self.params
        current_in = self.current_in()
        duty = self.duty()
        # motor current = input power / motor voltage; bounded where the duty is tiny
        current_motor = math.copysign(current_in / max(abs(duty), 0.05), duty or 1.0)
        return MotorState(
            rpm=self.rpm,
            target_rpm=self.target_rpm,
            current_in=current_in,
            current_motor=current_motor,
            voltage=p.battery_voltage - current_in * p.internal_resistance_ohm,
            temperature_c=self.temperature_c,
            duty=duty,
        )
