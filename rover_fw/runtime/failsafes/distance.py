"""Distance limit: past ``limits.distance_limit_m`` of odometry the mission has failed.

The paper counts a trajectory longer than the limit as a failure; the rover holds
and stays held (latched): a reset only clears once the odometry distance is back
under the limit, i.e. a new mission with fresh odometry. A missing or malformed
pose is a separate, self-clearing hold (:class:`OdometryHealth`): the limit cannot
be enforced blind, but a late first pose at start-up is no reason to latch.
"""

from __future__ import annotations

from rover_fw.runtime.failsafes.base import (
    Failsafe,
    Finding,
    Observation,
    ResumeRule,
    all_finite,
)


class OdometryHealth(Failsafe):
    name = "odometry"
    rule = ResumeRule.AUTO

    def check(self, obs: Observation) -> Finding | None:
        if "odometry" in obs.errors:
            return Finding(f"odometry unavailable: {obs.errors['odometry']}")
        pose = obs.pose
        if pose is None:
            return Finding("no odometry pose: the distance limit cannot be enforced")
        values = (pose.x, pose.y, pose.yaw, pose.vx, pose.vy, pose.distance)
        if not all_finite(*values):
            return Finding("odometry pose is malformed (non-finite)")
        return None


class DistanceLimit(Failsafe):
    name = "distance_limit"
    rule = ResumeRule.LATCHED

    def __init__(self, limit_m: float) -> None:
        self.limit_m = limit_m

    def check(self, obs: Observation) -> Finding | None:
        pose = obs.pose
        if pose is None or not all_finite(pose.distance):
            return None  # OdometryHealth holds for that
        if pose.distance > self.limit_m:
            return Finding(
                f"distance limit: {pose.distance:.1f} m travelled > {self.limit_m:.1f} m; "
                "mission failed",
                {"distance_m": pose.distance, "limit_m": self.limit_m, "mission_failed": True},
            )
        return None
