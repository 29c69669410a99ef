"""Seeded sensor errors of the simulated FC: white noise and a drifting gyro bias.

The z gyro bias integrates into the reported heading, like an AHRS without a
usable compass indoors, so long runs show heading drift as on the rover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim_hal.fc.sources import Vector3


@dataclass(frozen=True)
class FcNoise:
    """Error magnitudes (1 sigma); all zero means a perfect sensor."""

    yaw_std: float = 0.0  # rad, white noise on the reported yaw
    gyro_std: float = 0.0  # rad/s, white noise on every gyro axis and the yaw rate
    accel_std: float = 0.0  # m/s^2, white noise on every accelerometer axis
    gyro_bias: float = 0.0  # rad/s, initial z gyro bias
    gyro_bias_walk: float = 0.0  # rad/s/sqrt(s), random walk of the z gyro bias
    seed: int = 0


class NoiseModel:
    """Applies :class:`FcNoise` to truth samples; deterministic for a given seed."""

    def __init__(self, noise: FcNoise) -> None:
        self.noise = noise
        self._rng = np.random.default_rng(noise.seed)
        self.bias = noise.gyro_bias
        self.heading_drift = 0.0
        self._last: float | None = None

    def advance(self, now: float) -> None:
        """Move the bias random walk and the heading drift on to ``now``."""
        if self._last is not None and now > self._last:
            dt = now - self._last
            self.heading_drift += self.bias * dt
            if self.noise.gyro_bias_walk > 0:
                self.bias += self.noise.gyro_bias_walk * math.sqrt(dt) * self._rng.normal()
        self._last = now

    def _white(self, std: float, n: int = 1) -> np.ndarray:
        return self._rng.normal(0.0, std, n) if std > 0 else np.zeros(n)

    def yaw(self, truth: float) -> float:
        return truth + self.heading_drift + float(self._white(self.noise.yaw_std)[0])

    def yaw_rate(self, truth: float) -> float:
        return truth + self.bias + float(self._white(self.noise.gyro_std)[0])

    def gyro(self, truth: Vector3) -> Vector3:
        x, y, z = np.asarray(truth, dtype=float) + self._white(self.noise.gyro_std, 3)
        return float(x), float(y), float(z + self.bias)

    def accel(self, truth: Vector3) -> Vector3:
        x, y, z = np.asarray(truth, dtype=float) + self._white(self.noise.accel_std, 3)
        return float(x), float(y), float(z)
