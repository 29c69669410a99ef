"""Drive kinematics: body velocity <-> wheel rim speeds <-> motor rpm <-> throttle.

Two bases: an X-configured omni base (3 DOF) and differential drive (2 DOF).
Wheel order everywhere is :data:`hal.types.WHEEL_NAMES` (FL, FR, RL, RR). The
forward direction (wheels -> body) is the least-squares inverse of the wheel
matrix, so four noisy wheel speeds give the best body-velocity estimate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hal.settings import Geometry
from hal.types import MotionCommand, WheelCommand


class Kinematics:
    """Linear map ``rim = J @ [vx, vy, yaw_rate]`` for one base geometry."""

    def __init__(self, jacobian: np.ndarray, dof: int) -> None:
        self.jacobian = jacobian
        self.dof = dof
        self._pinv = np.linalg.pinv(jacobian)

    @classmethod
    def omni_x(cls, track_m: float, wheelbase_m: float) -> Kinematics:
        """Omni wheels at the corners rolling at 45 deg; all wheels positive drives forward."""
        k = (track_m + wheelbase_m) / 2.0
        s = 1.0 / math.sqrt(2.0)
        j = s * np.array(
            [
                [1.0, -1.0, -k],  # front left
                [1.0, 1.0, k],  # front right
                [1.0, 1.0, -k],  # rear left
                [1.0, -1.0, k],  # rear right
            ]
        )
        return cls(j, dof=3)

    @classmethod
    def differential(cls, track_m: float) -> Kinematics:
        """Left and right pairs; a lateral velocity is not reachable and maps to nothing."""
        h = track_m / 2.0
        j = np.array([[1.0, 0.0, -h], [1.0, 0.0, h], [1.0, 0.0, -h], [1.0, 0.0, h]])
        return cls(j, dof=2)

    @classmethod
    def from_geometry(cls, geometry: Geometry) -> Kinematics:
        if geometry.drive == "omni_x":
            return cls.omni_x(geometry.track_m, geometry.wheelbase_m)
        return cls.differential(geometry.track_m)

    def to_wheels(self, vx: float, vy: float, yaw_rate: float) -> np.ndarray:
        """Rim speeds (m/s) of the four wheels for a body velocity."""
        if self.dof == 2:
            vy = 0.0
        return self.jacobian @ np.array([vx, vy, yaw_rate])

    def to_body(self, rim_speeds: np.ndarray) -> tuple[float, float, float]:
        """Best-fit body velocity (vx, vy, yaw_rate) for four measured rim speeds."""
        vx, vy, wz = self._pinv @ np.asarray(rim_speeds, dtype=float)
        return float(vx), float(vy), float(wz)


class Drive:
    """A base geometry with its motors: converts between commands, rpm and throttle."""

    def __init__(self, geometry: Geometry) -> None:
        self.geometry = geometry
        self.kinematics = Kinematics.from_geometry(geometry)
        # motor rpm per m/s of rim speed
        self._rpm_per_mps = 60.0 * geometry.gear_ratio / (2.0 * math.pi * geometry.wheel_radius_m)

    @property
    def max_rim_speed(self) -> float:
        """Rim speed at throttle 1.0."""
        return self.geometry.max_motor_rpm / self._rpm_per_mps

    def rim_to_motor_rpm(self, rim: np.ndarray) -> np.ndarray:
        return np.asarray(rim, dtype=float) * self._rpm_per_mps

    def motor_rpm_to_rim(self, rpm: np.ndarray) -> np.ndarray:
        return np.asarray(rpm, dtype=float) / self._rpm_per_mps

    def wheel_command(self, cmd: MotionCommand, throttle_cap: float) -> WheelCommand:
        """Throttles for ``cmd``, scaled down uniformly so no wheel exceeds ``throttle_cap``.

        Uniform scaling keeps the direction of motion; clipping each wheel would not.
        """
        throttle = self.kinematics.to_wheels(cmd.vx, cmd.vy, cmd.yaw_rate) / self.max_rim_speed
        peak = float(np.max(np.abs(throttle)))
        if peak > throttle_cap:
            throttle = throttle * (throttle_cap / peak)
        return WheelCommand(
            tuple(float(t) for t in throttle),  # type: ignore[arg-type]
            stamp=cmd.stamp,
            source_stamp=cmd.source_stamp,
        )

    def body_from_throttle(self, throttle: Sequence[float]) -> tuple[float, float, float]:
        """Body velocity (vx, vy, yaw_rate) four wheel throttles would drive."""
        return self.kinematics.to_body(np.asarray(throttle, dtype=float) * self.max_rim_speed)

    def body_from_motor_rpm(self, rpm: np.ndarray) -> tuple[float, float, float]:
        """Body velocity from the four motors' measured rpm (for odometry)."""
        return self.kinematics.to_body(self.motor_rpm_to_rim(rpm))
