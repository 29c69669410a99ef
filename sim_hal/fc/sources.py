"""Truth providers for the simulated FC, until (or instead of) the physics world.

A heading source returns ``(yaw, yaw_rate, accel, gyro)`` in REP-103 terms: yaw CCW
in rad, yaw rate CCW in rad/s, specific force (m/s^2) and angular rate (rad/s) in the
body frame x forward, y left, z up. The world plugs in its own callable.
"""

from __future__ import annotations

from collections.abc import Callable

from hal.interfaces import Clock

Vector3 = tuple[float, float, float]
HeadingSample = tuple[float, float, Vector3, Vector3]
HeadingSource = Callable[[], HeadingSample]

GRAVITY = 9.80665


def constant_turn(clock: Clock, yaw0: float = 0.0, yaw_rate: float = 0.0) -> HeadingSource:
    """A level rover turning at a constant rate, starting now at ``yaw0``."""
    start = clock.now()

    def sample() -> HeadingSample:
        yaw = yaw0 + yaw_rate * (clock.now() - start)
        return yaw, yaw_rate, (0.0, 0.0, GRAVITY), (0.0, 0.0, yaw_rate)

    return sample
