"""Flight-controller link loss -> hold: without heading the look-around and odometry are blind."""

from __future__ import annotations

from rover_fw.runtime.failsafes.base import (
    Failsafe,
    Finding,
    Observation,
    ResumeRule,
    all_finite,
)


class FcLink(Failsafe):
    """Trips on ``link_ok() == False``, no attitude yet, a stale or a malformed attitude."""

    name = "fc_link"
    rule = ResumeRule.AUTO

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s

    def check(self, obs: Observation) -> Finding | None:
        if "fc" in obs.errors:
            return Finding(f"FC read failed: {obs.errors['fc']}")
        if not obs.link_ok:
            return Finding("FC link lost (no heartbeat)")
        att = obs.attitude
        if att is None:
            return Finding("no attitude from the FC yet")
        values = (att.roll, att.pitch, att.yaw, att.yaw_rate, att.stamp)
        if not all_finite(*values):
            return Finding("FC attitude is malformed (non-finite)")
        age = obs.now - att.stamp
        if age > self.timeout_s:
            return Finding(
                f"FC attitude is {age:.2f} s old (limit {self.timeout_s:.2f} s)", {"age_s": age}
            )
        return None
