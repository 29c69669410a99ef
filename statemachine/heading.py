"""Turn to a heading on the FC heading: how navigate takes up the look-around's choice."""

from __future__ import annotations

from statemachine.angles import difference


class HeadingHold:
    """Proportional yaw toward a goal heading until within a tolerance."""

    def __init__(self, tolerance_rad: float, gain: float) -> None:
        self.tolerance = tolerance_rad
        self.gain = gain

    def error(self, goal: float, heading: float) -> float:
        return difference(goal, heading)

    def aligned(self, goal: float, heading: float) -> bool:
        return abs(self.error(goal, heading)) <= self.tolerance

    def yaw_rate(self, goal: float, heading: float) -> float:
        """CCW-positive yaw rate; the limiter clips it to limits.max_yaw_rate_rad_s."""
        return self.gain * self.error(goal, heading)
