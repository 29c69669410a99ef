"""ESC failsafes: telemetry loss holds until it is back; a rising error count latches.

Telemetry is also the odometry source, so losing it blinds the distance limit and
trap detection as well as hiding a stalled motor. An ESC that reports a new error
(over-current, over-temperature, desync...) needs a person to look at it, so that
trip stays until an explicit reset, which takes the counts at that moment as the
new baseline. A count that goes *down* means the ESC restarted (brown-out): that
latches too.
"""

from __future__ import annotations

from hal.types import WHEEL_NAMES, EscTelemetry
from rover_fw.runtime.failsafes.base import (
    Failsafe,
    Finding,
    Observation,
    ResumeRule,
    all_finite,
)


def _valid(t: EscTelemetry | None) -> bool:
    if t is None:
        return False
    try:
        numbers = (t.rpm, t.voltage, t.current, t.temperature_c, t.stamp)
        return all_finite(*numbers) and int(t.error_count) >= 0
    except (TypeError, ValueError, AttributeError):
        return False


class EscTelemetryLoss(Failsafe):
    name = "esc_telemetry"
    rule = ResumeRule.AUTO

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s

    def check(self, obs: Observation) -> Finding | None:
        if "esc" in obs.errors:
            return Finding(f"ESC telemetry read failed: {obs.errors['esc']}")
        tel = obs.telemetry
        if tel is None or len(tel) != len(WHEEL_NAMES):
            n = "none" if tel is None else str(len(tel))
            return Finding(f"ESC telemetry malformed: {n} entries for 4 wheels")
        lost = [WHEEL_NAMES[i] for i, t in enumerate(tel) if not _valid(t)]
        if lost:
            return Finding(f"ESC telemetry lost or malformed: {', '.join(lost)}", {"wheels": lost})
        ages = [obs.now - float(t.stamp) for t in tel if t is not None]  # all valid here
        stale = [WHEEL_NAMES[i] for i, age in enumerate(ages) if age > self.timeout_s]
        if stale:
            return Finding(
                f"ESC telemetry older than {self.timeout_s:.2f} s: {', '.join(stale)}",
                {"wheels": stale, "age_s": max(ages)},
            )
        return None


class EscErrors(Failsafe):
    name = "esc_errors"
    rule = ResumeRule.LATCHED

    def __init__(self) -> None:
        self._baseline: list[int | None] = [None] * len(WHEEL_NAMES)
        self._current: list[int | None] = [None] * len(WHEEL_NAMES)

    def check(self, obs: Observation) -> Finding | None:
        tel = obs.telemetry
        if tel is not None and len(tel) == len(WHEEL_NAMES):
            for i, t in enumerate(tel):
                if _valid(t):
                    assert t is not None
                    self._current[i] = int(t.error_count)
                    if self._baseline[i] is None:
                        self._baseline[i] = self._current[i]
        changed = {
            WHEEL_NAMES[i]: (base, now)
            for i, (base, now) in enumerate(zip(self._baseline, self._current, strict=True))
            if base is not None and now is not None and now != base
        }
        if not changed:
            return None
        parts = [
            f"{w} {b} -> {n}" + (" (ESC restarted?)" if n < b else "")
            for w, (b, n) in changed.items()
        ]
        return Finding(
            f"ESC error count changed: {', '.join(parts)}",
            {"counts": {w: list(v) for w, v in changed.items()}},
        )

    def reset(self, obs: Observation | None) -> None:
        """Accept the counts seen now as the new baseline."""
        self._baseline = list(self._current)
