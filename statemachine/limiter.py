"""Keeps every decision command inside what the base and the throttle cap allow.

Applied to the output of every state so no behaviour can ask for more than
``limits.throttle_cap`` on any wheel: the same uniform scaling as
:meth:`Drive.wheel_command`, done here so the command logged is the one driven.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from hal.kinematics import Drive
from hal.types import MotionCommand
from statemachine.settings import Limits


class CommandLimiter:
    """Clips the yaw rate, drops lateral motion on a differential base, scales to the cap."""

    def __init__(self, drive: Drive, limits: Limits) -> None:
        self.drive = drive
        self.limits = limits

    @property
    def capped_rim_speed(self) -> float:
        """Fastest rim speed (m/s) the throttle cap allows: the reference for cruise speeds."""
        return self.limits.throttle_cap * self.drive.max_rim_speed

    def peak_throttle(self, cmd: MotionCommand) -> float:
        rim = self.drive.kinematics.to_wheels(cmd.vx, cmd.vy, cmd.yaw_rate)
        return float(np.max(np.abs(rim))) / self.drive.max_rim_speed

    def limit(self, cmd: MotionCommand) -> MotionCommand:
        """``cmd`` with finite components, |yaw rate| <= max and peak wheel throttle <= cap."""
        vx, vy, wz = cmd.vx, cmd.vy, cmd.yaw_rate
        if not all(math.isfinite(v) for v in (vx, vy, wz)):
            return replace(cmd, vx=0.0, vy=0.0, yaw_rate=0.0)
        if self.drive.kinematics.dof == 2:
            vy = 0.0
        cap_w = self.limits.max_yaw_rate_rad_s
        wz = min(max(wz, -cap_w), cap_w)
        out = replace(cmd, vx=vx, vy=vy, yaw_rate=wz)
        peak = self.peak_throttle(out)
        if peak > self.limits.throttle_cap:
            scale = self.limits.throttle_cap / peak
            out = replace(out, vx=vx * scale, vy=vy * scale, yaw_rate=wz * scale)
        return out
