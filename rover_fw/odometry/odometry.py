"""Wheel odometry fused with the FC heading: the rover's pose and distance travelled.

Wheels: four ESC motor rpm -> rim speeds (gear ratio, wheel radius) -> body
velocity by the least-squares inverse kinematics of :class:`Drive`; the rpm noise
(``odometry.wheel_rpm_std``) is mapped through the same inverse, so an omni base's
four wheels constrain (vx, vy, yaw_rate) and a differential base's lateral
velocity is held at zero. The FC heading and yaw rate correct what the wheels
get wrong when they slip (omni rollers do, constantly).

Contract with the ESC bus: ``EscTelemetry.rpm`` is signed so that positive turns
that wheel forward (``esc.wheel_direction`` already applied), matching
:class:`WheelCommand`. The odometry frame starts at the first sample's position;
its yaw is the FC heading once one arrives (0 at the start otherwise). Pose
velocities are body-frame. Distance is the path length of the filtered motion.
Single consumer: call from one thread (the control loop).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hal.interfaces import DeviceHealth
from hal.kinematics import Drive
from hal.settings import Geometry
from hal.types import Attitude, EscTelemetry, Pose
from rover_fw.config.schema import OdometrySettings, RoverConfig
from rover_fw.odometry.ekf import VX, VY, WZ, YAW, PlanarEkf, X, Y

_LATERAL_FLOOR_STD = 0.01  # m/s: how firmly a differential base's vy stays zero


class Odometry:
    """Pose filter fed with ESC telemetry and FC attitude samples, in time order."""

    def __init__(self, geometry: Geometry, settings: OdometrySettings | None = None) -> None:
        self.settings = settings or OdometrySettings()
        self.drive = Drive(geometry)
        self.health = DeviceHealth()
        self.ekf = PlanarEkf(self.settings)
        self._wheel_cov = self._wheel_covariance()
        self._t: float | None = None
        self._last_wheel_stamp: float | None = None
        self._last_attitude_stamp: float | None = None
        self._has_heading = False
        self.distance = 0.0

    @classmethod
    def from_config(cls, config: RoverConfig) -> Odometry:
        return cls(config.geometry, config.odometry)

    def _wheel_covariance(self) -> np.ndarray:
        rim_std = float(self.drive.motor_rpm_to_rim(np.array([self.settings.wheel_rpm_std]))[0])
        pinv = np.linalg.pinv(self.drive.kinematics.jacobian)
        cov = pinv @ (np.eye(4) * rim_std**2) @ pinv.T
        return cov + np.diag([1e-6, _LATERAL_FLOOR_STD**2, 1e-6])

    # -- inputs ---------------------------------------------------------------------------------
    def update_wheels(self, telemetry: Sequence[EscTelemetry | None]) -> bool:
        """Fuse one set of four ESC readings; False (and counted) when unusable."""
        if len(telemetry) != 4 or any(t is None for t in telemetry):
            self.health.error("wheels_missing", "odometry needs telemetry from all four ESCs")
            return False
        readings = [t for t in telemetry if t is not None]
        rpm = np.array([t.rpm for t in sorted(readings, key=lambda t: t.wheel)], dtype=float)
        if not np.all(np.isfinite(rpm)):
            self.health.error("invalid_wheels", f"non-finite wheel rpm {rpm}")
            return False
        stamp = max(t.stamp for t in readings)
        if self._last_wheel_stamp is not None and stamp <= self._last_wheel_stamp:
            self.health.count("stale_wheels")
            return False
        self._last_wheel_stamp = stamp
        self._advance(stamp)
        velocity = np.array(self.drive.body_from_motor_rpm(rpm))
        self.ekf.update_body_velocity(velocity, self._wheel_cov)
        self.health.count("wheel_updates")
        return True

    def update_attitude(self, attitude: Attitude) -> bool:
        """Fuse the FC heading and yaw rate; False (and counted) when unusable."""
        if not math.isfinite(attitude.yaw):
            self.health.error("invalid_attitude", f"non-finite FC yaw {attitude.yaw}")
            return False
        if self._last_attitude_stamp is not None and attitude.stamp <= self._last_attitude_stamp:
            self.health.count("stale_attitude")
            return False
        self._last_attitude_stamp = attitude.stamp
        self._advance(attitude.stamp)
        if not self._has_heading:
            self.ekf.set_heading(attitude.yaw, self.settings.heading_std_rad)
            self._has_heading = True
        else:
            self.ekf.update_heading(attitude.yaw, self.settings.heading_std_rad)
        if math.isfinite(attitude.yaw_rate):
            self.ekf.update_yaw_rate(attitude.yaw_rate, self.settings.yaw_rate_std_rad_s)
        self.health.count("attitude_updates")
        return True

    def _advance(self, stamp: float) -> None:
        if self._t is None:
            self._t = stamp
            return
        dt = stamp - self._t
        if dt < 0:
            self.health.count("out_of_order")
            return
        if dt > self.settings.max_dt_s:
            self.health.error(
                "gaps", f"{dt:.3f} s without odometry input (> odometry.max_dt_s); not extrapolated"
            )
            dt = self.settings.max_dt_s
        before = self.ekf.x[[X, Y]].copy()
        self.ekf.step(dt)
        self.distance += float(np.hypot(*(self.ekf.x[[X, Y]] - before)))
        self._t = stamp

    # -- output -----------------------------------------------------------------------------------
    def pose(self) -> Pose:
        x = self.ekf.x
        cov = self.ekf.P[np.ix_([X, Y, YAW], [X, Y, YAW])]
        return Pose(
            x=float(x[X]),
            y=float(x[Y]),
            yaw=float(x[YAW]),
            vx=float(x[VX]),
            vy=float(x[VY]),
            yaw_rate=float(x[WZ]),
            distance=self.distance,
            stamp=self._t if self._t is not None else 0.0,
            covariance=tuple(float(v) for v in cov.reshape(-1)),
        )
