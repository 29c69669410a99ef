"""Command watchdog: no fresh decision within ``command_timeout_s`` -> hold (zero throttle).

Freshness is the supervisor's receipt time of the newest submitted command, on the
supervisor's clock, so a decision stage that stalls (or dies) stops the rover
within the timeout. Before the first command there is nothing to hold against:
the output is zero anyway and no trip is raised, so start-up is not a fault.
A malformed command (non-finite, wrong type) is rejected at submission and holds
until a valid one arrives.
"""

from __future__ import annotations

from rover_fw.runtime.failsafes.base import Failsafe, Finding, Observation, ResumeRule


class CommandWatchdog(Failsafe):
    name = "command_watchdog"
    rule = ResumeRule.AUTO

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s

    def check(self, obs: Observation) -> Finding | None:
        if "command" in obs.errors:
            return Finding(f"rejected command: {obs.errors['command']}")
        if obs.command_received_at is None:
            return None
        age = obs.now - obs.command_received_at
        if age > self.timeout_s:
            return Finding(
                f"no fresh decision for {age:.2f} s (limit {self.timeout_s:.2f} s)",
                {"age_s": age},
            )
        return None
