"""Planar extended Kalman filter on filterpy: x, y, yaw and the body velocity.

State ``[x, y, yaw, vx, vy, yaw_rate]``: position and yaw in the odometry frame,
velocity in the body frame (x forward, y left), as the wheels measure it. The
motion model holds the body velocity constant over a step and rotates it into the
odometry frame; unmodelled accelerations are the process noise. Measurements are
linear in the state except the heading, whose residual is wrapped to (-pi, pi].
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from hal.types import wrap_angle
from rover_fw.config.schema import OdometrySettings

X, Y, YAW, VX, VY, WZ = range(6)
_VELOCITY_ROWS = np.eye(6)[[VX, VY, WZ]]
_HEADING_ROW = np.eye(6)[[YAW]]
_RATE_ROW = np.eye(6)[[WZ]]


def _wrapped_residual(z: np.ndarray, hx: np.ndarray) -> np.ndarray:
    return np.array([wrap_angle(float(z[0] - hx[0]))])


class PlanarEkf(ExtendedKalmanFilter):
    """filterpy's EKF with the constant-body-velocity motion model."""

    def __init__(self, settings: OdometrySettings) -> None:
        super().__init__(dim_x=6, dim_z=3)
        self.settings = settings
        self.x = np.zeros(6)
        self.P = np.diag([1e-6, 1e-6, 1e-6, 0.01, 0.01, 0.01])  # the start defines the frame
        self._dt = 0.0

    # -- prediction -------------------------------------------------------------------------
    def predict_x(self, u: object = 0) -> None:
        dt = self._dt
        x = self.x.copy()
        c, s = math.cos(x[YAW]), math.sin(x[YAW])
        x[X] += (x[VX] * c - x[VY] * s) * dt
        x[Y] += (x[VX] * s + x[VY] * c) * dt
        x[YAW] = wrap_angle(x[YAW] + x[WZ] * dt)
        self.x = x

    def step(self, dt: float) -> None:
        """Propagate the state and covariance ``dt`` seconds."""
        if dt <= 0:
            return
        yaw, vx, vy = self.x[YAW], self.x[VX], self.x[VY]
        c, s = math.cos(yaw), math.sin(yaw)
        f = np.eye(6)
        f[X, YAW] = (-vx * s - vy * c) * dt
        f[X, VX], f[X, VY] = c * dt, -s * dt
        f[Y, YAW] = (vx * c - vy * s) * dt
        f[Y, VX], f[Y, VY] = s * dt, c * dt
        f[YAW, WZ] = dt
        self.F = f
        self.Q = self._process_noise(dt)
        self._dt = dt
        self.predict()

    def _process_noise(self, dt: float) -> np.ndarray:
        """White acceleration noise integrated over ``dt`` (velocity and position terms)."""
        q = np.zeros((6, 6))
        for pos, vel, std in (
            (X, VX, self.settings.accel_std_mps2),
            (Y, VY, self.settings.accel_std_mps2),
            (YAW, WZ, self.settings.yaw_accel_std_rad_s2),
        ):
            var = std**2
            q[pos, pos] = var * dt**3 / 3.0
            q[pos, vel] = q[vel, pos] = var * dt**2 / 2.0
            q[vel, vel] = var * dt
        return q

    # -- measurements -------------------------------------------------------------------------
    def update_body_velocity(self, velocity: np.ndarray, covariance: np.ndarray) -> None:
        """Fuse a body velocity ``(vx, vy, yaw_rate)`` measured by the wheels."""
        self.update(
            np.asarray(velocity, float),
            lambda _x: _VELOCITY_ROWS,
            lambda x: x[[VX, VY, WZ]],
            R=covariance,
        )

    def update_heading(self, yaw: float, std: float) -> None:
        self.update(
            np.array([yaw]),
            lambda _x: _HEADING_ROW,
            lambda x: x[[YAW]],
            R=np.array([[std**2]]),
            residual=_wrapped_residual,
        )
        self.x[YAW] = wrap_angle(float(self.x[YAW]))

    def update_yaw_rate(self, rate: float, std: float) -> None:
        self.update(
            np.array([rate]), lambda _x: _RATE_ROW, lambda x: x[[WZ]], R=np.array([[std**2]])
        )

    def set_heading(self, yaw: float, std: float) -> None:
        """Adopt an absolute heading outright (the first one from the FC)."""
        self.x[YAW] = wrap_angle(yaw)
        self.P[YAW, :] = 0.0
        self.P[:, YAW] = 0.0
        self.P[YAW, YAW] = std**2
