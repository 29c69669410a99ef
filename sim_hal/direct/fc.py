"""Heading and IMU from the world behind :class:`hal.interfaces.FlightController`.

Sampled at the rate the firmware asks the real FC for ATTITUDE (``fc.attitude_rate_hz``)
through the same seeded :class:`~sim_hal.fc.noise.NoiseModel` as the MAVLink vehicle.
"""

from __future__ import annotations

from typing import Any

from hal.devicestring import DeviceSpec
from hal.interfaces import FlightController
from hal.types import Attitude, ImuSample, wrap_angle
from sim_hal.direct.lookup import rig_device
from sim_hal.fc.noise import FcNoise, NoiseModel
from sim_hal.fc.sources import HeadingSource


class DirectFlightController(FlightController):
    """:meth:`tick` takes a sample when one is due; reads return the newest."""

    def __init__(
        self,
        source: HeadingSource,
        *,
        rate_hz: float,
        noise: FcNoise | None = None,
        now: float = 0.0,
    ) -> None:
        super().__init__()
        if not rate_hz > 0:
            raise ValueError(f"FC sample rate must be > 0, got {rate_hz}")
        self.source = source
        self.noise = NoiseModel(noise or FcNoise())
        self.period = 1.0 / rate_hz
        self._next = now
        self._attitude: Attitude | None = None
        self._imu: ImuSample | None = None

    @classmethod
    def from_spec(cls, spec: DeviceSpec, **context: Any) -> FlightController:
        """``sim``: the lockstep rig's flight controller (``rig`` in the registry context)."""
        return rig_device(spec, context, "fc")

    def tick(self, t: float) -> None:
        """Loop hook: one ATTITUDE and IMU sample when due."""
        if t + 1e-9 < self._next:
            return
        self._next = max(self._next + self.period, t)
        self.noise.advance(t)
        yaw, rate, accel, gyro = self.source()
        self._attitude = Attitude(
            0.0, 0.0, wrap_angle(self.noise.yaw(yaw)), self.noise.yaw_rate(rate), t
        )
        self._imu = ImuSample(self.noise.accel(accel), self.noise.gyro(gyro), t)
        self.health.count("attitude")

    def attitude(self) -> Attitude | None:
        return self._attitude

    def imu(self) -> ImuSample | None:
        return self._imu

    def link_ok(self) -> bool:
        return self._attitude is not None

    def close(self) -> None:
        """Nothing to release: no port, no thread."""
