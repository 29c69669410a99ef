"""The supervisor's own timing: a tick more than two periods late -> hold.

Every other check assumes the loop comes round once a period: the corridor's reach
and the halt latency do. A late tick (CPU starved, a stall in a device read) means
the wheels ran on an old verdict for that long, so the rover holds until ticks are
on time again (auto resume after ``supervisor.resume_clear_s``). Lateness is the
measured interval since the previous tick, on the supervisor's clock, less one period.
"""

from __future__ import annotations

from rover_fw.runtime.failsafes.base import Failsafe, Finding, Observation, ResumeRule

#: a tick later than this many periods holds the wheels
LATE_PERIODS = 2.0


class TickTiming(Failsafe):
    name = "tick_timing"
    rule = ResumeRule.AUTO

    def check(self, obs: Observation) -> Finding | None:
        if obs.interval is None:
            return None  # the first tick: nothing to be late against
        late = obs.interval - obs.period
        limit = LATE_PERIODS * obs.period
        if late > limit:
            return Finding(
                f"supervisor tick {late * 1000:.0f} ms late (limit {limit * 1000:.0f} ms)",
                {"late_s": late, "interval_s": obs.interval},
            )
        return None
